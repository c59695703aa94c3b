"""Contact discretization of a helical involute mesh for the mesh loss sums (paper Eqs. 14, 16).

Janakiraman, Kahraman & Talbot (2017) §2.4.1 cut all contact lines of a mesh into K segments and
follow them over L positions of a mesh cycle; the losses are the averages

    P_sliding = (1/L) Σ_λ Σ_κ μ Q w û,        P_rolling = (1/L) Σ_λ Σ_κ Ψ w.

This module provides the segments (length w, load intensity per newton of normal force, equivalent
radius, surface velocities per unit gear speed) in the form of one :class:`ContactGrid` per mesh.

Model (slice model of Li & Kahraman 2010 and Xu et al. 2007): the plane of action is the rectangle
path of contact g_α × face width b. The contact lines in it are straight, inclined at the base helix
angle β_b to the axial direction, and spaced p_bt apart along the line of action. Each point of a
contact line is a transverse (spur) slice: its radii of curvature and its rolling and sliding
velocities are the transverse ones at its position s on the line of action.

References
----------
ISO 21771:2007 §5 (plane of action, contact lines); G. Niemann and H. Winter, *Maschinenelemente*
II, Springer, 1989, §21 (contact lines of helical gears, total contact length);
H. Xu, A. Kahraman, N. E. Anderson and D. G. Maddock, "Prediction of mechanical efficiency of
parallel-axis gear pairs", J. Mech. Des. 129 (2007) 58–68;
S. Li and A. Kahraman, "Prediction of spur gear mechanical power losses using a transient
elastohydrodynamic lubrication model", Tribol. Trans. 53 (2010) 554–563.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..gearbox.geometry import MeshGeometry, transverse_radii_of_curvature

#: Default number of segments per contact line (K) and of mesh positions per cycle (L); chosen by
#: the convergence study in ``tests/test_contact.py`` (doubling both changes the loss proxies of
#: all meshes of the bundled 8-speed by < 0.5 %).
DEFAULT_SEGMENTS = 8
DEFAULT_POSITIONS = 24

#: Load distributions offered by :func:`contact_grid`.
LOAD_DISTRIBUTIONS = ("uniform", "parabolic_stiffness")

#: Default ratio of a tooth pair's stiffness at the ends of the path of contact to its value at
#: the middle, for ``load_distribution="parabolic_stiffness"``. An illustrative assumption for
#: sensitivity studies (the single-pair stiffness of a spur tooth pair drops towards the tips,
#: Weber/Banaschek, see Niemann & Winter II §21), not a calibrated value.
DEFAULT_END_STIFFNESS_RATIO = 0.5


@dataclass(frozen=True, eq=False)
class ContactGrid:
    """Contact segments of one mesh over one mesh cycle.

    All arrays have shape ``(positions, max_segments)`` = (L, M): row λ holds the segments of all
    contact lines in the zone at mesh position λ, padded with zero-length segments (``length`` 0,
    ``q_per_newton`` 0, placed at the pitch point so that every other field stays finite).
    The arrays are read-only (the grid is cached and shared).
    """

    geometry: MeshGeometry
    segments: int  #: K, segments per contact line on each side of the pitch line
    positions: int  #: L, mesh positions per cycle
    load_distribution: str
    mesh_position: np.ndarray  #: (L,), fraction of the mesh cycle (one transverse base pitch), -
    line_of_action_position: np.ndarray  #: (L, M), s of the segment midpoint from T1, m
    face_position: np.ndarray  #: (L, M), axial position of the segment midpoint, 0..b, m
    length: np.ndarray  #: (L, M), segment length w along the contact line, m
    q_per_newton: np.ndarray  #: (L, M), load intensity per newton of total normal force, 1/m
    rho_a: np.ndarray  #: (L, M), transverse radius of curvature of gear a, m
    rho_b: np.ndarray  #: (L, M), transverse radius of curvature of gear b (ring: concave), m
    radius_eq: np.ndarray  #: (L, M), equivalent radius of curvature in the normal plane, m
    u_a_per_omega: np.ndarray  #: (L, M), surface velocity of gear a per rad/s of |ω_a|, m/rad
    u_b_per_omega: np.ndarray  #: (L, M), surface velocity of gear b per rad/s of |ω_a|, m/rad
    normal_force_per_tangential: float  #: F_n / F_t = 1/(cos α_wt cos β_b), -

    @property
    def shape(self) -> tuple[int, int]:
        return self.length.shape

    @property
    def total_contact_length(self) -> np.ndarray:
        """(L,), instantaneous total length of the contact lines, m."""
        return self.length.sum(axis=1)

    @property
    def rolling_velocity_per_omega(self) -> np.ndarray:
        """(L, M), u_r = (u_a + u_b)/2 per rad/s of |ω_a|, m/rad."""
        return 0.5 * (self.u_a_per_omega + self.u_b_per_omega)

    @property
    def sliding_velocity_per_omega(self) -> np.ndarray:
        """(L, M), û = u_a − u_b per rad/s of |ω_a| (signed; 0 at the pitch point), m/rad."""
        return self.u_a_per_omega - self.u_b_per_omega

    def cycle_average(self, per_unit_length) -> float:
        """Mesh-cycle average of a quantity per unit contact length, (1/L) Σ_λ Σ_κ X w.

        Parameters
        ----------
        per_unit_length : array_like, broadcastable to (L, M)
            E.g. μ Q û (W/m) for Eq. 14 or Ψ (W/m) for Eq. 16.

        Returns
        -------
        float
            The average, in the units of ``per_unit_length`` × m.
        """
        x = np.broadcast_to(np.asarray(per_unit_length, dtype=float), self.length.shape)
        # Padding may carry any value: it has zero length, but mask it in case of inf/nan.
        return float(np.where(self.length > 0.0, x * self.length, 0.0).sum() / self.positions)


def normal_force_per_tangential(geometry: MeshGeometry) -> float:
    """Ratio of the total normal tooth force to the transverse tangential force.

    Parameters
    ----------
    geometry : MeshGeometry

    Returns
    -------
    float
        F_n / F_t, -. F_t is the transverse tangential force at the operating pitch circle
        (torque of gear a / r_w,a).

    Notes
    -----
    F_bt = F_t / cos α_wt (transverse force along the line of action),
    F_n = F_bt / cos β_b (normal to the flank).

    References
    ----------
    ISO 6336-1:2006 §5; Niemann & Winter II §21 (tooth forces of helical gears).
    """
    return 1.0 / (math.cos(geometry.operating_pressure_angle) * math.cos(geometry.base_helix_angle))


def equivalent_radius(rho_a, rho_b, base_helix_angle: float, internal: bool):
    """Equivalent (reduced) radius of curvature in the normal plane.

    Parameters
    ----------
    rho_a, rho_b : array_like
        Transverse radii of curvature (magnitudes), m.
    base_helix_angle : float
        β_b, rad.
    internal : bool
        True when gear b's flank is concave (ring gear).

    Returns
    -------
    numpy.ndarray
        R = ρ_a ρ_b / (ρ_b ± ρ_a) / cos β_b, m (+ external, − internal).

    Notes
    -----
    The normal-section radius of curvature of a helical involute flank is its transverse one
    divided by cos β_b; the reduced radius of a convex–convex pair is ρ_a ρ_b/(ρ_a + ρ_b), of a
    convex–concave pair ρ_a ρ_b/(ρ_b − ρ_a).

    References
    ----------
    ISO 6336-2:2006 §5 (zone factor Z_H: ρ_red in the normal section); Niemann & Winter II §21;
    K. L. Johnson, *Contact Mechanics*, Cambridge University Press, 1985, §4.
    """
    rho_a = np.asarray(rho_a, dtype=float)
    rho_b = np.asarray(rho_b, dtype=float)
    denominator = rho_b - rho_a if internal else rho_b + rho_a
    return rho_a * rho_b / denominator / math.cos(base_helix_angle)


def surface_velocities_per_omega(geometry: MeshGeometry, s):
    """Transverse surface (rolling-direction) velocities of both flanks per unit |ω_a|.

    Parameters
    ----------
    geometry : MeshGeometry
    s : array_like
        Position on the line of action from T1, m.

    Returns
    -------
    u_a, u_b : numpy.ndarray
        Velocities of gear a's and gear b's surface relative to the contact point, in the
        direction the contact rolls, per rad/s of gear a's speed relative to the carrier, m/rad.
        Both are ≥ 0 on the line of action (external and internal meshes).

    Notes
    -----
    u_a = |ω_a| ρ_a, u_b = |ω_b| ρ_b with |ω_b| = |ω_a| z_a / z_b, so that u_a = u_b at the pitch
    point and û = u_a − u_b = |ω_a| (1 ± z_a/z_b)(s − s_C) (+ external, − internal). These are the
    transverse velocities of the slice model: the relative velocity of parallel-axis gears is
    perpendicular to the axes, so the sliding velocity is exactly transverse; the entrainment
    component normal to an inclined contact line would be u cos β_b — as Li & Kahraman (2010)
    and Xu et al. (2007), each slice is treated as a spur contact with the transverse velocities.

    References
    ----------
    Niemann & Winter II §21 (sliding velocity); Xu et al. (2007); Li & Kahraman (2010).
    """
    rho_a, rho_b = transverse_radii_of_curvature(geometry, s)
    return rho_a, rho_b * (geometry.teeth_a / geometry.teeth_b)


def contact_line_intervals(geometry: MeshGeometry, positions: int):
    """Axial extent of every contact line in the zone of action at each mesh position.

    Parameters
    ----------
    geometry : MeshGeometry
    positions : int
        L, equally spaced mesh positions over one transverse base pitch.

    Returns
    -------
    s0 : numpy.ndarray, (L, N)
        Position on the line of action of contact line n at the face end y = 0, m.
    y_start, y_end : numpy.ndarray, (L, N)
        Axial interval of the line inside the zone, m; ``y_end <= y_start`` when it is out.

    Notes
    -----
    Line n at position λ: s(y) = s_A + (λ/L + n) p_bt − y tan β_b, 0 ≤ y ≤ b; it is in the zone
    where s_A ≤ s(y) ≤ s_E. N = ⌈ε_α + ε_β⌉ + 1 lines cover every line that can be in the zone.
    """
    g = geometry
    tan_bb = math.tan(g.base_helix_angle)
    n_lines = int(math.ceil(g.transverse_contact_ratio + g.overlap_ratio)) + 1
    shift = np.arange(positions)[:, None] / positions + np.arange(n_lines)[None, :]
    s0 = g.path_start + shift * g.transverse_base_pitch
    b = g.face_width
    if tan_bb > 0.0:
        y_start = np.clip((s0 - g.path_end) / tan_bb, 0.0, b)
        y_end = np.clip((s0 - g.path_start) / tan_bb, 0.0, b)
    else:  # spur: a contact line spans the face if its transverse point is on the path
        inside = (s0 >= g.path_start) & (s0 < g.path_end)
        y_start = np.zeros_like(s0)
        y_end = np.where(inside, b, 0.0)
    return s0, y_start, y_end


def _stiffness_weight(geometry: MeshGeometry, s, end_stiffness_ratio: float):
    # Parabolic single-pair stiffness along the path: 1 in the middle, end_stiffness_ratio at
    # both ends (A and E).
    mid = 0.5 * (geometry.path_start + geometry.path_end)
    half = 0.5 * geometry.path_of_contact_length
    return 1.0 - (1.0 - end_stiffness_ratio) * ((s - mid) / half) ** 2


@lru_cache(maxsize=256)
def contact_grid(geometry: MeshGeometry, segments: int = DEFAULT_SEGMENTS,
                 positions: int = DEFAULT_POSITIONS, load_distribution: str = "uniform",
                 end_stiffness_ratio: float = DEFAULT_END_STIFFNESS_RATIO) -> ContactGrid:
    """Discretize the contact lines of a mesh over one mesh cycle.

    Parameters
    ----------
    geometry : MeshGeometry
        From :func:`gearloss_core.gearbox.geometry.mesh_geometry`.
    segments : int, default :data:`DEFAULT_SEGMENTS`
        K. Each contact line (its part inside the zone of action) is split at the pitch line
        (where the sliding velocity changes sign) and each of the two parts is cut into K equal
        segments. Segments per line, rather than of a fixed length, so that a line just entering
        the zone is resolved as finely as a full one and the total length is exact at every λ.
        (Spur gears: a contact line lies at one s; it is cut into K equal parts on one side.)
    positions : int, default :data:`DEFAULT_POSITIONS`
        L, number of equally spaced mesh positions over one transverse base pitch (mesh cycle).
    load_distribution : {"uniform", "parabolic_stiffness"}
        ``"uniform"``: the normal force is shared uniformly over the instantaneous total contact
        length, q = 1/ℓ(λ). ``"parabolic_stiffness"``: equal mesh deflection of all contact points
        with a local tooth-pair stiffness per unit length that falls parabolically from the middle
        of the path of contact to ``end_stiffness_ratio`` at its ends, q ∝ k(s).
    end_stiffness_ratio : float, default :data:`DEFAULT_END_STIFFNESS_RATIO`
        Used by ``"parabolic_stiffness"`` only, in (0, 1].

    Returns
    -------
    ContactGrid
        Arrays (L, M) with M = 2 K × (⌈ε_α + ε_β⌉ + 1).

    Notes
    -----
    Segment midpoints y_κ split each part [y_0, y_1] of a line (either side of the pitch line)
    into K equal parts; the segment length along the line is w = (y_1 − y_0)/(K cos β_b); its
    position s = s_0 − y_κ tan β_b (midpoint rule: sums of quantities linear in s are exact).
    In both distributions Σ_κ q w = 1 at every λ, so that Q = F_n q (N/m) with
    F_n = F_t / (cos α_wt cos β_b).

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017) §2.4.1, Eqs. 14, 16; ISO 21771:2007 §5; Niemann & Winter
    II §21; Xu et al. (2007); Li & Kahraman (2010).
    """
    if segments < 1 or positions < 1:
        raise ValueError(f"segments and positions must be >= 1, got {segments}, {positions}")
    if load_distribution not in LOAD_DISTRIBUTIONS:
        raise ValueError(f"load_distribution must be one of {LOAD_DISTRIBUTIONS}, "
                         f"got {load_distribution!r}")
    if not 0.0 < end_stiffness_ratio <= 1.0:
        raise ValueError(f"end_stiffness_ratio must be in (0, 1], got {end_stiffness_ratio}")
    g = geometry
    tan_bb, cos_bb = math.tan(g.base_helix_angle), math.cos(g.base_helix_angle)
    s0, y_start, y_end = contact_line_intervals(g, positions)
    y_end = np.maximum(y_end, y_start)
    # Split every line at the pitch line, where the sliding velocity changes sign: the integrands
    # of the loss sums have a kink there (|û|), which a segment straddling it would smear.
    if tan_bb > 0.0:
        y_pitch = np.clip((s0 - g.pitch_point) / tan_bb, y_start, y_end)
    else:
        y_pitch = y_end
    lower = np.stack([y_start, y_pitch], axis=-1)  # (L, N, 2): the two parts of each line
    upper = np.stack([y_pitch, y_end], axis=-1)
    span = upper - lower
    fraction = (np.arange(segments) + 0.5) / segments  # midpoints in (0, 1)
    y = lower[..., None] + span[..., None] * fraction  # (L, N, 2, K)
    s = s0[:, :, None, None] - y * tan_bb
    w = np.broadcast_to((span / (segments * cos_bb))[..., None], y.shape)
    n_pos = positions
    y, s, w = (x.reshape(n_pos, -1) for x in (y, s, w))
    active = w > 0.0
    # Padding sits at the pitch point: finite radii and velocities, zero length.
    s = np.where(active, s, g.pitch_point)
    y = np.where(active, y, 0.0)
    w = np.where(active, w, 0.0)

    if load_distribution == "uniform":
        weight = active.astype(float)
    else:
        weight = np.where(active, _stiffness_weight(g, s, end_stiffness_ratio), 0.0)
    q = weight / (weight * w).sum(axis=1, keepdims=True)

    rho_a, rho_b = transverse_radii_of_curvature(g, s)
    u_a, u_b = surface_velocities_per_omega(g, s)
    radius = equivalent_radius(rho_a, rho_b, g.base_helix_angle, g.internal)
    arrays = dict(line_of_action_position=s, face_position=y, length=w, q_per_newton=q,
                  rho_a=rho_a, rho_b=rho_b, radius_eq=radius, u_a_per_omega=u_a,
                  u_b_per_omega=u_b)
    for a in arrays.values():
        a.setflags(write=False)
    mesh_position = np.arange(positions) / positions
    mesh_position.setflags(write=False)
    return ContactGrid(geometry=g, segments=segments, positions=positions,
                       load_distribution=load_distribution, mesh_position=mesh_position,
                       normal_force_per_tangential=normal_force_per_tangential(g), **arrays)
