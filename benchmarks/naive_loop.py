"""A straightforward per-contact-point loop of the default mesh loss (paper Eqs. 14, 16).

The baseline of the vectorised implementation in ``gearloss_core.losses.models``: the same physics
functions, called with Python floats for one contact segment at a time, one operating point at a
time. Used by ``benchmarks/bench_core.py`` (speed-up) and by ``tests/test_vectorised_vs_loop.py``
(same numbers). Not part of the package.
"""

from __future__ import annotations

import math

from gearloss_core.physics import ehl
from gearloss_core.physics import friction as fr
from gearloss_core.losses.models import _e_prime, _grid


def mesh_loss_loop(model, mesh, omega_a: float, tangential_force: float, oil_c: float):
    """(sliding W, rolling W) of ONE mesh at one operating point, segment by segment."""
    grid = _grid(mesh, model.segments, model.positions, model.load_distribution)
    lub = model.lubricant
    eta0 = float(lub.dynamic_viscosity(oil_c))
    alpha = float(lub.pressure_viscosity(oil_c))
    beta_t = float(lub.temperature_viscosity(oil_c))
    ep = _e_prime(mesh.gear_a.material, mesh.gear_b.material, model.material)
    sco = float(ehl.composite_roughness(mesh.gear_a.roughness_rq, mesh.gear_b.roughness_rq))
    ft, wa = abs(tangential_force), abs(omega_a)
    sliding = rolling = 0.0
    n_pos, n_seg = grid.shape
    for i in range(n_pos):
        for k in range(n_seg):
            w = float(grid.length[i, k])
            qn = float(grid.q_per_newton[i, k])
            if w <= 0.0 or qn <= 0.0 or ft <= 0.0:
                continue
            q = ft * grid.normal_force_per_tangential * qn
            u_a = float(grid.u_a_per_omega[i, k]) * wa
            u_b = float(grid.u_b_per_omega[i, k]) * wa
            u_r = 0.5 * (u_a + u_b)
            u_s = abs(u_a - u_b)
            radius = float(grid.radius_eq[i, k])
            p_h = float(ehl.hertz_line_contact(q, radius, ep)[0])
            h_c, _ = (float(x) for x in ehl.film_thickness_pan_hamrock(u_r, q, radius, eta0,
                                                                       alpha, ep))
            srr = u_s / u_r if u_r > 0 else 0.0
            phi = 1.0
            if model.thermal_reduction or model.thermal_rolling:
                phi = float(ehl.thermal_reduction_gupta(u_r, srr, p_h, ep, eta0, beta_t,
                                                        lub.thermal_conductivity))
            if model.thermal_reduction:
                h_c *= phi
            p_mean = 0.25 * math.pi * p_h
            eta_p = float(lub.viscosity_at_pressure(eta0, alpha, p_mean))
            mu_v = float(fr.viscous_friction_coefficient(u_s, h_c, p_mean, eta_p,
                                                         lub.eyring_stress,
                                                         lub.limiting_shear_coefficient))
            phi_a = float(fr.asperity_load_share_zhou_hoeprich(h_c / sco, model.load_share_b,
                                                               model.load_share_c))
            mu = float(fr.mixed_friction_coefficient(phi_a, model.boundary_friction, mu_v))
            f_l = float(ehl.rolling_traction_goksem_hargreaves(u_r, q, radius, eta0, alpha, ep))
            if model.thermal_rolling:
                f_l *= phi
            f_l *= model.rolling_traction_factor
            psi = float(ehl.rolling_loss_density(f_l, u_a, u_b))
            sliding += mu * q * w * u_s
            rolling += psi * w
    return sliding / n_pos, rolling / n_pos
