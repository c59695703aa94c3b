"""The data model of a transmission: gears, planet bearings, meshes, planetary stages (simple,
double-planet, compound), shift elements, operating limits, the :class:`Transmission` itself, and
gear names. Frozen dataclasses in SI units; :mod:`gearloss_core.gearbox.transmission` reads them from
TOML files and checks them.

Member names follow the paper's notation *i m* (Janakiraman, Kahraman & Talbot 2017, §2.1): a role
letter and the stage number, ``s1`` (sun of stage 1), ``p1`` (planet), ``c1`` (carrier), ``r1``
(ring). A double-planet stage has an inner planet ``p`` meshing the sun and an outer planet ``q``
meshing the ring and the inner planet. A compound stage (``kind = "compound"``: stepped planets,
Ravigneaux sets) names its gears itself and lists its meshes; its carrier is ``c<n>``. Free members
(``[configuration] free_members``) are shafts that belong to no stage (an input shaft that reaches
the gear sets only through clutches, an intermediate shaft).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Mapping

from .validity import DEFAULT_MAX_INPUT_SPEED, DEFAULT_MAX_INPUT_TORQUE

#: Plausible RMS roughness of gear flanks and bearing races, m: 0.01 µm (superfinished) to 5 µm
#: (coarse, unground). An assumption bounding user input; a value outside is a unit mistake.
MIN_ROUGHNESS_RQ = 0.01 * 1e-6
MAX_ROUGHNESS_RQ = 5.0 * 1e-6


class TransmissionError(ValueError):
    """A transmission definition that cannot describe a working gear train."""


@dataclass(frozen=True)
class Material:
    """Elastic and mass properties of a gear or bearing material (SI)."""

    youngs_modulus: float  #: Pa
    poisson_ratio: float  #: -
    density: float  #: kg/m^3


@dataclass(frozen=True)
class Gear:
    """One gear of a stage. Geometry fields are ``None`` when the file does not give them
    (kinematics and torques need only the tooth count; loss models need the rest)."""

    member: str  #: member name, e.g. ``"s1"``
    role: str  #: ``"sun" | "planet" | "outer_planet" | "ring"`` (compound stages: no outer_planet)
    teeth: int
    outside_diameter: float | None = None  #: m (tip diameter; the ring's is its inner tip circle)
    root_diameter: float | None = None  #: m
    roughness_rq: float | None = None  #: m, RMS roughness of the flanks
    material: Material | None = None

    @property
    def internal(self) -> bool:
        return self.role == "ring"


@dataclass(frozen=True)
class PlanetBearing:
    """Cylindrical roller planet bearing (paper Table 2), SI units."""

    rollers: int
    inner_race_diameter: float  #: m
    outer_race_diameter: float  #: m
    roller_diameter: float  #: m
    roller_length: float  #: m
    roughness_rq: float  #: m, RMS roughness of rollers and races
    material: Material | None = None

    @property
    def pitch_diameter(self) -> float:
        """Roller-set pitch diameter d_m = (d_inner + d_outer)/2, m."""
        return 0.5 * (self.inner_race_diameter + self.outer_race_diameter)


@dataclass(frozen=True)
class Mesh:
    """One gear mesh kind of a stage (``count`` identical meshes, one per planet branch).

    ``gear_a`` is the central/inner gear (sun, or inner planet), ``gear_b`` the partner (planet,
    outer planet or ring). Geometry fields are ``None`` when not given.
    """

    name: str  #: e.g. ``"RS1 sun-planet"``
    kind: str  #: ``"sun_planet" | "planet_planet" | "ring_planet"``
    stage: str
    gear_a: Gear
    gear_b: Gear
    count: int  #: number of identical meshes (planet branches)
    normal_module: float | None = None  #: m
    normal_pressure_angle: float | None = None  #: rad
    helix_angle: float | None = None  #: rad (at the reference circle)
    center_distance: float | None = None  #: m, operating centre distance
    face_width: float | None = None  #: m, common face width
    backlash: float | None = None  #: m, transverse backlash

    @property
    def internal(self) -> bool:
        return self.gear_b.internal


@dataclass(frozen=True)
class Stage:
    """A planetary stage: sun, planet(s), carrier, ring, ``planets`` identical branches."""

    name: str
    number: int  #: 1-based stage number, used in member names
    kind: str  #: ``"single" | "double" | "compound"``
    planets: int
    gears: tuple[Gear, ...]
    meshes: tuple[Mesh, ...]
    bearing: PlanetBearing | None = None  #: same bearing in every planet pin (inner and outer)
    #: planet gears grouped by pin: the gears of one pin turn as one body (a stepped planet);
    #: empty: every planet gear on its own pin
    pins: tuple[tuple[str, ...], ...] = ()
    equal_spacing: bool = True

    @cached_property
    def members(self) -> tuple[str, ...]:
        """Member names of this stage: gears plus the carrier."""
        return tuple(g.member for g in self.gears) + (f"c{self.number}",)

    @cached_property
    def planet_members(self) -> tuple[str, ...]:
        """Every planet gear (a stepped planet contributes each of its gears)."""
        return tuple(g.member for g in self.gears if g.role in ("planet", "outer_planet"))

    @cached_property
    def planet_pins(self) -> tuple[tuple[str, ...], ...]:
        """Planet bodies: the gears that share one pin (and one bearing)."""
        if self.pins:
            return self.pins
        return tuple((m,) for m in self.planet_members)

    @cached_property
    def pin_members(self) -> tuple[str, ...]:
        """One representative gear per planet pin (the key of its bearing results)."""
        return tuple(p[0] for p in self.planet_pins)

    def pin_of(self, member: str) -> tuple[str, ...]:
        for p in self.planet_pins:
            if member in p:
                return p
        raise KeyError(member)

    @cached_property
    def carrier(self) -> str:
        return f"c{self.number}"

    def gear(self, role: str) -> Gear:
        for g in self.gears:
            if g.role == role:
                return g
        raise KeyError(role)


@dataclass(frozen=True)
class ClutchDrag:
    """Drag data of a wet multi-plate shift element when it is open (SI units).

    Used by :func:`gearloss_core.physics.drag.open_clutch_drag_torque`.
    """

    interfaces: int  #: friction interfaces (oil films) in the pack
    inner_radius: float  #: m, of the friction faces
    outer_radius: float  #: m
    clearance: float  #: m, running clearance per interface
    cooling_flow: float  #: m³/s, oil supplied to the pack
    groove_factor: float = 1.0  #: multiplier on the film shear torque (1 = flat faces)


@dataclass(frozen=True)
class ShiftElement:
    """A brake (member to the housing), a clutch (two members joined) or a one-way clutch
    (freewheel, sprag: one member to the housing, or two members)."""

    name: str
    type: str  #: ``"brake" | "clutch" | "one_way"``
    members: tuple[str, ...]
    drag: ClutchDrag | None = None  #: open-element drag data; None: no drag modelled
    #: one-way clutches: the sign (+1/-1) of the relative speed ω_a − ω_b (ω_b = 0 for the
    #: housing) that the element locks against; it overruns in the other direction
    locks: int = 0

    @property
    def one_way(self) -> bool:
        return self.type == "one_way"


@dataclass(frozen=True)
class SupportBearing:
    """A shaft support bearing with its load-independent drag (Palmgren M0) only.

    One member: between that member and the housing; two members: between them.
    """

    name: str
    members: tuple[str, ...]
    pitch_diameter: float  #: m
    f0: float  #: Palmgren's factor for bearing type and lubrication, -


@dataclass(frozen=True)
class Seal:
    """A rotating seal (lip seal, sealing ring) with a constant friction torque.

    One member: between that member and the housing; two members: between them.
    """

    name: str
    members: tuple[str, ...]
    friction_torque: float  #: N·m, from the seal's data sheet or a measurement


@dataclass(frozen=True)
class TransmissionLimits:
    """Rated limits of a transmission (``[limits]`` of its file), SI."""

    max_input_speed: float = DEFAULT_MAX_INPUT_SPEED  #: rad/s
    max_input_torque: float = DEFAULT_MAX_INPUT_TORQUE  #: N·m, magnitude (drive and coast)


@dataclass(frozen=True)
class Transmission:
    """A complete multi-stage planetary gear train and its gear table."""

    name: str
    stages: tuple[Stage, ...]
    connections: tuple[tuple[str, ...], ...]
    input: str
    output: str
    shift_elements: Mapping[str, ShiftElement]
    #: gear -> engaged shift elements; numbered gears are ints (1..N forward, -1, -2 reverse),
    #: named ranges (``"M1"``, ``"L"``) strings
    gears: Mapping[int | str, tuple[str, ...]]
    source: str = ""
    path: str = ""
    support_bearings: tuple[SupportBearing, ...] = ()
    seals: tuple[Seal, ...] = ()
    free_members: tuple[str, ...] = ()  #: shafts that belong to no stage
    limits: TransmissionLimits = field(default_factory=TransmissionLimits)

    @property
    def members(self) -> tuple[str, ...]:
        return tuple(m for st in self.stages for m in st.members) + self.free_members

    @property
    def numbered_gears(self) -> tuple[int, ...]:
        """The numbered gears (forward and reverse), in table order (see :func:`gear_sort_key`)."""
        return tuple(sorted((g for g in self.gears if isinstance(g, int)), key=gear_sort_key))

    @property
    def gear_order(self) -> tuple[int | str, ...]:
        """Every gear: forward 1..N, reverse, then named ranges in file order."""
        return tuple(sorted(self.gears, key=gear_sort_key))

    @property
    def meshes(self) -> tuple[Mesh, ...]:
        return tuple(me for st in self.stages for me in st.meshes)

    @property
    def forward_gears(self) -> tuple[int, ...]:
        return tuple(sorted(g for g in self.gears if isinstance(g, int) and g > 0))

    def with_roughness(self, *, rq_range: tuple[float, float] = (MIN_ROUGHNESS_RQ,
                                                                  MAX_ROUGHNESS_RQ),
                       **rq_by_role: float) -> "Transmission":
        """A copy with the RMS roughness (m) of every gear of a role, or of the bearings, replaced.

        Keys: ``sun``, ``planet`` (inner and outer planets), ``ring``, ``bearing``. A value
        outside ``rq_range`` (m; default 0.01–5 µm, see :data:`MIN_ROUGHNESS_RQ`) is refused.
        """
        unknown = set(rq_by_role) - {"sun", "planet", "ring", "bearing"}
        if unknown:
            raise TransmissionError(
                f"unknown roughness target(s) {sorted(unknown)}; use sun, planet, ring or bearing")
        lo, hi = rq_range
        for key, val in rq_by_role.items():
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise TransmissionError(f"roughness for {key} must be a number, got {val!r}")
            if not (math.isfinite(val) and lo <= val <= hi):
                raise TransmissionError(
                    f"roughness for {key} {val * 1e6:g} um outside the plausible range "
                    f"[{lo * 1e6:g}, {hi * 1e6:g}] um")

        def gear_rq(g: Gear) -> Gear:
            role = "planet" if g.role == "outer_planet" else g.role
            return replace(g, roughness_rq=rq_by_role[role]) if role in rq_by_role else g

        stages = []
        for st in self.stages:
            gears = tuple(gear_rq(g) for g in st.gears)
            by_member = {g.member: g for g in gears}
            meshes = tuple(replace(me, gear_a=by_member[me.gear_a.member],
                                   gear_b=by_member[me.gear_b.member]) for me in st.meshes)
            bearing = st.bearing
            if bearing is not None and "bearing" in rq_by_role:
                bearing = replace(bearing, roughness_rq=rq_by_role["bearing"])
            stages.append(replace(st, gears=gears, meshes=meshes, bearing=bearing))
        return replace(self, stages=tuple(stages))


def gear_label(number: int | str) -> str:
    """``3`` -> ``"3"``, ``-1`` -> ``"R"``, ``-2`` -> ``"R2"``, ``0`` -> ``"N"``; a named range
    (``"M1"``) is its own label."""
    if isinstance(number, str):
        return number
    if number > 0:
        return str(number)
    if number == 0:
        return "N"
    return "R" if number == -1 else f"R{-number}"


def mesh_key(stage: Stage, mesh: Mesh) -> str:
    """Key of a mesh in a stage's results: its kind (``sun_planet``, ``planet_planet``,
    ``ring_planet``) where the stage has one mesh of that kind, else ``kind:a-b`` (compound
    stages, e.g. ``sun_planet:s_small-p_short``)."""
    if sum(m.kind == mesh.kind for m in stage.meshes) == 1:
        return mesh.kind
    return f"{mesh.kind}:{mesh.gear_a.member}-{mesh.gear_b.member}"


def gear_sort_key(gear: int | str) -> tuple:
    """Table order: forward gears 1..N, reverse R, R2, …, then named ranges by name."""
    if isinstance(gear, str):
        return (2, 0, gear)
    return (0, gear, "") if gear > 0 else (1, -gear, "")


#: A named range (``M1``, ``L``, ``2nd-manual``): a letter or digit first, then letters, digits,
#: ``-`` or ``_``; not a number, not ``R``/``Rn``, not ``N``/``P``.
_GEAR_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")


def parse_gear(text: str | int) -> int | str:
    """Parse a gear: ``"3"`` -> 3, ``"R"``/``"-1"`` -> -1, ``"R2"`` -> -2, ``"N"`` -> 0; any
    other name (``"M1"``, ``"L"``, ``"2nd-manual"``) is a named range, returned as written
    (whether the transmission has it is checked where it is used)."""
    if isinstance(text, bool):
        raise TransmissionError(f"cannot read gear {text!r}")
    if isinstance(text, int):
        return text
    raw = str(text).strip()
    t = raw.upper()
    if t in ("N", "P", "0"):
        return 0
    if t == "R":
        return -1
    if t.startswith("R") and t[1:].isdigit():
        return -int(t[1:])
    try:
        return int(t)
    except ValueError:
        pass
    if _GEAR_NAME.match(raw):
        return raw
    raise TransmissionError(f"cannot read gear {text!r}: use 1..N, R (or -1), R2, N, or a range "
                            f"name of letters, digits, '-' and '_' (e.g. M1, L, 2nd-manual)")
