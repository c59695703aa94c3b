"""Planet bearing (cylindrical roller bearing) losses: roller load distribution, race line contacts,
EHL rolling loss (paper Eq. 19), load-dependent published terms (SKF sliding friction, Palmgren),
and catalogue totals as cross-checks.

Planet bearing kinematics (carrier frame): the inner race is the pin, fixed in the carrier; the
outer race is the planet bore, rotating at ω_p − ω_c relative to the carrier; the rollers orbit
with the cage. The radial load direction is fixed relative to the pin (it follows the mesh forces,
which are fixed in the carrier frame), so the load zone is stationary on the inner race.

Units: SI in and out. The catalogue formulas (SKF, Palmgren) are stated in their native units (mm,
N, r/min, mm²/s, N·mm); the functions here convert internally.
"""

from __future__ import annotations


import numpy as np

from .ehl import (film_thickness_pan_hamrock,
                  rolling_loss_density, rolling_traction_goksem_hargreaves)

from ..units import RPM

#: Palmgren line-contact deflection constant, δ = 3.84e-5 Q^0.9 / l^0.8 (δ in mm, Q in N, l in mm)
#: per roller–race contact (Palmgren; quoted in Harris & Kotzalas, *Rolling Bearing Analysis*,
#: 5th ed. (2007), vol. 1, ch. 6 (contact deformation); secondary: equation number not checked).
PALMGREN_LINE_DEFLECTION = 3.84e-5


# ------------------------------------------------------------------------------------------------
# Geometry and kinematics
# ------------------------------------------------------------------------------------------------

def race_contact_radii(inner_race_diameter, outer_race_diameter, roller_diameter):
    """Equivalent radii of the inner (convex–convex) and outer (convex–concave) race contacts, m.

    Notes
    -----
    R_i = r r_i/(r + r_i), R_o = r r_o/(r_o − r) with r = D/2, r_i = d_i/2, r_o = d_o/2.

    References
    ----------
    Harris & Kotzalas (2007), vol. 1, ch. 2 (curvature sums of cylindrical roller bearings).
    """
    r = 0.5 * roller_diameter
    ri, ro = 0.5 * inner_race_diameter, 0.5 * outer_race_diameter
    return r * ri / (r + ri), r * ro / (ro - r)


def planet_bearing_rolling_speed(omega_planet, inner_race_diameter, outer_race_diameter):
    """Surface rolling speed u_r of both race contacts (pin fixed, outer race at ω_planet), m/s.

    Notes
    -----
    Pure rolling, inner race at rest: cage speed ω_cage = ω_o d_o/(d_i + d_o); the surface
    speed relative to each contact is u_r = |ω_o| d_i d_o / (2 (d_i + d_o)) at both races
    (u1 = u2 = u_r, entraining speed ũ = u_r, no sliding).

    References
    ----------
    Harris & Kotzalas (2007), vol. 1, ch. 8 (rolling bearing kinematics, cage speed).
    """
    di, do = inner_race_diameter, outer_race_diameter
    return np.abs(np.asarray(omega_planet, dtype=float)) * di * do / (2.0 * (di + do))


def cage_speed(omega_planet, inner_race_diameter, outer_race_diameter):
    """Cage (roller orbit) speed relative to the pin, rad/s: ω_o d_o/(d_i + d_o) (pure rolling)."""
    return np.asarray(omega_planet, dtype=float) * outer_race_diameter / (
        inner_race_diameter + outer_race_diameter)


# ------------------------------------------------------------------------------------------------
# Roller load distribution
# ------------------------------------------------------------------------------------------------

def roller_load_distribution(radial_load, rollers: int, roller_length: float,
                             diametral_clearance: float = 0.0, cage_angle=0.0,
                             iterations: int = 60):
    """Roller loads of a radially loaded cylindrical roller bearing (Stribeck/Harris).

    Parameters
    ----------
    radial_load : array_like, shape (n,)
        F_r, N (≥ 0).
    rollers : int
        Z, number of rollers.
    roller_length : float
        Effective roller length l, m.
    diametral_clearance : float, default 0
        P_d, m (0: line-to-line fit, load zone ±90°).
    cage_angle : array_like, shape (k,), default 0
        Angular positions ψ_0 of roller 0 from the load line, rad (averaging over a roller pitch
        removes the dependence on the cage position).
    iterations : int, default 60
        Bisection steps on the ring deflection (clearance case only).

    Returns
    -------
    Q : numpy.ndarray, shape (n, k, Z)
        Roller loads, N. ψ_j = ψ_0 + 2πj/Z.
    psi : numpy.ndarray, shape (k, Z)
        Roller angles, rad.

    Notes
    -----
    Q_j = K_n (δ_r cos ψ_j − P_d/2)₊^(10/9), radial equilibrium F_r = Σ_j Q_j cos ψ_j, with the
    line-contact stiffness of one roller (two contacts in series) from Palmgren's
    δ = 3.84e-5 Q^0.9 / l^0.8 (mm, N). With P_d = 0 the stiffness cancels:
    Q_j = F_r cos^(10/9) ψ_j / Σ_k cos^(19/9) ψ_k over |ψ| < 90° (Stribeck's distribution for line
    contact); otherwise δ_r solves the equilibrium by bisection.

    References
    ----------
    T. A. Harris and M. N. Kotzalas, *Rolling Bearing Analysis*, 5th ed. (2007), vol. 1, ch. 7
    (distribution of internal loading, radial load), ch. 6 (line-contact deflection);
    R. Stribeck (1901).
    """
    fr = np.maximum(np.atleast_1d(np.asarray(radial_load, dtype=float)), 0.0)
    psi0 = np.atleast_1d(np.asarray(cage_angle, dtype=float))
    psi = psi0[:, None] + 2.0 * np.pi * np.arange(rollers)[None, :] / rollers  # (k, Z)
    c = np.cos(psi)
    c = np.where(np.abs(c) < 1e-12, 0.0, c)  # a roller exactly at ±90° carries no load
    if diametral_clearance <= 0.0:
        shape = np.where(c > 0.0, np.maximum(c, 0.0) ** (10.0 / 9.0), 0.0)  # (k, Z)
        denom = (shape * c).sum(axis=-1)  # (k,)
        return fr[:, None, None] * (shape / denom[:, None])[None, :, :], psi
    l_mm = roller_length * 1e3
    # δ_roller (mm) = 2 · 3.84e-5 Q^0.9 / l^0.8  ->  Q = K δ^(1/0.9), K in N/mm^(10/9)
    k_n = (l_mm ** 0.8 / (2.0 * PALMGREN_LINE_DEFLECTION)) ** (1.0 / 0.9)
    half_pd = 0.5 * diametral_clearance * 1e3

    def force(delta):  # delta (n,) mm -> (n, k) radial force, and loads (n, k, Z)
        d = np.maximum(delta[:, None, None] * c[None] - half_pd, 0.0)
        q = k_n * d ** (10.0 / 9.0)
        return (q * c[None]).sum(axis=-1), q

    lo = np.zeros_like(fr)
    hi = np.full_like(fr, half_pd + 1e-3)
    for _ in range(60):  # grow the bracket until it carries the load (any clearance)
        short = force(hi)[0].min(axis=-1) < fr
        if not short.any():
            break
        hi = np.where(short, 2.0 * hi, hi)
    lo = np.broadcast_to(lo[:, None], (fr.size, psi0.size)).copy()
    hi = np.broadcast_to(hi[:, None], (fr.size, psi0.size)).copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        d = np.maximum(mid[:, :, None] * c[None] - half_pd, 0.0)
        f = (k_n * d ** (10.0 / 9.0) * c[None]).sum(axis=-1)
        low = f < fr[:, None]
        lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
    d = np.maximum(0.5 * (lo + hi)[:, :, None] * c[None] - half_pd, 0.0)
    q = k_n * d ** (10.0 / 9.0)
    # rescale so that equilibrium holds exactly (bisection residual)
    f = (q * c[None]).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(f > 0, fr[:, None] / np.where(f > 0, f, 1.0), 0.0)
    return q * scale[:, :, None], psi


# ------------------------------------------------------------------------------------------------
# EHL rolling loss of the race contacts (paper Eq. 19 with a physics-based Ψ)
# ------------------------------------------------------------------------------------------------

def ehl_race_rolling_loss(roller_loads, roller_length, u_roll, radius_inner, radius_outer, eta0,
                          alpha, e_prime, rq_roller, rq_race, thermal_factor=1.0):
    """EHL rolling loss of all roller–race contacts, Σ [Ψ w]_inner + [Ψ w]_outer (Eq. 19).

    Parameters
    ----------
    roller_loads : array_like, shape (n, k, Z)
        Q_j, N (k cage positions; the loss is averaged over them).
    roller_length : float or array_like, shape (n,)
        l, m (load uniform along the roller: w' = Q/l).
    u_roll : array_like, shape (n,)
        Surface rolling speed of both contacts, m/s.
    radius_inner, radius_outer : float or array_like, shape (n,)
        Equivalent radii of the inner and outer contacts, m.
    eta0, alpha : array_like, shape (n,)
        Inlet viscosity (Pa·s), pressure–viscosity coefficient (1/Pa).
    e_prime : float
        Effective modulus, Pa.
    rq_roller, rq_race : float
        RMS roughness, m.
    thermal_factor : array_like, default 1
        Multiplier on the rolling traction (e.g. a thermal reduction), shape broadcastable to (n,).

    Returns
    -------
    power : numpy.ndarray, shape (n,)
        W.
    min_film_parameter : numpy.ndarray, shape (n,)
        Smallest h_min/S_co over the loaded contacts (NaN if none).

    Notes
    -----
    Ψ = f_l (u1 + u2) = 2 f_l u_r per unit length with the Goksem–Hargreaves f_l
    (:func:`gearloss_core.physics.ehl.rolling_traction_goksem_hargreaves`), w = l.

    References
    ----------
    Janakiraman, Kahraman & Talbot (2017), Eq. 19; Biboulet & Houpert (2010), eq. (39).
    """
    q = np.asarray(roller_loads, dtype=float)
    n = q.shape[0]

    def per_point(x):  # scalar, or one value per point (n,) -> broadcastable to (n, k, Z)
        x = np.asarray(x, dtype=float)
        if not x.ndim:
            return x
        return (x if x.shape == (n,) else np.broadcast_to(x, (n,)))[:, None, None]

    length = per_point(roller_length)
    w = q / length  # (n, k, Z)
    u = per_point(u_roll)
    e0 = per_point(eta0)
    al = per_point(alpha)
    ep = per_point(e_prime)
    tf = per_point(np.broadcast_to(np.asarray(thermal_factor, dtype=float), (n,)))
    total = np.zeros(n)
    lam_min = np.full(n, np.inf)
    sco = np.hypot(per_point(rq_roller), per_point(rq_race))
    loaded = w > 0.0
    for radius in (per_point(radius_inner), per_point(radius_outer)):
        f_l = rolling_traction_goksem_hargreaves(u, w, radius, e0, al, ep)
        psi = rolling_loss_density(tf * f_l, u, u)
        total += np.where(loaded, psi * length, 0.0).sum(axis=-1).mean(axis=-1)
        _, h_min = film_thickness_pan_hamrock(u, w, radius, e0, al, ep)
        lam = np.where(loaded, h_min / sco, np.inf)
        lam_min = np.minimum(lam_min, lam.min(axis=(-1, -2)))
    return total, np.where(np.isfinite(lam_min), lam_min, np.nan)


# ------------------------------------------------------------------------------------------------
# Load-dependent terms and catalogue totals (cross-checks)
# ------------------------------------------------------------------------------------------------

#: SKF four-component model constants for cylindrical roller bearings (SKF rolling bearings
#: catalogue, "Friction" section; the forms confirmed there, S2 from a secondary source):
#: S2 (radial sliding geometry constant, secondary), μ_bl (boundary sliding friction, SKF's
#: typical 0.15), μ_EHL (full-film sliding friction for mineral oils, 0.02), φ_bl constants.
SKF_S1 = 0.16
SKF_S2 = 0.0015
SKF_MU_BL = 0.15
SKF_MU_EHL = 0.02
#: SKF rolling frictional constant R1 for cage-guided cylindrical roller bearings: 1.09e-6 as
#: recalled from the SKF catalogue table (UNCONFIRMED here; a parameter of skf_rolling_moment).
SKF_R1 = 1.09e-6

#: Palmgren factors for cylindrical roller bearings with cage (Palmgren 1959; Harris & Kotzalas,
#: *Rolling Bearing Analysis*, 2007; values as quoted by secondary sources):
PALMGREN_F0 = 3.0
PALMGREN_F1 = 0.0003


def skf_boundary_weighting(speed_rpm, nu_cst, pitch_diameter_mm):
    """SKF weighting factor of the sliding friction, φ_bl = exp(−2.6e-8 (n ν)^1.4 d_m).

    Units: n in r/min, ν in mm²/s, d_m in mm (SKF catalogue, "The SKF model for calculating the
    frictional moment").
    """
    x = np.abs(np.asarray(speed_rpm, dtype=float)) * np.asarray(nu_cst, dtype=float)
    return np.exp(-2.6e-8 * x ** 1.4 * pitch_diameter_mm)


def skf_sliding_moment(radial_load, speed_rpm, nu_cst, pitch_diameter_mm, axial_load=0.0,
                       s1: float = SKF_S1, s2: float = SKF_S2, mu_bl: float = SKF_MU_BL,
                       mu_ehl: float = SKF_MU_EHL):
    """SKF sliding frictional moment M_sl = G_sl μ_sl of a cylindrical roller bearing, N·mm.

    Parameters
    ----------
    radial_load : array_like
        F_r, N.
    speed_rpm : array_like
        Relative ring speed n, r/min.
    nu_cst : array_like
        Kinematic viscosity at operating temperature, mm²/s.
    pitch_diameter_mm : float
        d_m, mm.
    axial_load : array_like, default 0
        F_a, N.
    s1, s2, mu_bl, mu_ehl : float
        SKF constants (defaults :data:`SKF_S1`, :data:`SKF_S2`, :data:`SKF_MU_BL`,
        :data:`SKF_MU_EHL`).

    Returns
    -------
    numpy.ndarray
        M_sl, N·mm.

    Notes
    -----
    G_sl = S1 d_m^0.9 F_a + S2 d_m F_r;  μ_sl = φ_bl μ_bl + (1 − φ_bl) μ_EHL;
    φ_bl = exp(−2.6e-8 (n ν)^1.4 d_m).

    References
    ----------
    SKF, *Rolling bearings* catalogue (PUB BU/P1 17000), "Friction: the SKF model for calculating
    the frictional moment", sliding frictional moment for cylindrical roller bearings.
    """
    phi = skf_boundary_weighting(speed_rpm, nu_cst, pitch_diameter_mm)
    mu_sl = phi * mu_bl + (1.0 - phi) * mu_ehl
    g_sl = s1 * pitch_diameter_mm ** 0.9 * np.asarray(axial_load, dtype=float) \
        + s2 * pitch_diameter_mm * np.maximum(np.asarray(radial_load, dtype=float), 0.0)
    return g_sl * mu_sl


def skf_rolling_moment(radial_load, speed_rpm, nu_cst, pitch_diameter_mm, r1: float = SKF_R1,
                       inlet_shear_heating: bool = True, phi_rs=1.0):
    """SKF rolling frictional moment M_rr = φ_ish φ_rs G_rr (ν n)^0.6, N·mm.

    Notes
    -----
    G_rr = R1 d_m^2.41 F_r^0.31 (cylindrical roller bearings);
    φ_ish = 1 / [1 + 1.84e-9 (n d_m)^1.28 ν^0.64] (inlet shear heating);
    φ_rs (kinematic replenishment/starvation) is passed in, default 1 (well supplied).
    R1 default :data:`SKF_R1` is unconfirmed (series dependent).

    References
    ----------
    SKF *Rolling bearings* catalogue, "The SKF model for calculating the frictional moment".
    """
    n = np.abs(np.asarray(speed_rpm, dtype=float))
    nu = np.asarray(nu_cst, dtype=float)
    g_rr = r1 * pitch_diameter_mm ** 2.41 * np.maximum(np.asarray(radial_load, dtype=float),
                                                       0.0) ** 0.31
    phi_ish = 1.0 / (1.0 + 1.84e-9 * (n * pitch_diameter_mm) ** 1.28 * nu ** 0.64) \
        if inlet_shear_heating else 1.0
    return phi_ish * np.asarray(phi_rs) * g_rr * (nu * n) ** 0.6


#: Palmgren's M0 law (:func:`palmgren_moments`, N·mm with ν in mm²/s, n in r/min, d_m in mm):
#: coefficient for ν n at or above the limit, coefficient below it, and the limit.
PALMGREN_M0_HIGH = 1e-7
PALMGREN_M0_LOW = 160e-7
PALMGREN_M0_NU_N_LIMIT = 2000.0


def palmgren_m0_point(nu_n: float, f0: float, pitch_diameter_mm: float) -> float:
    """Palmgren's M0 of :func:`palmgren_moments` at one point on Python floats (the loss
    table's one-point path), N·mm; ``nu_n`` = ν n in mm²/s · r/min, > 0 (a moving bearing)."""
    dm3 = pitch_diameter_mm ** 3
    if nu_n >= PALMGREN_M0_NU_N_LIMIT:
        return PALMGREN_M0_HIGH * f0 * nu_n ** (2.0 / 3.0) * dm3
    return PALMGREN_M0_LOW * f0 * dm3


def palmgren_moments(radial_load, speed_rpm, nu_cst, pitch_diameter_mm, f0=PALMGREN_F0,
                     f1=PALMGREN_F1):
    """Palmgren's load-independent M0 and load-dependent M1 friction moments, N·mm.

    Notes
    -----
    M0 = 1e-7 f0 (ν n)^(2/3) d_m³ for ν n ≥ 2000, M0 = 160e-7 f0 d_m³ below;
    M1 = f1 P1 d_m with P1 = F_r for radial cylindrical roller bearings.
    Defaults f0 = 3 (oil bath), f1 = 0.0003 (with cage); full complement ≈ 5 and 0.00055.

    References
    ----------
    A. Palmgren, *Ball and Roller Bearing Engineering*, 3rd ed. (1959); Harris & Kotzalas (2007),
    vol. 2, ch. 4 (friction torque, Palmgren's formulas).
    """
    n = np.abs(np.asarray(speed_rpm, dtype=float))
    x = np.asarray(nu_cst, dtype=float) * n
    dm3 = pitch_diameter_mm ** 3
    m0 = np.where(x >= PALMGREN_M0_NU_N_LIMIT,
                  PALMGREN_M0_HIGH * f0 * np.maximum(x, 0.0) ** (2.0 / 3.0) * dm3,
                  PALMGREN_M0_LOW * f0 * dm3)
    m0 = np.where(n > 0, m0, 0.0)
    m1 = f1 * np.maximum(np.asarray(radial_load, dtype=float), 0.0) * pitch_diameter_mm
    return m0, m1


def moment_to_power(moment_nmm, omega):
    """Power of a friction moment: P = M ω, with M in N·mm and ω in rad/s -> W."""
    return np.asarray(moment_nmm, dtype=float) * 1e-3 * np.abs(np.asarray(omega, dtype=float))


def palmgren_torques(radial_load, relative_speed, kinematic_viscosity, pitch_diameter,
                     f0=PALMGREN_F0, f1=PALMGREN_F1):
    """Palmgren's load-independent M0 and load-dependent M1 friction torques in SI, N·m.

    Parameters
    ----------
    radial_load : array_like
        F_r, N (0 for M0 alone).
    relative_speed : array_like
        Speed of one ring relative to the other, rad/s (its magnitude is used).
    kinematic_viscosity : array_like
        ν of the oil at operating temperature, m²/s.
    pitch_diameter : array_like
        d_m, m.
    f0, f1 : array_like
        Palmgren's factors (:data:`PALMGREN_F0`, :data:`PALMGREN_F1`; cylindrical roller
        bearings with cage: f0 2–3 in oil mist/oil jet, 3 in an oil bath).

    Returns
    -------
    m0, m1 : numpy.ndarray
        N·m (M0 = 0 at zero speed).

    Notes
    -----
    :func:`palmgren_moments` (M0 = 1e-7 f0 (ν n)^(2/3) d_m³ for ν n ≥ 2000, 160e-7 f0 d_m³
    below; M1 = f1 F_r d_m; ν mm²/s, n r/min, d_m mm, M N·mm) converted to SI.

    References
    ----------
    A. Palmgren, *Ball and Roller Bearing Engineering*, 3rd ed. (1959); Harris & Kotzalas,
    *Rolling Bearing Analysis*, 5th ed. (2007), vol. 2, ch. 4.
    """
    n_rpm = np.abs(np.asarray(relative_speed, dtype=float)) / RPM
    m0, m1 = palmgren_moments(radial_load, n_rpm, np.asarray(kinematic_viscosity) * 1e6,
                              np.asarray(pitch_diameter) * 1e3, f0=f0, f1=f1)
    return np.asarray(m0, dtype=float) * 1e-3, np.asarray(m1, dtype=float) * 1e-3


def palmgren_total_power(radial_load, omega, nu, pitch_diameter, f0=PALMGREN_F0, f1=PALMGREN_F1):
    """Palmgren bearing loss (M0 + M1) |ω| in SI: F_r N, ω rad/s, ν m²/s, d_m m -> W
    (cross-check; :func:`palmgren_torques`)."""
    m0, m1 = palmgren_torques(radial_load, omega, nu, pitch_diameter, f0, f1)
    return (m0 + m1) * np.abs(np.asarray(omega, dtype=float))


def skf_total_power(radial_load, omega, nu, pitch_diameter, r1=SKF_R1, mu_bl=SKF_MU_BL,
                    mu_ehl=SKF_MU_EHL, s2=SKF_S2):
    """SKF bearing loss (M_rr + M_sl) ω in SI units -> W (cross-check; seals and drag omitted)."""
    n = np.asarray(omega) / RPM
    nu_cst = np.asarray(nu) * 1e6
    dm = pitch_diameter * 1e3
    m = skf_rolling_moment(radial_load, n, nu_cst, dm, r1) + skf_sliding_moment(
        radial_load, n, nu_cst, dm, s2=s2, mu_bl=mu_bl, mu_ehl=mu_ehl)
    return moment_to_power(m, omega)
