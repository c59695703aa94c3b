"""Lubricant: Walther/ASTM D341 fit, density, pressure-viscosity laws."""

import math

import numpy as np
import pytest

from gearloss_core.gearbox.lubricant import (CST, PAPER_ATF, Lubricant, barus_viscosity,
                                     roelands_viscosity, walther_fit, walther_viscosity)


def test_walther_passes_through_both_paper_points():
    nu = PAPER_ATF.kinematic_viscosity([40.0, 90.0]) / CST
    assert nu[0] == pytest.approx(30.6, rel=1e-10)
    assert nu[1] == pytest.approx(8.0, rel=1e-10)


def test_walther_constants_and_derived_points():
    # Walther / ASTM D341 through 30.6 cSt at 40 °C and 8.0 cSt at 90 °C (by hand):
    # A ≈ 8.0070, B ≈ 3.1382; ν(60 °C) ≈ 16.3, ν(100 °C) ≈ 6.6 cSt
    a, b = PAPER_ATF.walther_constants
    assert a == pytest.approx(8.0070, abs=5e-4)
    assert b == pytest.approx(3.1382, abs=5e-4)
    assert PAPER_ATF.kinematic_viscosity(100.0) / CST == pytest.approx(6.6, abs=0.05)
    assert PAPER_ATF.kinematic_viscosity(60.0) / CST == pytest.approx(16.3, abs=0.1)


def test_walther_hand_evaluation():
    # independent evaluation of log10 log10(nu + 0.7) = A - B log10 T at 70 °C
    a, b = walther_fit(40.0, 30.6e-6, 90.0, 8.0e-6)
    t = 70.0 + 273.15
    nu_hand = 10 ** (10 ** (a - b * math.log10(t))) - 0.7
    assert walther_viscosity(70.0, a, b) / CST == pytest.approx(nu_hand, rel=1e-12)
    nu = PAPER_ATF.kinematic_viscosity(np.linspace(20, 150, 30))
    assert np.all(np.diff(nu) < 0)


def test_density_and_dynamic_viscosity():
    lub = Lubricant(density_15c=850.0, thermal_expansion=6.5e-4)
    assert lub.density(15.0) == pytest.approx(850.0)
    assert lub.density(115.0) == pytest.approx(850.0 * (1 - 0.065))
    assert lub.dynamic_viscosity(90.0) == pytest.approx(lub.density(90.0) * 8.0e-6)


def test_temperature_viscosity_coefficient_is_the_log_derivative():
    t, dt = 60.0, 1e-3
    num = -(math.log(PAPER_ATF.dynamic_viscosity(t + dt))
            - math.log(PAPER_ATF.dynamic_viscosity(t - dt))) / (2 * dt)
    assert PAPER_ATF.temperature_viscosity(t) == pytest.approx(num, rel=1e-5)


def test_pressure_viscosity_temperature_law():
    lub = Lubricant(alpha_ref=1.5e-8, alpha_ref_temperature_c=90.0,
                    alpha_temperature_coefficient=0.005)
    assert lub.pressure_viscosity(90.0) == pytest.approx(1.5e-8)
    assert lub.pressure_viscosity(40.0) == pytest.approx(1.5e-8 * math.exp(0.25))
    assert PAPER_ATF.pressure_viscosity(40.0) == PAPER_ATF.pressure_viscosity(90.0)


def test_barus_hand_value():
    assert barus_viscosity(0.01, 2e-8, 5e8) == pytest.approx(0.01 * math.exp(10.0))


def test_roelands_limits():
    eta0, alpha = 0.0065, 1.2e-8
    assert roelands_viscosity(eta0, alpha, 0.0) == pytest.approx(eta0)
    dp = 1e3  # initial slope d ln(eta)/dp = alpha
    slope = math.log(roelands_viscosity(eta0, alpha, dp) / eta0) / dp
    assert slope == pytest.approx(alpha, rel=1e-4)
    # hand evaluation at 0.5 GPa
    c = math.log(eta0) + 9.67
    z = alpha * 1.96e8 / c
    hand = eta0 * math.exp(c * ((1 + 5e8 / 1.96e8) ** z - 1))
    assert roelands_viscosity(eta0, alpha, 5e8) == pytest.approx(hand, rel=1e-12)
    # Roelands grows slower than Barus at high pressure
    assert roelands_viscosity(eta0, alpha, 1e9) < barus_viscosity(eta0, alpha, 1e9)


def test_properties_arrays_and_validation():
    p = PAPER_ATF.properties(np.array([40.0, 90.0]))
    assert p.kinematic_viscosity.shape == (2,)
    assert np.all(np.isfinite(p.dynamic_viscosity))
    with pytest.raises(ValueError):
        Lubricant(eyring_stress=0.0)
    with pytest.raises(ValueError):
        Lubricant(piezoviscosity="magic")
    with pytest.raises(ValueError):
        Lubricant(t_1_c=40.0, t_2_c=40.0)
