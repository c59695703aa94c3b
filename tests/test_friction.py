"""Friction: load share laws, Eyring film friction, mixed friction, Xu et al. 2007, paper forms."""

import math

import numpy as np
import pytest

from gearloss_core.physics import ehl
from gearloss_core.physics import friction as fr

E = 206e9 / 0.91


def test_zhou_hoeprich_share():
    assert fr.asperity_load_share_zhou_hoeprich(0.0) == pytest.approx(1.0)
    assert fr.asperity_load_share_zhou_hoeprich(0.5, 2.32, 0.97) == pytest.approx(
        math.exp(-2.32 * 0.5 ** 0.97))
    phi = fr.asperity_load_share_zhou_hoeprich(np.linspace(0, 3, 20))
    assert np.all(np.diff(phi) < 0) and np.all((phi > 0) & (phi <= 1))


def test_greenwood_tripp_f52_and_share():
    assert fr.greenwood_tripp_f52(0.0) == pytest.approx(4.4086e-5 * 4 ** 6.804)
    assert fr.greenwood_tripp_f52(4.5) == 0.0
    k = 16 * math.sqrt(2) * math.pi / 15 * 0.04 ** 2 * math.sqrt(1e-3)
    pa = k * 0.5 * E * 4.4086e-5 * 3.0 ** 6.804
    assert fr.asperity_load_share_greenwood_tripp(1.0, 8e8, E) == pytest.approx(pa / 8e8)
    assert fr.asperity_load_share_greenwood_tripp(1.0, 0.0, E) == 0.0
    assert fr.asperity_load_share_greenwood_tripp(0.0, 1.0, E) == 1.0


def test_viscous_friction_hand_value_cap_and_zeros():
    mu = fr.viscous_friction_coefficient(2.0, 0.2e-6, 6e8, 50.0, 5e6, 0.08)
    assert mu == pytest.approx(5e6 * math.asinh(50.0 * 2.0 / 0.2e-6 / 5e6) / 6e8)
    assert fr.viscous_friction_coefficient(2.0, 0.2e-6, 6e8, 1e9, 5e6, 0.05) == pytest.approx(0.05)
    assert fr.viscous_friction_coefficient(0.0, 0.2e-6, 6e8, 50.0, 5e6, 0.08) == 0.0
    assert fr.viscous_friction_coefficient(2.0, 0.2e-6, 0.0, 50.0, 5e6, 0.08) == 0.0
    no_film = fr.viscous_friction_coefficient(2.0, 0.0, 6e8, 50.0, 5e6, 0.08)
    assert no_film == pytest.approx(0.08) and np.isfinite(no_film)
    # thicker film -> lower shear rate -> lower film friction
    h = np.array([0.05e-6, 0.1e-6, 0.5e-6])
    assert np.all(np.diff(fr.viscous_friction_coefficient(2.0, h, 6e8, 50.0, 5e6, 0.08)) < 0)


def test_mixed_friction_falls_with_film_parameter():
    # Same contact, surfaces from rough to smooth: Λ up, asperity share down, μ down.
    h_c, _ = ehl.film_thickness_pan_hamrock(5.0, 2e5, 0.008, 0.0065, 1.2e-8, E)
    rq = np.array([0.8e-6, 0.5e-6, 0.2e-6, 0.05e-6])
    lam = ehl.film_parameter(h_c, rq, rq)
    phi = fr.asperity_load_share_zhou_hoeprich(lam)
    mu_v = fr.viscous_friction_coefficient(2.0, h_c, 6e8, 50.0, 5e6, 0.08)
    mu = fr.mixed_friction_coefficient(phi, 0.1, mu_v)
    assert np.all(np.diff(lam) > 0)
    assert np.all(np.diff(mu) < 0)
    assert fr.mixed_friction_coefficient(1.0, 0.1, 0.03) == pytest.approx(0.1)
    assert fr.mixed_friction_coefficient(0.0, 0.1, 0.03) == pytest.approx(0.03)


def test_xu2007_hand_evaluation():
    # independent evaluation of Xu et al. (2007) eq. (13) in its own units at one point:
    ph, sr, ve, nu0, r, s = 1.0, 0.3, 10.0, 10.0, 0.01, 0.5  # GPa, -, m/s, mPa s, m, um
    b = [-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958,
         0.620305]
    f = b[0] + b[3] * sr * ph * math.log10(nu0) + b[4] * math.exp(-sr * ph * math.log10(nu0)) \
        + b[8] * math.exp(s)
    mu_hand = math.exp(f) * ph ** b[1] * sr ** b[2] * ve ** b[5] * nu0 ** b[6] * r ** b[7]
    mu = fr.friction_xu2007(1e9, 0.3, 10.0, 0.010, 0.01, 0.5e-6)
    assert mu == pytest.approx(mu_hand, rel=1e-12)
    assert 0.01 < mu < 0.06  # gear-like value with P_h in GPa
    assert fr.friction_xu2007(1e9, 0.0, 10.0, 0.010, 0.01, 0.5e-6) == 0.0


def test_xu2007_rejects_mpa_reading():
    # With P_h in MPa (1000 instead of 1) the same point gives a non-physical μ.
    b = fr.XU2007_B
    ph, sr, nu0 = 1000.0, 0.3, 10.0
    x = sr * ph * math.log10(nu0)
    f = b[0] + b[3] * x + b[4] * math.exp(-x) + b[8] * math.exp(0.5)
    mu_mpa = math.exp(f) * ph ** b[1] * sr ** b[2] * 10.0 ** b[5] * nu0 ** b[6] * 0.01 ** b[7]
    assert not (1e-3 < mu_mpa < 0.2)


# ---- the paper's forms with a synthetic coefficient set, hand-evaluated ------------------------

A_ASP = [0.1, -0.2, 0.3, 0.05, 0.4, -0.1, 0.2, 0.15, -0.05, -2.0, 0.3, 0.2, -0.1, 0.5]
A_VIS = [0.05, 0.01, -0.1, 0.2, 0.02, 0.3, -0.1, 0.05, 1.0, 0.001, 0.5, 0.2, 0.1]
B_ROL = [3.0, 0.2, 0.1, 0.05, -0.1, 0.2, 0.3, 0.1, 0.001, 0.05, 0.01, 0.02, 0.3]
B_BRG = [2.0, 0.01, 0.001, 0.2, 0.05, 0.1, 0.3, 0.02, 0.5, 0.1, -0.2]
G = dict(theta=2e-4, U=3e-11, SR=0.4, G=2700.0, Req=1.6, P=0.004, Sco=0.707, Seq=0.25, xi=5e-5)


def test_paper_asperity_form_hand():
    a = A_ASP
    th, sr, u, p, req, sco, seq = (G[k] for k in ("theta", "SR", "U", "P", "Req", "Sco", "Seq"))
    hand = (th ** (a[0] * p) * sr ** (a[1] * p) * u ** (a[2] * th + a[3] * math.log(seq))
            * p ** (a[4] + a[5] * math.log(req) + a[6] * math.log(seq)) * sco ** (a[7] * sr)
            * seq ** (a[8] * math.log(req))
            * math.exp(a[9] + a[10] * th * u + sr * (a[11] * sco + a[12] * seq) + a[13] * p))
    g = {k: np.asarray(v) for k, v in G.items()}
    assert fr.paper_asperity_friction(g, a) == pytest.approx(hand, rel=1e-12)
    g0 = {**g, "SR": np.asarray(0.0)}
    assert fr.paper_asperity_friction(g0, a) == 0.0


def test_paper_viscous_form_hand():
    a = A_VIS
    th, sr, u, p, gg, req, sco, seq = (G[k] for k in ("theta", "SR", "U", "P", "G", "Req", "Sco",
                                                       "Seq"))
    rhs = (sr ** (a[0] * math.log(th) + a[1] * gg + a[2] * math.log(req)) * gg ** (a[3] * p)
           * p ** (a[4] * math.log(u)) * req ** (a[5] * p + a[6] * math.log(seq))
           * sco ** (a[7] * u) * math.exp(a[8] + sr * (a[9] * gg + a[10] * p) + a[11] * u * p
                                          + a[12] * p * sco))
    ph, tau0 = 9e8, 5e6
    hand = tau0 / ph * math.asinh(rhs)
    g = {k: np.asarray(v) for k, v in G.items()}
    assert fr.paper_viscous_friction(g, a, ph, tau0) == pytest.approx(hand, rel=1e-10)


def test_paper_rolling_forms_hand():
    b = B_ROL
    th, sr, u, p, gg, req, sco = (G[k] for k in ("theta", "SR", "U", "P", "G", "Req", "Sco"))
    hand = (math.exp(b[0] + b[1] * sr) * u ** (b[10] * math.log(u) + b[11] * req)
            * p ** (b[2] * u + b[3] * math.log(gg) + b[4] * math.log(req) + b[5] * math.log(sco))
            * sco ** (b[12] * p) * th ** (b[7] * sr + b[8] * gg + b[9] * math.log(req))
            * sr ** (b[6] * th * u))
    g = {k: np.asarray(v) for k, v in G.items()}
    assert fr.paper_mesh_rolling_loss(g, b) == pytest.approx(hand, rel=1e-10)
    b = B_BRG
    xi = G["xi"]
    hand = (math.exp(b[0] + gg * (b[1] * xi + b[2] * sco))
            * xi ** (b[3] * xi + b[4] * math.log(xi) + b[5] * math.log(u) + b[6] * sco)
            * gg ** (b[7] * math.log(u) + b[8] * p) * p ** (b[9] * math.log(req)
                                                            + b[10] * math.log(sco)))
    assert fr.paper_bearing_rolling_loss(g, b) == pytest.approx(hand, rel=1e-10)


def test_paper_groups_definitions():
    g = fr.paper_groups(4.0, 1.0, 0.0065, 1.2e-8, E, 0.01, 1e9, 0.5e-6, 0.5e-6)
    sco = math.hypot(0.5e-6, 0.5e-6)
    assert g["theta"] == pytest.approx(4.0 * 0.0065 / (E * sco))
    assert g["U"] == pytest.approx(4.0 * 0.0065 / (E * 0.01))
    assert g["SR"] == pytest.approx(0.25)
    assert g["Req"] == pytest.approx(2.0)
    assert g["Sco"] == pytest.approx(sco / 1e-6)
    assert g["Seq"] == pytest.approx(0.25)
    assert g["xi"] == pytest.approx(4.0 * 0.0065 / (1e9 * sco))


def test_coefficient_count_checked():
    with pytest.raises(ValueError, match="a14"):
        fr.paper_asperity_friction({k: np.asarray(v) for k, v in G.items()},
                                   {f"a{i}": 0.0 for i in range(1, 14)})
