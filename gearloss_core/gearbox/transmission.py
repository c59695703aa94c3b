"""Transmission files: reading a TOML file into the data model of
:mod:`gearloss_core.gearbox.transmission_data` (SI units) and rejecting a file that cannot describe a
working gear train, naming the culprit; the bundled gallery. Kinematic solvability of each gear
state is checked by :mod:`gearloss_core.evaluation.powerflow`, when the gear is used.

The data classes are re-exported here, so that ``from gearloss_core.gearbox.transmission import Stage``
keeps working for users of the file format.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal, Mapping, overload

from .geometry import mesh_geometry, planet_centres
from .transmission_data import (  # noqa: F401  (the data model, re-exported)
    MAX_ROUGHNESS_RQ, MIN_ROUGHNESS_RQ, ClutchDrag, Gear, Material, Mesh, PlanetBearing, Seal,
    ShiftElement, Stage, SupportBearing, Transmission, TransmissionError, TransmissionLimits,
    gear_label, gear_sort_key, mesh_key, parse_gear,
)
from ..units import GPA, MM, UM
from .validity import RPM

#: The bundled 8-speed example (paper §3).
DEFAULT_TRANSMISSION = "zf8hp70.toml"


# --------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------

def _req(table: Mapping[str, Any], key: str, where: str, kind: type | tuple = (int, float)):
    if key not in table:
        raise TransmissionError(f"{where}: missing required field '{key}'")
    val = table[key]
    if kind in ((int, float), float) and isinstance(val, bool):
        raise TransmissionError(f"{where}: field '{key}' must be a number, got {val!r}")
    if not isinstance(val, kind):
        raise TransmissionError(f"{where}: field '{key}' has the wrong type ({type(val).__name__})")
    return val


def _required(value: float | None) -> float:
    """A value a loader call with ``required=True`` returned (never None; for the type checker)."""
    assert value is not None
    return value


def _mesh_common(tab: Mapping[str, Any], where: str, stage: str, planets: int) -> dict[str, Any]:
    """The tooth-form keys every mesh of a stage shares (module, pressure and helix angle, face
    width), in SI units, as keyword arguments of :class:`Mesh`."""
    mn = _positive(tab, "normal_module_mm", where, MM)
    alpha = _positive(tab, "normal_pressure_angle_deg", where, math.pi / 180)
    beta = tab.get("helix_angle_deg")
    if beta is not None:
        if not (isinstance(beta, (int, float)) and 0 <= beta < 45):
            raise TransmissionError(f"{where}: helix_angle_deg must be in [0, 45), got {beta}")
        beta = math.radians(beta)
    return dict(stage=stage, count=planets, normal_module=mn, normal_pressure_angle=alpha,
                helix_angle=beta, face_width=_positive(tab, "face_width_mm", where, MM))


@overload
def _positive(table: Mapping[str, Any], key: str, where: str, scale: float = ..., *,
              required: Literal[True]) -> float: ...
@overload
def _positive(table: Mapping[str, Any], key: str, where: str, scale: float,
              required: Literal[True]) -> float: ...
@overload
def _positive(table: Mapping[str, Any], key: str, where: str, scale: float = ...,
              required: bool = ...) -> float | None: ...
def _positive(table: Mapping[str, Any], key: str, where: str, scale: float = 1.0,
              required: bool = False) -> float | None:
    """``table[key] * scale`` if present and positive (else TransmissionError); None if absent
    and not ``required``."""
    if key not in table:
        if required:
            raise TransmissionError(f"{where}: missing required field '{key}'")
        return None
    val = _req(table, key, where)
    if not (math.isfinite(val) and val > 0):
        raise TransmissionError(f"{where}: '{key}' must be a positive number, got {val}")
    return float(val) * scale


def _roughness(table: Mapping[str, Any], where: str, required: bool) -> float | None:
    rq = _positive(table, "roughness_rq_um", where, UM, required)
    if rq is not None and not MIN_ROUGHNESS_RQ <= rq <= MAX_ROUGHNESS_RQ:
        raise TransmissionError(
            f"{where}: roughness_rq_um {rq / UM:g} outside the plausible range "
            f"[{MIN_ROUGHNESS_RQ / UM:g}, {MAX_ROUGHNESS_RQ / UM:g}] um")
    return rq


def _limits(doc: Mapping[str, Any]) -> TransmissionLimits:
    tab = doc.get("limits")
    if tab is None:
        return TransmissionLimits()
    where = "[limits]"
    tab = _table(tab, where, {"max_input_speed_rpm", "max_input_torque_nm"})
    speed = _positive(tab, "max_input_speed_rpm", where, RPM)
    torque = _positive(tab, "max_input_torque_nm", where)
    default = TransmissionLimits()
    return TransmissionLimits(
        max_input_speed=speed if speed is not None else default.max_input_speed,
        max_input_torque=torque if torque is not None else default.max_input_torque)


_GEAR_KEYS = {"teeth", "outside_diameter_mm", "root_diameter_mm", "roughness_rq_um"}
_BEARING_KEYS = {"rollers", "inner_race_diameter_mm", "outer_race_diameter_mm",
                 "roller_diameter_mm", "roller_length_mm", "roughness_rq_um"}
_STAGE_KEYS = {"name", "kind", "planets", "normal_module_mm", "normal_pressure_angle_deg",
               "helix_angle_deg", "center_distance_mm", "planet_center_distance_mm",
               "ring_center_distance_mm",
               "face_width_mm", "backlash_sun_planet_mm", "backlash_ring_planet_mm",
               "backlash_planet_planet_mm", "sun", "planet", "outer_planet", "ring", "bearing",
               "equal_spacing"}


def _unknown_keys(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    extra = set(table) - allowed
    if extra:
        raise TransmissionError(f"{where}: unknown field(s) {sorted(extra)}")


def _table(tab: Any, where: str, allowed: set[str]) -> Mapping[str, Any]:
    """``tab`` as a TOML table with only ``allowed`` keys, else a TransmissionError naming
    ``where``."""
    if not isinstance(tab, Mapping):
        raise TransmissionError(f"{where}: must be a table")
    _unknown_keys(tab, allowed, where)
    return tab


def _material(doc: Mapping[str, Any]) -> Material | None:
    mat = doc.get("material")
    if mat is None:
        return None
    where = "[material]"
    _unknown_keys(mat, {"youngs_modulus_gpa", "poisson_ratio", "density_kg_m3"}, where)
    e = _positive(mat, "youngs_modulus_gpa", where, GPA, required=True)
    nu = _req(mat, "poisson_ratio", where)
    if not 0.0 <= nu < 0.5:
        raise TransmissionError(f"{where}: poisson_ratio must be in [0, 0.5), got {nu}")
    rho = _positive(mat, "density_kg_m3", where, required=True)
    return Material(e, float(nu), rho)


def _gear(tab: Any, member: str, role: str, where: str, material: Material | None) -> Gear:
    if not isinstance(tab, Mapping):
        raise TransmissionError(f"{where}: '{role}' must be a table with at least 'teeth'")
    _unknown_keys(tab, _GEAR_KEYS, f"{where}.{role}")
    teeth = _req(tab, "teeth", f"{where}.{role}", int)
    if teeth < 5:
        raise TransmissionError(f"{where}.{role}: teeth must be an integer >= 5, got {teeth}")
    w = f"{where}.{role}"
    return Gear(member=member, role=role, teeth=teeth,
                outside_diameter=_positive(tab, "outside_diameter_mm", w, MM),
                root_diameter=_positive(tab, "root_diameter_mm", w, MM),
                roughness_rq=_roughness(tab, w, required=False),
                material=material)


def _bearing(tab: Any, where: str, material: Material | None) -> PlanetBearing | None:
    if tab is None:
        return None
    w = f"{where}.bearing"
    tab = _table(tab, w, _BEARING_KEYS)
    rollers = _req(tab, "rollers", w, int)
    if rollers < 3:
        raise TransmissionError(f"{w}: rollers must be an integer >= 3, got {rollers}")
    b = PlanetBearing(
        rollers=rollers,
        inner_race_diameter=_positive(tab, "inner_race_diameter_mm", w, MM, True),
        outer_race_diameter=_positive(tab, "outer_race_diameter_mm", w, MM, True),
        roller_diameter=_positive(tab, "roller_diameter_mm", w, MM, True),
        roller_length=_positive(tab, "roller_length_mm", w, MM, True),
        roughness_rq=_required(_roughness(tab, w, required=True)),
        material=material)
    gap = b.outer_race_diameter - b.inner_race_diameter - 2 * b.roller_diameter
    if abs(gap) > 0.05 * b.roller_diameter:
        raise TransmissionError(
            f"{w}: race diameters {b.inner_race_diameter / MM:g} / {b.outer_race_diameter / MM:g} mm "
            f"do not fit rollers of {b.roller_diameter / MM:g} mm "
            f"(outer - inner - 2 d_roller = {gap / MM:.3f} mm)")
    if rollers * b.roller_diameter > math.pi * b.pitch_diameter:
        raise TransmissionError(f"{w}: {rollers} rollers of {b.roller_diameter / MM:g} mm do not fit "
                                f"on a pitch circle of {b.pitch_diameter / MM:g} mm")
    return b


def _stage(tab: Mapping[str, Any], number: int, material: Material | None) -> Stage:
    where = f"stage {number}"
    if not isinstance(tab, Mapping):
        raise TransmissionError(f"{where}: must be a table")
    name = str(tab.get("name", f"stage{number}"))
    where = f"stage {number} ({name})"
    kind = tab.get("kind", "single")
    if kind not in ("single", "double", "compound"):
        raise TransmissionError(f"{where}: kind must be 'single', 'double' or 'compound', "
                                f"got {kind!r}")
    planets = _req(tab, "planets", where, int)
    if planets < 1:
        raise TransmissionError(f"{where}: planets must be >= 1, got {planets}")
    if kind == "compound":
        return _compound_stage(tab, number, name, planets, material)
    _unknown_keys(tab, _STAGE_KEYS - _COMPOUND_ONLY_KEYS, where)
    for role in ("sun", "planet", "ring") + (("outer_planet",) if kind == "double" else ()):
        if role not in tab:
            raise TransmissionError(f"{where}: missing gear '{role}'")
    if kind == "single" and "outer_planet" in tab:
        raise TransmissionError(f"{where}: 'outer_planet' given for a single-planet stage")

    n = number
    sun = _gear(tab["sun"], f"s{n}", "sun", where, material)
    planet = _gear(tab["planet"], f"p{n}", "planet", where, material)
    ring = _gear(tab["ring"], f"r{n}", "ring", where, material)
    gears = [sun, planet]
    zs, zp, zr = sun.teeth, planet.teeth, ring.teeth
    if kind == "single":
        # Zr = Zs + 2 Zp holds only for unshifted designs (the paper's stages 1-3 are profile
        # shifted), so only the ordering that any working single-planet set must have is checked.
        if zr <= zs + zp:
            raise TransmissionError(
                f"{where}: inconsistent tooth counts: ring {zr} must exceed sun + planet "
                f"({zs} + {zp}) for the planet to fit between sun and ring")
    else:
        outer = _gear(tab["outer_planet"], f"q{n}", "outer_planet", where, material)
        gears.append(outer)
        if zr <= zs + zp + outer.teeth:
            raise TransmissionError(
                f"{where}: inconsistent tooth counts: ring {zr} must exceed sun + inner + outer "
                f"planet ({zs} + {zp} + {outer.teeth}) in a double-planet stage")
    gears.append(ring)
    equal_spacing = bool(tab.get("equal_spacing", True))

    common = _mesh_common(tab, where, name, planets)
    a_w = _positive(tab, "center_distance_mm", where, MM)
    a_pp = _positive(tab, "planet_center_distance_mm", where, MM)
    meshes: tuple[Mesh, ...]
    if kind == "single":
        meshes = (
            Mesh(f"{name} sun-planet", "sun_planet", gear_a=sun, gear_b=planet, center_distance=a_w,
                 backlash=_positive(tab, "backlash_sun_planet_mm", where, MM), **common),
            Mesh(f"{name} ring-planet", "ring_planet", gear_a=planet, gear_b=ring,
                 center_distance=a_w,
                 backlash=_positive(tab, "backlash_ring_planet_mm", where, MM), **common),
        )
    else:
        outer = gears[2]
        # Ring-outer-planet centre distance is the outer planet's orbit radius; not the same as
        # the sun-inner-planet one, so it is its own field (geometry-based models need it).
        meshes = (
            Mesh(f"{name} sun-planet", "sun_planet", gear_a=sun, gear_b=planet, center_distance=a_w,
                 backlash=_positive(tab, "backlash_sun_planet_mm", where, MM), **common),
            Mesh(f"{name} planet-planet", "planet_planet", gear_a=planet, gear_b=outer,
                 center_distance=a_pp,
                 backlash=_positive(tab, "backlash_planet_planet_mm", where, MM), **common),
            Mesh(f"{name} ring-planet", "ring_planet", gear_a=outer, gear_b=ring,
                 center_distance=_positive(tab, "ring_center_distance_mm", where, MM),
                 backlash=_positive(tab, "backlash_ring_planet_mm", where, MM), **common),
        )
    bearing = _bearing(tab.get("bearing"), where, material)
    stage = Stage(name=name, number=n, kind=kind, planets=planets, gears=tuple(gears),
                  meshes=meshes, bearing=bearing, equal_spacing=equal_spacing)
    _check_assembly(stage, where)
    _check_tip_clearance(stage, where)
    return stage


_COMPOUND_ONLY_KEYS = {"gears", "meshes", "pins"}
_COMPOUND_KEYS = {"name", "kind", "planets", "normal_module_mm", "normal_pressure_angle_deg",
                  "helix_angle_deg", "face_width_mm", "bearing", "equal_spacing"} | \
    _COMPOUND_ONLY_KEYS
_COMPOUND_GEAR_KEYS = _GEAR_KEYS | {"role"}
_COMPOUND_MESH_KEYS = {"gears", "center_distance_mm", "backlash_mm"}
_MESH_KIND = {("sun", "planet"): "sun_planet", ("planet", "planet"): "planet_planet",
              ("planet", "ring"): "ring_planet"}


def _compound_stage(tab: Mapping[str, Any], number: int, name: str, planets: int,
                    material: Material | None) -> Stage:
    """A compound stage: gears named by the file (their member names), their meshes and the
    planet pins (stepped planets), one carrier ``c<n>``; see the README's file format."""
    where = f"stage {number} ({name})"
    _unknown_keys(tab, _COMPOUND_KEYS, where)
    gear_tabs = tab.get("gears")
    if not isinstance(gear_tabs, Mapping) or not gear_tabs:
        raise TransmissionError(f"{where}: a compound stage needs a [stages.gears] table "
                                f"(member name -> {{ role, teeth, ... }})")
    carrier = f"c{number}"
    gears: dict[str, Gear] = {}
    for member, gt in gear_tabs.items():
        w = f"{where}.gears.{member}"
        if member == carrier:
            raise TransmissionError(f"{w}: {carrier!r} is the carrier's name")
        if not isinstance(gt, Mapping):
            raise TransmissionError(f"{w}: must be a table with 'role' and 'teeth'")
        _unknown_keys(gt, _COMPOUND_GEAR_KEYS, w)
        role = gt.get("role")
        if role not in ("sun", "planet", "ring"):
            raise TransmissionError(f"{w}: role must be 'sun', 'planet' or 'ring', got {role!r}")
        g = _gear({k: v for k, v in gt.items() if k != "role"}, member, role, where, material)
        gears[member] = replace(g, member=member)
    if not any(g.role == "planet" for g in gears.values()):
        raise TransmissionError(f"{where}: a compound stage needs at least one planet gear")
    pins = []
    pinned: set[str] = set()
    for pin in tab.get("pins", []):
        if not isinstance(pin, list) or len(pin) < 2:
            raise TransmissionError(f"{where}: each entry of 'pins' lists the two or more planet "
                                    f"gears of one stepped planet, got {pin!r}")
        for m in pin:
            if m not in gears or gears[m].role != "planet":
                raise TransmissionError(f"{where}: pins: {m!r} is not a planet gear of this stage")
            if m in pinned:
                raise TransmissionError(f"{where}: pins: planet gear {m!r} is on two pins")
            pinned.add(m)
        pins.append(tuple(pin))
    pins += [(m,) for m, g in gears.items() if g.role == "planet" and m not in pinned]

    common = _mesh_common(tab, where, name, planets)
    mesh_tabs = tab.get("meshes")
    if not isinstance(mesh_tabs, list) or not mesh_tabs:
        raise TransmissionError(f"{where}: a compound stage needs 'meshes', a list of gear "
                                f"pairs (e.g. [[\"s_small\", \"p_short\"], ...])")
    meshes, seen = [], set()
    for mt in mesh_tabs:
        if isinstance(mt, list):
            mt = {"gears": mt}
        if not isinstance(mt, Mapping):
            raise TransmissionError(f"{where}: meshes: each mesh is a pair [a, b] or a table "
                                    f"{{ gears = [a, b], center_distance_mm, backlash_mm }}")
        _unknown_keys(mt, _COMPOUND_MESH_KEYS, f"{where}.meshes")
        pair = mt.get("gears")
        if not isinstance(pair, list) or len(pair) != 2 or pair[0] == pair[1]:
            raise TransmissionError(f"{where}: meshes: a mesh joins two different gears, "
                                    f"got {pair!r}")
        for m in pair:
            if m not in gears:
                raise TransmissionError(f"{where}: meshes: unknown gear {m!r} (gears of this "
                                        f"stage: {', '.join(gears)})")
        ga, gb = gears[pair[0]], gears[pair[1]]
        if (ga.role, gb.role) not in _MESH_KIND:
            ga, gb = gb, ga
        kind = _MESH_KIND.get((ga.role, gb.role))
        if kind is None:
            raise TransmissionError(f"{where}: meshes: a {ga.role} cannot mesh a {gb.role} "
                                    f"({pair[0]}-{pair[1]}); meshes are sun-planet, "
                                    f"planet-planet or planet-ring")
        key = frozenset(pair)
        if key in seen:
            raise TransmissionError(f"{where}: meshes: {pair[0]}-{pair[1]} listed twice")
        seen.add(key)
        if kind == "planet_planet" and any(ga.member in p and gb.member in p for p in pins):
            raise TransmissionError(f"{where}: meshes: {ga.member} and {gb.member} are on one "
                                    f"pin and cannot mesh")
        w = f"{where}.meshes"
        meshes.append(Mesh(f"{name} {ga.member}-{gb.member}", kind, gear_a=ga, gear_b=gb,
                           center_distance=_positive(mt, "center_distance_mm", w, MM),
                           backlash=_positive(mt, "backlash_mm", w, MM), **common))
    meshed = {m for me in meshes for m in (me.gear_a.member, me.gear_b.member)}
    idle = [m for m in gears if m not in meshed]
    if idle:
        raise TransmissionError(f"{where}: gear(s) {', '.join(idle)} take part in no mesh")
    for pin in pins:
        if len(pin) == 1 and sum(pin[0] in (me.gear_a.member, me.gear_b.member)
                                 for me in meshes) < 2:
            raise TransmissionError(f"{where}: planet {pin[0]} meshes only one gear: a planet "
                                    f"carries load only between two meshes")
    # Ring-planet meshes in the order of the gear table: sun meshes first (results list them so)
    bearing = _bearing(tab.get("bearing"), where, material)
    stage = Stage(name=name, number=number, kind="compound", planets=planets,
                  gears=tuple(gears.values()), meshes=tuple(meshes), bearing=bearing,
                  pins=tuple(pins), equal_spacing=bool(tab.get("equal_spacing", True)))
    _check_assembly(stage, where)
    _check_tip_clearance(stage, where)
    return stage


def _carrier_frame_speeds(stage: Stage, reference: str) -> dict[str, float] | None:
    """Speeds of a stage's gears with its carrier at ω_c = 1 and the gear ``reference`` held
    (the carrier-frame mesh constraints of Eq. 1, Janakiraman et al. 2017); None if they do not
    determine the other gears (a gear free to turn)."""
    import numpy as np  # local: the data layer needs numpy only for this small solve

    names = [g.member for g in stage.gears]
    col = {m: i for i, m in enumerate(names)}
    rows, rhs = [], []
    for me in stage.meshes:
        za, zb = me.gear_a.teeth, me.gear_b.teeth
        r = np.zeros(len(names))
        if me.internal:  # −z_a ω_a + z_r ω_r − (z_r − z_a) ω_c = 0
            r[col[me.gear_a.member]] -= za
            r[col[me.gear_b.member]] += zb
            rhs.append(float(zb - za))
        else:  # z_a ω_a + z_b ω_b − (z_a + z_b) ω_c = 0
            r[col[me.gear_a.member]] += za
            r[col[me.gear_b.member]] += zb
            rhs.append(float(za + zb))
        rows.append(r)
    for pin in stage.planet_pins:  # gears of one pin turn together
        for m in pin[1:]:
            r = np.zeros(len(names))
            r[col[pin[0]]], r[col[m]] = 1.0, -1.0
            rows.append(r)
            rhs.append(0.0)
    r = np.zeros(len(names))
    r[col[reference]] = 1.0
    rows.append(r)
    rhs.append(0.0)
    a = np.array(rows)
    if np.linalg.matrix_rank(a) < len(names):
        return None
    w, *_ = np.linalg.lstsq(a, np.array(rhs), rcond=None)
    if np.max(np.abs(a @ w - np.array(rhs))) > 1e-9:
        return None
    return {m: float(w[col[m]]) for m in names}


def _check_assembly(stage: Stage, where: str) -> None:
    """Assembly condition of N equally spaced identical planet branches.

    Notes
    -----
    Turn the carrier by 2π/N with one central gear (the ring, else the first sun) held: branch 1
    moves to the place of branch 2. A new, identical branch fits at the place left free if every
    other central gear A has turned by a whole number of its teeth there:
    z_A ω_A / (N ω_c) ∈ ℤ with ω_A from the carrier-frame mesh constraints. This gives
    (z_s + z_r)/N for a single-planet set and (z_r − z_s)/N for a double-planet set (Müller 1982;
    the same argument for any compound set), and for stepped planets it holds with the
    teeth of each step in a fixed phase on the pin (as manufactured).

    References
    ----------
    Müller, H. W. (1982). Epicyclic Drive Trains: Analysis, Synthesis and Applications. Wayne
    State University Press.
    """
    n = stage.planets
    if not stage.equal_spacing or n < 2:
        return
    central = [g for g in stage.gears if g.role in ("sun", "ring")]
    if len(central) < 2:
        return
    ref = next((g for g in central if g.role == "ring"), central[0])
    w = _carrier_frame_speeds(stage, ref.member)
    if w is None:
        return
    for g in central:
        if g is ref:
            continue
        teeth = g.teeth * w[g.member] / n
        if abs(teeth - round(teeth)) > 1e-9:
            if stage.kind == "single":
                rule = f"(Zs + Zr)/N integer, got ({g.teeth} + {ref.teeth})/{n}"
            elif stage.kind == "double":
                rule = f"(Zr - Zs)/N integer, got ({ref.teeth} - {g.teeth})/{n}"
            else:
                rule = (f"z ω/(N ω_c) integer for {g.member} with {ref.member} held, "
                        f"got {teeth:.4g}")
            raise TransmissionError(
                f"{where}: inconsistent tooth counts: {n} equally spaced planets need {rule}; "
                f"set equal_spacing = false for unequal spacing")


def _check_tip_clearance(stage: Stage, where: str) -> None:
    """Neighbouring planet branches must not overlap: for two planet gears that share a plane
    (the same gear, or two gears that mesh), the tip circles of one in branch k and the other
    in branch k + 1 (turned by 2π/N) must not intersect: distance of centres > (d_a1 + d_a2)/2.
    Needs the centre distances and tip diameters; skipped where the file does not give them."""
    n = stage.planets
    if n < 2:
        return
    centres = planet_centres(stage)
    tips = {g.member: g.outside_diameter for g in stage.gears if g.role in ("planet",
                                                                             "outer_planet")}
    pairs = {(m, m) for m in tips}
    pairs |= {(me.gear_a.member, me.gear_b.member) for me in stage.meshes
              if me.kind == "planet_planet"}
    turn = 2 * math.pi / n
    c, s_ = math.cos(turn), math.sin(turn)
    for x, y in sorted(pairs):
        if x not in centres or y not in centres or tips[x] is None or tips[y] is None:
            continue
        for u, v in ((x, y), (y, x)):
            (ux, uy), (vx, vy) = centres[u], centres[v]
            vx2, vy2 = c * vx - s_ * vy, s_ * vx + c * vy  # v of the next branch
            dist = math.hypot(vx2 - ux, vy2 - uy)
            need = 0.5 * (_required(tips[u]) + _required(tips[v]))   # both checked above
            if dist <= need:
                raise TransmissionError(
                    f"{where}: {n} planets do not fit: the tip circles of {u} and the "
                    f"neighbouring branch's {v} overlap (centre distance {dist / MM:.2f} mm, "
                    f"tip radii sum {need / MM:.2f} mm)")


def transmission_from_dict(doc: Mapping[str, Any], path: str = "") -> Transmission:
    """Build and validate a :class:`Transmission` from a parsed TOML document."""
    _unknown_keys(doc, {"name", "source", "material", "stages", "configuration",
                        "shift_elements", "gears", "limits", "support_bearings", "seals"},
                   "top level")
    material = _material(doc)
    limits = _limits(doc)
    stage_tabs = doc.get("stages")
    if not isinstance(stage_tabs, list) or not stage_tabs:
        raise TransmissionError("no [[stages]] defined")
    stages = tuple(_stage(t, i + 1, material) for i, t in enumerate(stage_tabs))
    names = [s.name for s in stages]
    if len(set(names)) != len(names):
        raise TransmissionError(f"duplicate stage names in {names}")
    cfg = doc.get("configuration")
    if not isinstance(cfg, Mapping):
        raise TransmissionError("missing [configuration] table")
    _unknown_keys(cfg, {"connections", "input", "output", "free_members"}, "[configuration]")
    free = cfg.get("free_members", [])
    if not isinstance(free, list) or not all(isinstance(m, str) and m for m in free):
        raise TransmissionError("[configuration] free_members must be a list of member names")
    owner: dict[str, str] = {}
    for st in stages:
        for m in st.members:
            if m in owner:
                raise TransmissionError(f"member name {m!r} is used by stage {owner[m]} and by "
                                        f"stage {st.name}")
            owner[m] = st.name
    for m in free:
        if m in owner:
            what = f"stage {owner[m]}" if owner[m] != "free" else "free_members twice"
            raise TransmissionError(f"free member {m!r}: the name is already used by {what}")
        owner[m] = "free"
    members = set(owner)
    planets = {m for st in stages for m in st.planet_members}

    def check_member(m: Any, where: str) -> str:
        if not isinstance(m, str) or m not in members:
            raise TransmissionError(
                f"{where}: unknown member {m!r} (known: {', '.join(sorted(members))})")
        if m in planets:
            raise TransmissionError(f"{where}: planet {m!r} cannot be connected, "
                                    "braked or used as input/output")
        return m

    connections = []
    seen: dict[str, int] = {}
    for i, group in enumerate(cfg.get("connections", [])):
        if not isinstance(group, list) or len(group) < 2:
            raise TransmissionError(f"connection {i + 1}: must list at least two members")
        for m in group:
            check_member(m, f"connection {group}")
            if m in seen:
                raise TransmissionError(f"connection {group}: member {m!r} is already in "
                                        f"connection {seen[m] + 1}; merge them into one set")
            seen[m] = i
        connections.append(tuple(group))
    if "input" not in cfg or "output" not in cfg:
        raise TransmissionError("[configuration] needs 'input' and 'output' members")
    inp = check_member(cfg["input"], "input")
    out = check_member(cfg["output"], "output")
    for grp in connections:
        if inp in grp and out in grp:
            raise TransmissionError(f"input {inp!r} and output {out!r} are permanently connected")
    if inp == out:
        raise TransmissionError(f"input and output are the same member {inp!r}")

    elements = {}
    for ename, etab in (doc.get("shift_elements") or {}).items():
        where = f"shift element {ename}"
        if not isinstance(etab, Mapping):
            raise TransmissionError(f"{where}: must be a table with 'type' and 'members'")
        _unknown_keys(etab, {"type", "members", "drag", "locks"}, where)
        etype = etab.get("type")
        if etype not in ("brake", "clutch", "one_way"):
            raise TransmissionError(f"{where}: type must be 'brake', 'clutch' or 'one_way', "
                                    f"got {etype!r}")
        emembers = etab.get("members")
        if not isinstance(emembers, list) or not emembers:
            raise TransmissionError(f"{where}: 'members' must be a non-empty list")
        for m in emembers:
            check_member(m, where)
        if etype == "clutch" and len(emembers) != 2:
            raise TransmissionError(f"{where}: a clutch joins exactly two members, got {emembers}")
        if etype == "brake" and len(emembers) != 1:
            raise TransmissionError(f"{where}: a brake holds exactly one member to the housing "
                                    f"(list connected members in [configuration]), got {emembers}")
        locks = 0
        if etype == "one_way":
            if len(emembers) not in (1, 2):
                raise TransmissionError(f"{where}: a one-way clutch holds one member to the "
                                        f"housing or acts between two, got {emembers}")
            lk = etab.get("locks")
            if lk not in ("negative", "positive"):
                raise TransmissionError(
                    f"{where}: a one-way clutch needs locks = \"negative\" or \"positive\": the "
                    f"direction of {emembers[0]}'s rotation (relative to "
                    f"{emembers[1] if len(emembers) > 1 else 'the housing'}) that it blocks")
            locks = -1 if lk == "negative" else 1
        elif "locks" in etab:
            raise TransmissionError(f"{where}: 'locks' is only for type = \"one_way\"")
        elements[ename] = ShiftElement(ename, etype, tuple(emembers),
                                       _clutch_drag(etab.get("drag"), where), locks=locks)

    gear_tab = doc.get("gears")
    if not isinstance(gear_tab, Mapping) or not gear_tab:
        raise TransmissionError("missing [gears] table (gear -> engaged shift elements)")
    gears: dict[int | str, tuple[str, ...]] = {}
    for gname, engaged in gear_tab.items():
        number = parse_gear(gname)
        if isinstance(number, str) and any(isinstance(k, str) and k.upper() == number.upper()
                                           for k in gears):
            raise TransmissionError(f"gear {gname!r} defined twice (names are not case sensitive)")
        if number == 0:
            raise TransmissionError("gear 'N'/0 is neutral and must not be in [gears]")
        if number in gears:
            raise TransmissionError(f"gear {gname!r} defined twice")
        if not isinstance(engaged, list):
            raise TransmissionError(f"gear {gname}: must list engaged shift elements")
        for e in engaged:
            if e not in elements:
                raise TransmissionError(
                    f"gear {gname}: unknown shift element {e!r} (known: {', '.join(sorted(elements))})")
        if len(set(engaged)) != len(engaged):
            raise TransmissionError(f"gear {gname}: shift element listed twice in {engaged}")
        gears[number] = tuple(engaged)

    return Transmission(name=str(doc.get("name", Path(path).stem if path else "transmission")),
                        stages=stages, connections=tuple(connections), input=inp, output=out,
                        shift_elements=elements, gears=gears, source=str(doc.get("source", "")),
                        path=str(path), limits=limits,
                        support_bearings=tuple(_spin_parts(doc, "support_bearings", check_member)),
                        seals=tuple(_spin_parts(doc, "seals", check_member)),
                        free_members=tuple(free))


#: Largest transmission file read, bytes (a guard against being handed a device or a huge file).
MAX_FILE_BYTES = 1_000_000


_DRAG_KEYS = {"interfaces", "inner_radius_mm", "outer_radius_mm", "clearance_mm",
              "cooling_flow_l_min", "groove_factor"}
L_MIN = 1e-3 / 60.0  #: 1 L/min in m³/s


def _clutch_drag(tab: Any, where: str) -> ClutchDrag | None:
    """The ``drag`` table of a shift element (None if absent)."""
    if tab is None:
        return None
    w = f"{where}.drag"
    tab = _table(tab, w, _DRAG_KEYS)
    n = _req(tab, "interfaces", w, int)
    if isinstance(n, bool) or n < 1:
        raise TransmissionError(f"{w}: interfaces must be an integer >= 1, got {n}")
    ri = _positive(tab, "inner_radius_mm", w, MM, required=True)
    ro = _positive(tab, "outer_radius_mm", w, MM, required=True)
    if ro <= ri:
        raise TransmissionError(f"{w}: outer_radius_mm ({ro / MM:g}) must exceed "
                                f"inner_radius_mm ({ri / MM:g})")
    h = _positive(tab, "clearance_mm", w, MM, required=True)
    if h >= 0.1 * ri:
        raise TransmissionError(f"{w}: clearance_mm {h / MM:g} is not small against the inner "
                                f"radius {ri / MM:g} mm (the thin-film drag model needs h << r)")
    flow = _req(tab, "cooling_flow_l_min", w)
    if not (math.isfinite(flow) and flow >= 0):
        raise TransmissionError(f"{w}: cooling_flow_l_min must be >= 0, got {flow}")
    groove = tab.get("groove_factor", 1.0)
    if isinstance(groove, bool) or not isinstance(groove, (int, float)) or not 0 < groove <= 1:
        raise TransmissionError(f"{w}: groove_factor must be a number in (0, 1], got {groove!r}")
    return ClutchDrag(interfaces=int(n), inner_radius=ri, outer_radius=ro, clearance=h,
                      cooling_flow=float(flow) * L_MIN, groove_factor=float(groove))


def _spin_parts(doc: Mapping[str, Any], key: str, check_member) -> list:
    """``[[support_bearings]]`` or ``[[seals]]``: name, one or two members and their data."""
    tabs = doc.get(key, [])
    if not isinstance(tabs, list):
        raise TransmissionError(f"'{key}' must be an array of tables ([[{key}]])")
    out: list[SupportBearing | Seal] = []
    names: set[str] = set()
    for i, tab in enumerate(tabs):
        where = f"{key}[{i + 1}]"
        data_keys = {"pitch_diameter_mm", "f0"} if key == "support_bearings" else {
            "friction_torque_nm"}
        tab = _table(tab, where, {"name", "members"} | data_keys)
        name = str(tab.get("name", f"{key}{i + 1}"))
        where = f"{key} {name}"
        if name in names:
            raise TransmissionError(f"{where}: duplicate name")
        names.add(name)
        members = tab.get("members")
        if not isinstance(members, list) or len(members) not in (1, 2):
            raise TransmissionError(f"{where}: 'members' must list one member (to the housing) "
                                    f"or two (between them), got {members!r}")
        for m in members:
            check_member(m, where)
        if key == "support_bearings":
            out.append(SupportBearing(name, tuple(members),
                                      _positive(tab, "pitch_diameter_mm", where, MM, True),
                                      _positive(tab, "f0", where, 1.0, True)))
        else:
            out.append(Seal(name, tuple(members),
                            _positive(tab, "friction_torque_nm", where, 1.0, True)))
    return out


#: Bundled transmissions besides the default (``gearloss transmissions`` lists them).
GALLERY_PACKAGE_DIR = "gallery"


def gallery() -> dict[str, Any]:
    """Bundled transmissions: gallery name (file stem) -> resource of its TOML file. The
    default 8-speed is listed as ``zf8hp70``."""
    data = resources.files("gearloss_core").joinpath("data")
    out = {Path(DEFAULT_TRANSMISSION).stem: data.joinpath(DEFAULT_TRANSMISSION)}
    for ref in sorted(data.joinpath(GALLERY_PACKAGE_DIR).iterdir(), key=lambda r: r.name):
        if ref.name.endswith(".toml"):
            out[ref.name[:-5]] = ref
    return out


def load_transmission(path: str | Path | None = None) -> Transmission:
    """Load a transmission TOML file, or a bundled one by its gallery name (default: the
    bundled 8-speed), and validate its stages, connections, shift elements and gear table.

    Each gear state is checked on its own when it is used (:class:`~gearloss_core.evaluation.powerflow.
    GearTrain`), so that one bad gear does not block the others (``gearloss check`` lists each
    gear's ratio or error).
    """
    if path is None:
        ref = resources.files("gearloss_core").joinpath("data", DEFAULT_TRANSMISSION)
        text, where = ref.read_text(encoding="utf-8"), str(ref)
    else:
        given = Path(path)
        p: Path | None = given
        where = str(given)
        if not given.exists():
            bundled = gallery()
            if str(path) not in bundled:
                raise TransmissionError(f"transmission file not found: {p} (nor a bundled "
                                        f"transmission: {', '.join(bundled)})")
            ref = bundled[str(path)]
            p, where = None, str(ref)
            text = ref.read_text(encoding="utf-8")
        elif not given.is_file():
            raise TransmissionError(f"{where}: not a regular file")
        try:
            if p is not None:
                if p.stat().st_size > MAX_FILE_BYTES:
                    raise TransmissionError(f"{where}: {p.stat().st_size} bytes, larger than "
                                            f"any transmission file ({MAX_FILE_BYTES} bytes at "
                                            f"most)")
                text = p.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise TransmissionError(f"{where}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} "
                                    f"at offset {exc.start}); TOML files are UTF-8") from None
        except OSError as exc:
            raise TransmissionError(f"{where}: cannot read: {exc.strerror or exc}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TransmissionError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:
        raise TransmissionError(f"{where}: not valid TOML: arrays or tables nested too "
                                "deeply") from None
    try:
        trans = transmission_from_dict(doc, where)
    except TransmissionError as exc:
        raise TransmissionError(f"{where}: {exc}") from None
    except (TypeError, AttributeError, RecursionError) as exc:  # a value of a shape not checked
        raise TransmissionError(f"{where}: malformed transmission data "
                                f"({type(exc).__name__}: {exc})") from None
    # Meshes whose macro-geometry is given must be able to work (loss models need them);
    # files with tooth counts only (kinematics/torques) skip this.
    for mesh in trans.meshes:
        if all(v is not None for v in (mesh.normal_module, mesh.normal_pressure_angle,
                                       mesh.helix_angle, mesh.center_distance, mesh.face_width,
                                       mesh.gear_a.outside_diameter, mesh.gear_a.root_diameter,
                                       mesh.gear_b.outside_diameter, mesh.gear_b.root_diameter)):
            try:
                mesh_geometry(mesh)
            except TransmissionError as exc:
                raise TransmissionError(f"{where}: {exc}") from None
    return trans
