"""Planet bearing: roller loads, race geometry and kinematics, catalogue terms, cross-checks."""

import math

import numpy as np
import pytest

from gearloss_core.physics import bearing as brg
from gearloss_core.gearbox.lubricant import PAPER_ATF

# paper Table 2, stage 2 bearing
DI, DO, D, L, Z = 17.87e-3, 25.50e-3, 3.81e-3, 20.32e-3, 13


@pytest.mark.parametrize("clearance", [0.0, 5e-6, 20e-6])
def test_roller_loads_sum_to_radial_load(clearance):
    fr = np.array([10.0, 1000.0, 8000.0])
    cage = np.array([0.0, 0.1, 0.2])
    q, psi = brg.roller_load_distribution(fr, Z, L, clearance, cage)
    assert q.shape == (3, 3, Z)
    np.testing.assert_allclose((q * np.cos(psi)[None]).sum(axis=-1), fr[:, None] * np.ones(3),
                               rtol=1e-9)
    assert np.all(q >= 0)
    # only rollers in the loaded half carry load
    assert np.all(q[:, np.cos(psi) <= 0] == 0)


def test_stribeck_constant_for_line_contact():
    # zero clearance, many rollers: Q_max ≈ 4.08 F_r / Z (Harris & Kotzalas, ch. 7)
    q, _ = brg.roller_load_distribution([1000.0], 40, L, 0.0, [0.0])
    assert q.max() * 40 / 1000.0 == pytest.approx(4.08, abs=0.02)


def test_clearance_narrows_load_zone_and_raises_peak():
    q0, _ = brg.roller_load_distribution([2000.0], Z, L, 0.0, [0.0])
    q1, _ = brg.roller_load_distribution([2000.0], Z, L, 20e-6, [0.0])
    assert (q1 > 0).sum() < (q0 > 0).sum()
    assert q1.max() > q0.max()


def test_zero_load_gives_zero_roller_loads():
    q, _ = brg.roller_load_distribution([0.0], Z, L, 0.0, [0.0])
    assert np.all(q == 0)
    q, _ = brg.roller_load_distribution([0.0], Z, L, 10e-6, [0.0])
    assert np.all(q == 0) and np.all(np.isfinite(q))


def test_race_radii_and_rolling_speed():
    ri, ro = brg.race_contact_radii(DI, DO, D)
    assert ri == pytest.approx((D / 2) * (DI / 2) / (D / 2 + DI / 2))
    assert ro == pytest.approx((D / 2) * (DO / 2) / (DO / 2 - D / 2))
    # independent kinematics: cage at ω_o d_o/(d_i + d_o); outer race relative to cage × r_o
    omega = 450.0
    wc = brg.cage_speed(omega, DI, DO)
    u_outer = (omega - wc) * DO / 2
    u_inner = wc * DI / 2
    u = brg.planet_bearing_rolling_speed(omega, DI, DO)
    assert u == pytest.approx(u_outer) and u == pytest.approx(u_inner)
    assert brg.planet_bearing_rolling_speed(-omega, DI, DO) == pytest.approx(u)


def test_skf_and_palmgren_hand_values():
    n, nu, dm, fr = 3000.0, 8.0, 21.685, 1500.0
    phi = math.exp(-2.6e-8 * (n * nu) ** 1.4 * dm)
    assert brg.skf_boundary_weighting(n, nu, dm) == pytest.approx(phi)
    m_sl = 0.0015 * dm * fr * (phi * 0.15 + (1 - phi) * 0.02)
    assert brg.skf_sliding_moment(fr, n, nu, dm) == pytest.approx(m_sl)
    m0, m1 = brg.palmgren_moments(fr, n, nu, dm)
    assert m0 == pytest.approx(1e-7 * 3.0 * (nu * n) ** (2 / 3) * dm ** 3)
    assert m1 == pytest.approx(0.0003 * fr * dm)
    m0_low, _ = brg.palmgren_moments(fr, 100.0, 8.0, dm)  # ν n < 2000
    assert m0_low == pytest.approx(160e-7 * 3.0 * dm ** 3)
    assert brg.moment_to_power(1000.0, 100.0) == pytest.approx(100.0)


def test_catalogue_terms_monotone_in_load_and_speed():
    fr = np.array([500.0, 1000.0, 2000.0])
    om = 400.0
    nu = PAPER_ATF.kinematic_viscosity(90.0)
    for f in (brg.palmgren_total_power, brg.skf_total_power):
        p = f(fr, om, nu, 21.685e-3)
        assert np.all(np.diff(p) > 0)
        p = f(1000.0, np.array([100.0, 200.0, 400.0]), nu, 21.685e-3)
        assert np.all(np.diff(p) > 0)
        assert f(1000.0, 0.0, nu, 21.685e-3) == 0.0


def _ehl_loss(fr, omega, t=90.0):
    ri, ro = brg.race_contact_radii(DI, DO, D)
    fr, omega = np.broadcast_arrays(np.atleast_1d(fr), np.atleast_1d(omega))
    q, _ = brg.roller_load_distribution(fr, Z, L, 0.0, np.arange(4) / 4 * 2 * np.pi / Z)
    u = brg.planet_bearing_rolling_speed(omega, DI, DO)
    t = np.full(fr.shape, t)
    return brg.ehl_race_rolling_loss(q, L, u, ri, ro, PAPER_ATF.dynamic_viscosity(t),
                                     PAPER_ATF.pressure_viscosity(t), 206e9 / 0.91, 0.1e-6, 0.1e-6)


def test_ehl_bearing_loss_monotone_zero_and_film():
    p, lam = _ehl_loss(np.array([0.0, 500.0, 1000.0, 4000.0]), 450.0)
    assert p[0] == 0.0 and np.isnan(lam[0])
    assert np.all(np.diff(p[1:]) > 0)
    assert np.all(lam[1:] > 0)
    p, _ = _ehl_loss(1000.0, np.array([0.0, 100.0, 300.0, 600.0]))
    assert p[0] == 0.0 and np.all(np.diff(p) > 0)
    # more viscous oil: more rolling loss
    assert _ehl_loss(1000.0, 450.0, 40.0)[0] > _ehl_loss(1000.0, 450.0, 90.0)[0]


def test_catalogue_models_same_order_of_magnitude_as_ehl():
    # Table 2 bearings at a representative planet speed and load, 90 °C
    nu = PAPER_ATF.kinematic_viscosity(90.0)
    fr, om = 1000.0, 450.0
    p_ehl = _ehl_loss(fr, om)[0][0]
    dm = 0.5 * (DI + DO)
    for p_cat in (brg.palmgren_total_power(fr, om, nu, dm), brg.skf_total_power(fr, om, nu, dm)):
        ratio = p_ehl / float(p_cat)
        assert 0.1 < ratio < 10.0, ratio
