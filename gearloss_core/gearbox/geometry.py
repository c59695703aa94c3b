"""Involute helical gear mesh geometry (transverse plane), external and internal meshes.

Standard involute relations (e.g. ISO 21771:2007; Litvin & Fuentes, *Gear Geometry and Applied
Theory*, 2nd ed., ch. 10). Everything here is SI: metres and radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .transmission_data import Mesh, Stage, TransmissionError


def involute(angle: float) -> float:
    """inv(α) = tan α − α."""
    return math.tan(angle) - angle


@dataclass(frozen=True)
class MeshTransverseGeometry:
    """Transverse-plane quantities of one mesh that the power flow and the loss models share.

    Attributes are for gear a (``*_a``) and gear b (``*_b``) of :class:`~gearloss_core.Mesh`.
    """

    transverse_module: float  #: m_t = m_n / cos β, m
    transverse_pressure_angle: float  #: α_t = atan(tan α_n / cos β), rad
    base_helix_angle: float  #: β_b = asin(sin β cos α_n), rad
    operating_pressure_angle: float  #: α_wt from cos α_wt = a cos α_t / a_w, rad
    center_distance: float  #: operating centre distance a_w, m
    pitch_radius_a: float  #: operating pitch radius of gear a, m
    pitch_radius_b: float  #: operating pitch radius of gear b, m
    base_radius_a: float  #: m
    base_radius_b: float  #: m
    internal: bool


def mesh_transverse_geometry(mesh: Mesh) -> MeshTransverseGeometry:
    """Transverse geometry of a mesh from its normal module, pressure and helix angle and
    operating centre distance.

    Notes
    -----
    m_t = m_n / cos β;  tan α_t = tan α_n / cos β;  sin β_b = sin β cos α_n;
    r_b = z m_t cos α_t / 2;  reference centre distance a = m_t (z_b ± z_a)/2 (− internal);
    cos α_wt = a cos α_t / a_w;  operating pitch radii r_w = r_b / cos α_wt (ISO 21771, §4–5).

    Raises
    ------
    TransmissionError
        If data are missing or the centre distance cannot be reached by an involute mesh.
    """
    missing = [k for k in ("normal_module", "normal_pressure_angle", "helix_angle",
                           "center_distance") if getattr(mesh, k) is None]
    if missing:
        raise TransmissionError(f"{mesh.name}: geometry needs {', '.join(missing)}")
    mn, an, beta, aw = mesh.normal_module, mesh.normal_pressure_angle, mesh.helix_angle, \
        mesh.center_distance
    assert mn is not None and an is not None and beta is not None and aw is not None  # above
    za, zb = mesh.gear_a.teeth, mesh.gear_b.teeth
    mt = mn / math.cos(beta)
    at = math.atan(math.tan(an) / math.cos(beta))
    bb = math.asin(math.sin(beta) * math.cos(an))
    rba = 0.5 * za * mt * math.cos(at)
    rbb = 0.5 * zb * mt * math.cos(at)
    a_ref = 0.5 * mt * ((zb - za) if mesh.internal else (zb + za))
    cos_awt = a_ref * math.cos(at) / aw
    if not 0.0 < cos_awt < 1.0:
        raise TransmissionError(
            f"{mesh.name}: operating centre distance {aw * 1e3:.3f} mm cannot be reached by this "
            f"mesh (reference centre distance {a_ref * 1e3:.3f} mm gives cos(alpha_wt) = "
            f"{cos_awt:.4f})")
    awt = math.acos(cos_awt)
    return MeshTransverseGeometry(
        transverse_module=mt, transverse_pressure_angle=at, base_helix_angle=bb,
        operating_pressure_angle=awt, center_distance=aw,
        pitch_radius_a=rba / cos_awt, pitch_radius_b=rbb / cos_awt,
        base_radius_a=rba, base_radius_b=rbb, internal=mesh.internal)


# --------------------------------------------------------------------------------------------
# Full mesh geometry: line of action, path of contact, contact ratios
# --------------------------------------------------------------------------------------------
#
# Coordinate along the line of action (transverse plane): ``s`` is the distance from T1, the point
# where the line of action touches gear a's base circle, measured towards the contact zone. Then
# gear a's transverse radius of curvature is rho_a = s everywhere on the line. For an external
# mesh T2 (gear b's tangent point) lies at s = T1T2 and rho_b = T1T2 - s. For an internal mesh
# (gear b = ring) T2 lies *behind* T1, at s = -T1T2, and the ring's concave flank has
# rho_b = T1T2 + s (magnitude).  ISO 21771:2007 §5.4; Litvin & Fuentes (2004) §10.


@dataclass(frozen=True)
class MeshGeometry:
    """Geometry of one involute (helical or spur) mesh: circles, line of action, path of contact
    and contact ratios. SI units. Gear a is :attr:`Mesh.gear_a` (sun or planet, always external),
    gear b is :attr:`Mesh.gear_b` (planet or ring).

    Positions on the line of action are distances ``s`` from T1 (gear a's base-tangent point)
    towards the contact zone, so that gear a's radius of curvature at ``s`` is ``s``.
    """

    name: str  #: mesh name, e.g. ``"RS1 sun-planet"``
    internal: bool  #: True when gear b is an internal (ring) gear
    teeth_a: int
    teeth_b: int
    face_width: float  #: common face width b, m
    normal_module: float  #: m_n, m
    transverse_module: float  #: m_t = m_n / cos β, m
    normal_pressure_angle: float  #: α_n, rad
    transverse_pressure_angle: float  #: α_t (reference), rad
    helix_angle: float  #: β at the reference circle, rad
    base_helix_angle: float  #: β_b, rad
    operating_pressure_angle: float  #: α_wt (transverse, at the operating pitch circles), rad
    operating_helix_angle: float  #: β_w, tan β_w = tan β_b / cos α_wt, rad
    reference_center_distance: float  #: a = m_t (z_b ± z_a)/2, m
    center_distance: float  #: operating centre distance a_w, m
    base_radius_a: float  #: r_b,a, m
    base_radius_b: float  #: r_b,b, m
    pitch_radius_a: float  #: operating pitch radius r_w,a, m
    pitch_radius_b: float  #: operating pitch radius r_w,b, m
    tip_radius_a: float  #: r_a,a, m
    tip_radius_b: float  #: r_a,b (ring: radius of its inner tip circle), m
    root_radius_a: float  #: r_f,a, m
    root_radius_b: float  #: r_f,b (ring: outer root circle), m
    transverse_base_pitch: float  #: p_bt = π m_t cos α_t, m
    normal_base_pitch: float  #: p_bn = π m_n cos α_n, m
    line_of_action_length: float  #: T1T2 = a_w sin α_wt, m
    pitch_point: float  #: s of the pitch point C, = r_w,a sin α_wt, m
    path_start: float  #: s where gear b's tip circle cuts the line of action (A if a drives), m
    path_end: float  #: s where gear a's tip circle cuts the line of action (E if a drives), m
    tip_relief_length: float  #: length removed from each end of the path (chamfer/relief), m
    path_of_contact_length: float  #: g_α = path_end - path_start, m
    transverse_contact_ratio: float  #: ε_α = g_α / p_bt
    overlap_ratio: float  #: ε_β = b tan β_b / p_bt = b sin β / (π m_n)
    total_contact_ratio: float  #: ε_γ = ε_α + ε_β

    @property
    def min_radius_of_curvature(self) -> float:
        """Smallest transverse radius of curvature on the active path (either gear), m."""
        rho_a, rho_b = transverse_radii_of_curvature(
            self, np.array([self.path_start, self.path_end]))
        return float(min(rho_a.min(), rho_b.min()))


def transverse_radii_of_curvature(geometry: MeshGeometry, s):
    """Transverse radii of curvature of both flanks at positions on the line of action.

    Parameters
    ----------
    geometry : MeshGeometry
    s : array_like
        Distance from T1 (gear a's base-tangent point) along the line of action, m.

    Returns
    -------
    rho_a, rho_b : numpy.ndarray
        Radii of curvature of gear a's and gear b's flank, m (magnitudes; for an internal mesh
        gear b's flank is concave).

    Notes
    -----
    The radius of curvature of an involute at a point equals its distance from the base-tangent
    point: ρ_a = s; external ρ_b = T1T2 − s; internal ρ_b = T1T2 + s with T1T2 = a_w sin α_wt.

    References
    ----------
    ISO 21771:2007 §5.4; F. L. Litvin and A. Fuentes, *Gear Geometry and Applied Theory*, 2nd ed.,
    Cambridge University Press, 2004, ch. 10; G. Niemann and H. Winter, *Maschinenelemente* II,
    Springer, 1989, §21.
    """
    s = np.asarray(s, dtype=float)
    t1t2 = geometry.line_of_action_length
    rho_b = t1t2 + s if geometry.internal else t1t2 - s
    return s.copy(), rho_b


def _tangent_length(tip_radius: float, base_radius: float) -> float:
    # Distance from the base-tangent point to where a circle of radius tip_radius cuts the
    # line of action: sqrt(r_a^2 - r_b^2).
    return math.sqrt(tip_radius ** 2 - base_radius ** 2)


@lru_cache(maxsize=256)
def mesh_geometry(mesh: Mesh, tip_relief_length: float = 0.0) -> MeshGeometry:
    """Full involute geometry of a mesh and a check that it can work.

    Parameters
    ----------
    mesh : Mesh
        Needs normal module, normal pressure angle, helix angle, operating centre distance, face
        width and both gears' tip and root diameters.
    tip_relief_length : float, default 0
        Length, m, taken off *each* end of the geometric path of contact along the line of
        action, to represent tip chamfers or tip relief that keep the real contact off the very
        tip. The paper gives no such data, so the default is 0 (the full geometric path).

    Returns
    -------
    MeshGeometry

    Raises
    ------
    TransmissionError
        Naming the mesh and the problem: missing data; centre distance unreachable; a tip circle
        inside its base circle; tip-to-root interference (no clearance); contact starting inside
        gear a's base circle (interference, the flank would need to be undercut); gear a's tip
        beyond gear b's base-tangent point; tips that do not reach (no contact); ε_α < 1.

    Notes
    -----
    On top of :func:`mesh_transverse_geometry`:

    * T1T2 = a_w sin α_wt; pitch point s_C = r_w,a sin α_wt.
    * Gear a's tip: s_E = √(r_a,a² − r_b,a²).
    * Gear b's tip: external s_A = T1T2 − √(r_a,b² − r_b,b²); internal (ring tip circle is the
      inner circle) s_A = √(r_a,b² − r_b,b²) − T1T2.
    * g_α = s_E − s_A;  ε_α = g_α / p_bt with p_bt = π m_t cos α_t;
      ε_β = b tan β_b / p_bt = b sin β / (π m_n);  ε_γ = ε_α + ε_β.
    * Tip clearance: external a_w − r_a,a − r_f,b > 0 and a_w − r_a,b − r_f,a > 0; internal
      r_f,b − a_w − r_a,a > 0 and r_a,b − a_w − r_f,a > 0.

    Not checked: generating undercut of the tooth root (needs the tool and profile shift),
    trochoid and tip interference of internal gears other than at T1, tooth-tip thickness.

    References
    ----------
    ISO 21771:2007, *Gears — Cylindrical involute gears and gear pairs — Concepts and geometry*,
    §4–5 (base circles, line of action, path of contact, contact ratios); ISO 6336-1:2006 §4
    (ε_α, ε_β, ε_γ); G. Niemann and H. Winter, *Maschinenelemente* II, Springer, 1989, §21;
    Litvin & Fuentes (2004) ch. 10.
    """
    name = mesh.name
    tg = mesh_transverse_geometry(mesh)
    missing = [label for label, value in (
        ("face width", mesh.face_width),
        (f"{mesh.gear_a.member} outside diameter", mesh.gear_a.outside_diameter),
        (f"{mesh.gear_b.member} outside diameter", mesh.gear_b.outside_diameter),
        (f"{mesh.gear_a.member} root diameter", mesh.gear_a.root_diameter),
        (f"{mesh.gear_b.member} root diameter", mesh.gear_b.root_diameter)) if value is None]
    if missing:
        raise TransmissionError(f"{name}: geometry needs {', '.join(missing)}")
    # present (checked above and by mesh_transverse_geometry); local names for the type checker
    face_width, mn, an, beta = (mesh.face_width, mesh.normal_module, mesh.normal_pressure_angle,
                                mesh.helix_angle)
    assert face_width is not None and mn is not None and an is not None and beta is not None
    if not tip_relief_length >= 0.0:
        raise TransmissionError(f"{name}: tip_relief_length must be >= 0, got {tip_relief_length}")
    za, zb = mesh.gear_a.teeth, mesh.gear_b.teeth
    a, b = mesh.gear_a, mesh.gear_b
    aw, awt, internal = tg.center_distance, tg.operating_pressure_angle, tg.internal
    rba, rbb = tg.base_radius_a, tg.base_radius_b
    assert a.outside_diameter is not None and b.outside_diameter is not None
    assert a.root_diameter is not None and b.root_diameter is not None
    raa, rab = 0.5 * a.outside_diameter, 0.5 * b.outside_diameter
    rfa, rfb = 0.5 * a.root_diameter, 0.5 * b.root_diameter
    mm = 1e3

    for gear, ra, rb in ((a, raa, rba), (b, rab, rbb)):
        if ra <= rb:
            raise TransmissionError(
                f"{name}: tip circle of {gear.member} (diameter {2 * ra * mm:.3f} mm) lies inside "
                f"its base circle (diameter {2 * rb * mm:.3f} mm): no involute flank at the tip")
    if internal:
        if rfb <= rab:
            raise TransmissionError(f"{name}: ring {b.member} root diameter must exceed its "
                                    f"(inner) tip diameter")
        clearances = ((a, b, rfb - aw - raa), (b, a, rab - aw - rfa))
    else:
        if rfa >= raa or rfb >= rab:
            raise TransmissionError(f"{name}: root diameter must be below tip diameter")
        clearances = ((a, b, aw - raa - rfb), (b, a, aw - rab - rfa))
    for tip_gear, root_gear, c in clearances:
        if c <= 0.0:
            raise TransmissionError(
                f"{name}: tip of {tip_gear.member} interferes with the root of {root_gear.member} "
                f"(tip clearance {c * mm:.3f} mm at centre distance {aw * mm:.3f} mm)")

    t1t2 = aw * math.sin(awt)
    s_pitch = tg.pitch_radius_a * math.sin(awt)
    s_end = _tangent_length(raa, rba)
    gb = _tangent_length(rab, rbb)
    s_start = gb - t1t2 if internal else t1t2 - gb
    if s_start < 0.0:
        raise TransmissionError(
            f"{name}: contact would start {-s_start * mm:.3f} mm inside the base circle of "
            f"{a.member} (tip of {b.member} passes the base-tangent point T1): involute "
            f"interference, the flank of {a.member} would have to be undercut")
    if not internal and s_end > t1t2:
        raise TransmissionError(
            f"{name}: tip circle of {a.member} reaches {(s_end - t1t2) * mm:.3f} mm beyond the "
            f"base-tangent point T2 of {b.member}: involute interference at the root of "
            f"{b.member}")
    if s_end <= s_start:
        raise TransmissionError(
            f"{name}: tip circles do not overlap on the line of action (path of contact "
            f"{(s_end - s_start) * mm:.3f} mm): centre distance {aw * mm:.3f} mm too large or "
            f"tip diameters too small for contact")
    # The deepest contact point on each flank must lie on the tooth, i.e. outside (ring: inside)
    # its root circle; otherwise the mating tip would have to cut into the root.
    deepest_b = math.hypot(rbb, t1t2 + s_end if internal else t1t2 - s_end)
    for gear, r_contact, r_root, outside in ((a, math.hypot(rba, s_start), rfa, True),
                                             (b, deepest_b, rfb, not internal)):
        if (r_contact <= r_root) if outside else (r_contact >= r_root):
            raise TransmissionError(
                f"{name}: deepest contact on {gear.member} at diameter {2 * r_contact * mm:.3f} mm "
                f"lies beyond its root diameter {2 * r_root * mm:.3f} mm")
    s_start += tip_relief_length
    s_end -= tip_relief_length
    g_alpha = s_end - s_start
    p_bt = math.pi * tg.transverse_module * math.cos(tg.transverse_pressure_angle)
    eps_alpha = g_alpha / p_bt
    if eps_alpha < 1.0:
        raise TransmissionError(
            f"{name}: transverse contact ratio {eps_alpha:.3f} < 1 (path of contact "
            f"{g_alpha * mm:.3f} mm, transverse base pitch {p_bt * mm:.3f} mm): one tooth pair "
            f"leaves contact before the next engages")
    eps_beta = face_width * math.tan(tg.base_helix_angle) / p_bt
    return MeshGeometry(
        name=name, internal=internal, teeth_a=za, teeth_b=zb, face_width=face_width,
        normal_module=mn, transverse_module=tg.transverse_module,
        normal_pressure_angle=an,
        transverse_pressure_angle=tg.transverse_pressure_angle, helix_angle=beta,
        base_helix_angle=tg.base_helix_angle, operating_pressure_angle=awt,
        operating_helix_angle=math.atan(math.tan(tg.base_helix_angle) / math.cos(awt)),
        reference_center_distance=aw * math.cos(awt) / math.cos(tg.transverse_pressure_angle),
        center_distance=aw, base_radius_a=rba, base_radius_b=rbb,
        pitch_radius_a=tg.pitch_radius_a, pitch_radius_b=tg.pitch_radius_b,
        tip_radius_a=raa, tip_radius_b=rab, root_radius_a=rfa, root_radius_b=rfb,
        transverse_base_pitch=p_bt,
        normal_base_pitch=math.pi * mn * math.cos(an),
        line_of_action_length=t1t2, pitch_point=s_pitch, path_start=s_start, path_end=s_end,
        tip_relief_length=tip_relief_length, path_of_contact_length=g_alpha,
        transverse_contact_ratio=eps_alpha, overlap_ratio=eps_beta,
        total_contact_ratio=eps_alpha + eps_beta)


def planet_centres(stage: Stage) -> dict[str, tuple[float, float]]:
    """Centre of each planet gear in the carrier frame, m (branch 1; gears of one pin share a
    centre). A planet meshing a sun or the ring lies at that mesh's centre distance from the
    axis; one meshing an already placed planet at their centre distance from it, turned
    forward (positive angle). Planets whose centres the file's centre distances do not fix
    are left out."""
    meshes = stage.meshes
    radius: dict[tuple[str, ...], float] = {}
    links: list[tuple[tuple[str, ...], tuple[str, ...], float]] = []
    for me in meshes:
        a, b = me.gear_a, me.gear_b
        cd = me.center_distance
        if cd is None and me.kind == "ring_planet" and stage.kind == "double" \
                and me.normal_module is not None:
            mt = me.normal_module / math.cos(me.helix_angle or 0.0)
            cd = 0.5 * mt * (b.teeth - a.teeth)
        if cd is None:
            continue
        if me.kind == "sun_planet":
            radius.setdefault(stage.pin_of(b.member), cd)
        elif me.kind == "ring_planet":
            radius.setdefault(stage.pin_of(a.member), cd)
        else:
            links.append((stage.pin_of(a.member), stage.pin_of(b.member), cd))
    placed: dict[tuple[str, ...], tuple[float, float]] = {}
    for pin in stage.planet_pins:
        if pin in radius:
            placed[pin] = (radius[pin], 0.0)
            break
    changed = True
    while changed:
        changed = False
        for p1, p2, d in links:
            for known, new in ((p1, p2), (p2, p1)):
                if known in placed and new not in placed and new in radius:
                    x, y = placed[known]
                    r1, r2 = math.hypot(x, y), radius[new]
                    c = (r1 ** 2 + r2 ** 2 - d ** 2) / (2 * r1 * r2)
                    if -1 < c < 1:
                        ang = math.atan2(y, x) + math.acos(c)
                        placed[new] = (r2 * math.cos(ang), r2 * math.sin(ang))
                        changed = True
    return {m: xy for pin, xy in placed.items() for m in pin}
