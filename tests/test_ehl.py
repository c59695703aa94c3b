"""EHL line contact: Hertz, Pan-Hamrock, film parameter, thermal factor, rolling traction, Eyring."""

import math

import numpy as np
import pytest

from gearloss_core.physics import ehl

E = 2.0 * 206e9 / (2 * (1 - 0.3 ** 2))  # E' of two steel bodies
PT = dict(u_mean=5.0, load_per_length=2e5, radius=0.008, eta0=0.0065, alpha=1.2e-8, e_prime=E)


def test_effective_modulus_steel():
    assert ehl.effective_modulus(206e9, 0.3, 206e9, 0.3) == pytest.approx(206e9 / 0.91)


def test_hertz_line_contact_hand_values_and_force_balance():
    w, r = 2e5, 0.008
    p_h, b = ehl.hertz_line_contact(w, r, E)
    assert p_h == pytest.approx(math.sqrt(w * E / (2 * math.pi * r)))
    assert b == pytest.approx(math.sqrt(8 * w * r / (math.pi * E)))
    # elliptical pressure integrates to the load: (pi/2) p_h b = w'
    assert 0.5 * math.pi * p_h * b == pytest.approx(w)


def test_pan_hamrock_hand_value():
    h_c, h_min = ehl.film_thickness_pan_hamrock(**PT)
    u = PT["eta0"] * 5.0 / (E * 0.008)
    g = 1.2e-8 * E
    w = 2e5 / (E * 0.008)
    assert h_c == pytest.approx(0.008 * 2.922 * w ** -0.166 * u ** 0.692 * g ** 0.470)
    assert h_min == pytest.approx(0.008 * 1.714 * w ** -0.128 * u ** 0.694 * g ** 0.568)
    assert 0.02e-6 < h_min < h_c < 2e-6


@pytest.mark.parametrize("key, factor, exp_c, exp_min", [
    ("u_mean", 2.0, 0.692, 0.694),
    ("eta0", 2.0, 0.692, 0.694),
    ("load_per_length", 2.0, -0.166, -0.128),
])
def test_pan_hamrock_exponents(key, factor, exp_c, exp_min):
    h0 = ehl.film_thickness_pan_hamrock(**PT)
    h1 = ehl.film_thickness_pan_hamrock(**{**PT, key: PT[key] * factor})
    assert h1[0] / h0[0] == pytest.approx(factor ** exp_c, rel=1e-9)
    assert h1[1] / h0[1] == pytest.approx(factor ** exp_min, rel=1e-9)


def test_pan_hamrock_alpha_exponent_and_limits():
    h0 = ehl.film_thickness_pan_hamrock(**PT)
    h1 = ehl.film_thickness_pan_hamrock(**{**PT, "alpha": 2 * PT["alpha"]})
    assert h1[0] / h0[0] == pytest.approx(2 ** 0.470)
    assert h1[1] / h0[1] == pytest.approx(2 ** 0.568)
    # zero speed: no film, zero load: finite (no NaN)
    h = ehl.film_thickness_pan_hamrock(**{**PT, "u_mean": 0.0})
    assert h[0] == 0.0 and h[1] == 0.0
    h = ehl.film_thickness_pan_hamrock(**{**PT, "load_per_length": 0.0})
    assert np.all(np.isfinite(h))


def test_film_grows_with_speed_and_viscosity_lambda_falls_with_roughness():
    u = np.array([1.0, 2.0, 5.0, 10.0])
    h_c, _ = ehl.film_thickness_pan_hamrock(**{**PT, "u_mean": u})
    assert np.all(np.diff(h_c) > 0)
    eta = np.array([0.003, 0.006, 0.03])
    h_c, _ = ehl.film_thickness_pan_hamrock(**{**PT, "eta0": eta})
    assert np.all(np.diff(h_c) > 0)
    rq = np.array([0.1e-6, 0.3e-6, 0.5e-6])
    lam = ehl.film_parameter(0.2e-6, rq, rq)
    assert np.all(np.diff(lam) < 0)
    assert lam[0] == pytest.approx(0.2 / math.hypot(0.1, 0.1))


def test_roughness_combinations():
    assert ehl.composite_roughness(0.3e-6, 0.4e-6) == pytest.approx(0.5e-6)
    assert ehl.equivalent_roughness(0.5e-6, 0.5e-6) == pytest.approx(0.25e-6)


def test_goksem_hargreaves_hand_value_in_biboulet_houpert_groups():
    f = ehl.rolling_traction_goksem_hargreaves(**PT)
    er = E * 0.008
    ub = 2 * 0.0065 * 5.0 / er  # Biboulet & Houpert U = 2 eta0 u_m / (E'R)
    w = 2e5 / er
    g = 1.2e-8 * E
    assert f == pytest.approx(er * 2.74 * ub ** 0.658 * w ** 0.0126 * g ** -0.342, rel=1e-12)
    # the "4.318 (GU)^0.658 W^0.0126 R/alpha" form agrees within rounding of the constant
    u = 0.0065 * 5.0 / er
    alt = 4.318 * (g * u) ** 0.658 * w ** 0.0126 * 0.008 / 1.2e-8
    assert f == pytest.approx(alt, rel=2e-3)


def test_rolling_traction_zero_load_and_speed_and_loss_density():
    assert ehl.rolling_traction_goksem_hargreaves(**{**PT, "u_mean": 0.0}) == 0.0
    assert ehl.rolling_traction_goksem_hargreaves(**{**PT, "load_per_length": 0.0}) == 0.0
    assert ehl.rolling_loss_density(10.0, 3.0, 5.0) == pytest.approx(80.0)


def test_gupta_thermal_factor():
    args = dict(slide_roll_ratio=0.3, p_h=1e9, e_prime=E, eta0=0.0065,
                temperature_viscosity=0.03, thermal_conductivity=0.13)
    assert ehl.thermal_reduction_gupta(0.0, **args) == pytest.approx(1.0)
    u = np.array([1.0, 5.0, 20.0, 50.0])
    phi = ehl.thermal_reduction_gupta(u, **args)
    assert np.all(np.diff(phi) < 0) and np.all((phi > 0) & (phi <= 1))
    # hand value at 20 m/s
    lt = 0.03 * 0.0065 * 400 / 0.13
    hand = (1 - 13.2 * (1e9 / E) * lt ** 0.42) / (1 + 0.213 * (1 + 2.23 * 0.3 ** 0.83) * lt ** 0.64)
    assert phi[2] == pytest.approx(hand)


def test_eyring_shear_limits():
    # Newtonian at low stress, logarithmic at high, capped by the limiting shear stress
    assert ehl.eyring_shear_stress(0.01, 1e3, 5e6) == pytest.approx(10.0, rel=1e-6)
    tau = ehl.eyring_shear_stress(100.0, 1e7, 5e6)
    assert tau == pytest.approx(5e6 * math.asinh(100.0 * 1e7 / 5e6))
    assert ehl.eyring_shear_stress(100.0, 1e7, 5e6, 2e7) == pytest.approx(2e7)
