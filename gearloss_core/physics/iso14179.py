"""ISO/TR 14179-2 load-dependent gear mesh loss: a mesh-level cross-check of the contact models.

ISO/TR 14179-2:2001 (*Gears — Thermal capacity — Part 2: Thermal load-carrying capacity*) gives the
mesh loss as P_VZP = P_A μ_mz H_V with a mean coefficient of friction μ_mz after Schlenk and the
gear loss factor H_V after Ohlendorf (1958). The formulas here are taken from secondary sources
that quote the technical report, not from the report itself: use it as a cross-check, not as the
product's model.
"""

from __future__ import annotations

import math

import numpy as np

from ..gearbox.geometry import MeshGeometry

#: Ra/Rq of a Gaussian height distribution, √(2/π) (e.g. Thomas, *Rough Surfaces*, 2nd ed. 1999,
#: §2.2): converts the file's RMS roughness to the arithmetic mean roughness ISO uses.
RA_PER_RQ_GAUSSIAN = math.sqrt(2.0 / math.pi)


def mean_friction_coefficient(tangential_force_base, face_width, sum_velocity_pitch,
                              reduced_radius_pitch, dynamic_viscosity, roughness_ra,
                              lubricant_factor: float = 1.0):
    """Mean mesh friction coefficient μ_mz of ISO/TR 14179-2 (after Schlenk).

    Parameters
    ----------
    tangential_force_base : array_like
        F_bt, transverse tangential force at the base circle, N.
    face_width : float
        b, m.
    sum_velocity_pitch : array_like
        v_ΣC = 2 v_t sin α_wt, sum of the rolling velocities at the pitch point, m/s.
    reduced_radius_pitch : float
        ρ_redC, equivalent radius of curvature at the pitch point (normal plane), m.
    dynamic_viscosity : array_like
        η_oil at the oil temperature, Pa·s.
    roughness_ra : float
        Ra = (Ra1 + Ra2)/2, arithmetic mean roughness, m.
    lubricant_factor : float
        X_L; 1.0 for mineral oils (an ATF is mineral-based: assumption).

    Returns
    -------
    numpy.ndarray
        μ_mz, -; 0 where there is no load or no rolling.

    Notes
    -----
    μ_mz = 0.048 [(F_bt/b)/(v_ΣC ρ_redC)]^0.2 η_oil^−0.05 Ra^0.25 X_L with F_bt/b in N/mm,
    v_ΣC in m/s, ρ_redC in mm, η_oil in mPa·s, Ra in µm (the formula's own units).

    References
    ----------
    ISO/TR 14179-2:2001, §5 (as quoted in secondary sources).
    """
    load = np.asarray(tangential_force_base, dtype=float) / (face_width * 1e3)  # N/mm
    v = np.asarray(sum_velocity_pitch, dtype=float)
    eta = np.asarray(dynamic_viscosity, dtype=float) * 1e3  # mPa·s
    ok = (load > 0) & (v > 0)
    group = np.divide(load, v * reduced_radius_pitch * 1e3, out=np.zeros_like(load * v),
                      where=ok)
    mu = 0.048 * group ** 0.2 * eta ** -0.05 * (roughness_ra * 1e6) ** 0.25 * lubricant_factor
    return np.where(ok, mu, 0.0)


def gear_loss_factor(geometry: MeshGeometry) -> float:
    """Gear loss factor H_V (Ohlendorf) of a mesh, external or internal.

    Notes
    -----
    H_V = π (u + 1)/(z_1 u cos β_b) (1 − ε_α + ε_1² + ε_2²) with u = z_2/z_1 and ε_1, ε_2 the
    tip (addendum) contact ratios of the two gears: the integral of sliding over rolling speed
    along the path for a load shared uniformly between tooth pairs. For an internal mesh the
    relative curvature sum becomes a difference, i.e. u is negative (ISO 21771 sign convention),
    giving π (|u| − 1)/(z_1 |u| cos β_b)(…). The closed form assumes the pitch point lies in the
    single-contact zone (ε_1, ε_2 < 1); otherwise a ValueError is raised.

    References
    ----------
    H. Ohlendorf, *Verlustleistung und Erwärmung von Stirnrädern*, Diss. TU München, 1958;
    ISO/TR 14179-2:2001, §5.
    """
    u = geometry.teeth_b / geometry.teeth_a
    pbt = geometry.transverse_base_pitch
    eps_a = (geometry.path_end - geometry.pitch_point) / pbt  # gear a's tip side of C
    eps_b = (geometry.pitch_point - geometry.path_start) / pbt
    eps = geometry.transverse_contact_ratio
    if eps_a >= 1.0 or eps_b >= 1.0:
        raise ValueError(f"{geometry.name}: addendum contact ratio {max(eps_a, eps_b):.3f} >= 1: "
                         "Ohlendorf's closed-form H_V does not apply")
    ratio_term = (u - 1.0) / u if geometry.internal else (u + 1.0) / u
    return (math.pi * ratio_term / (geometry.teeth_a * math.cos(geometry.base_helix_angle))
            * (1.0 - eps + eps_a ** 2 + eps_b ** 2))


def mesh_loss(geometry: MeshGeometry, torque_a, omega_a, dynamic_viscosity, roughness_rq_a,
              roughness_rq_b, lubricant_factor: float = 1.0):
    """ISO/TR 14179-2 load-dependent loss of ONE mesh, W.

    Parameters
    ----------
    geometry : MeshGeometry
    torque_a : array_like
        Torque on gear a from the mesh, N·m.
    omega_a : array_like
        Gear a's speed relative to the carrier, rad/s (the planetary mesh as a fixed-axis pair).
    dynamic_viscosity : array_like
        Pa·s.
    roughness_rq_a, roughness_rq_b : float
        RMS roughness of the flanks, m (converted to Ra by :data:`RA_PER_RQ_GAUSSIAN`).
    lubricant_factor : float
        X_L.

    Notes
    -----
    P_VZP = P_A μ_mz H_V with P_A = |T_a ω_a| the power the mesh transmits in the carrier frame,
    F_bt = |T_a|/r_b,a, v_t = |ω_a| r_w,a, v_ΣC = 2 v_t sin α_wt,
    ρ_redC = ρ_a ρ_b/(ρ_b ± ρ_a)/cos β_b at the pitch point.
    """
    t = np.abs(np.asarray(torque_a, dtype=float))
    w = np.abs(np.asarray(omega_a, dtype=float))
    g = geometry
    rho_a = g.pitch_point
    rho_b = g.line_of_action_length + (rho_a if g.internal else -rho_a)
    rho_red = rho_a * rho_b / ((rho_b - rho_a) if g.internal else (rho_b + rho_a))
    rho_red /= math.cos(g.base_helix_angle)
    v_sum = 2.0 * w * g.pitch_radius_a * math.sin(g.operating_pressure_angle)
    ra = 0.5 * RA_PER_RQ_GAUSSIAN * (roughness_rq_a + roughness_rq_b)
    mu = mean_friction_coefficient(t / g.base_radius_a, g.face_width, v_sum, rho_red,
                                   dynamic_viscosity, ra, lubricant_factor)
    return t * w * mu * gear_loss_factor(g)
