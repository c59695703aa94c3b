"""ISO/TR 14179-2 cross-check: the gear loss factor against an independent integration."""

import numpy as np
import pytest

from gearloss_core.physics import iso14179
from gearloss_core.physics.contact import contact_grid
from gearloss_core.gearbox.geometry import mesh_geometry

from test_geometry import standard_pair


def numeric_loss_factor(geometry):
    """H_V by integrating sliding speed × load over the discretised contact (Eq. 14 with μ = 1),
    divided by the transmitted power F_bt v_b: an integration independent of Ohlendorf's closed
    form. Valid for spur gears, where 'uniform over the contact length' is Ohlendorf's equal
    sharing between tooth pairs."""
    grid = contact_grid(geometry, segments=64, positions=1600)
    slide = np.abs(grid.u_a_per_omega - grid.u_b_per_omega)  # per unit ω_a
    fn_per_ft = grid.normal_force_per_tangential
    ft_per_fbt = geometry.pitch_radius_a / geometry.base_radius_a  # F_t r_w = F_bt r_b
    loss_per_fbt = grid.cycle_average(grid.q_per_newton * slide) * fn_per_ft / ft_per_fbt
    return loss_per_fbt / geometry.base_radius_a  # P_A = F_bt ω_a r_b


@pytest.mark.parametrize("z1,z2,internal,alpha", [(20, 20, False, 20.0), (17, 40, False, 20.0),
                                                   (25, 80, True, 25.0), (30, 90, True, 22.5)])
def test_gear_loss_factor_matches_integration(z1, z2, internal, alpha):
    g = mesh_geometry(standard_pair(z1, z2, internal=internal, pressure_angle_deg=alpha))
    assert iso14179.gear_loss_factor(g) == pytest.approx(numeric_loss_factor(g), rel=2e-3)


def test_gear_loss_factor_refuses_pitch_point_in_double_contact():
    # 25/80 internal at 20°: the ring's addendum contact ratio exceeds 1, outside the closed form
    g = mesh_geometry(standard_pair(25, 80, internal=True))
    with pytest.raises(ValueError, match="addendum contact ratio"):
        iso14179.gear_loss_factor(g)


def test_mu_mz_hand_evaluation():
    # F_bt/b = 200 N/mm, v_ΣC = 10 m/s, ρ = 5 mm, η = 10 mPa·s, Ra = 0.4 µm, X_L = 1:
    # 0.048 * (200/50)^0.2 * 10^-0.05 * 0.4^0.25 = 0.048 * 1.31951 * 0.89125 * 0.79527
    expected = 0.048 * 4 ** 0.2 * 10 ** -0.05 * 0.4 ** 0.25
    mu = iso14179.mean_friction_coefficient(200.0 * 20.0, 0.020, 10.0, 0.005, 0.010, 0.4e-6)
    assert float(mu) == pytest.approx(expected, rel=1e-12)
    assert float(iso14179.mean_friction_coefficient(0.0, 0.02, 10.0, 0.005, 0.01, 4e-7)) == 0.0


def test_mesh_loss_scales_and_vanishes():
    g = mesh_geometry(standard_pair(20, 40))
    p = iso14179.mesh_loss(g, np.array([0.0, 50.0, 100.0]), np.array([100.0, 100.0, 100.0]),
                           0.008, 0.5e-6, 0.5e-6)
    assert p[0] == 0.0
    # P ∝ T^1.2 at fixed speed (μ_mz ∝ F^0.2)
    assert p[2] / p[1] == pytest.approx(2 ** 1.2, rel=1e-9)
