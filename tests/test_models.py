"""Loss models plugged into the solver interface: ehl (default), paper (file), xu2007."""

import math
from importlib import resources

import numpy as np
import pytest

from gearloss_core import load_transmission
from gearloss_core.losses.lossmodel import BearingOperatingState, MeshOperatingState
from gearloss_core.losses.registry import LOSS_MODELS, get_loss_model
from gearloss_core.losses.models import EHLLossModel, PaperRegressionModel, _grid

TRANS = load_transmission()
STAGE = TRANS.stages[1]  # RS2
SUN_PLANET, RING_PLANET = STAGE.meshes
RPM = 2 * math.pi / 60


def mesh_state(ft, omega=300.0, temp=90.0):
    ft, omega, temp = np.broadcast_arrays(np.atleast_1d(np.asarray(ft, float)),
                                          np.atleast_1d(np.asarray(omega, float)),
                                          np.atleast_1d(np.asarray(temp, float)))
    return MeshOperatingState(omega_a=omega, omega_b=-omega * 48 / 25, torque_a=ft * 0.035,
                              tangential_force=ft, oil_temperature_c=temp)


def bearing_state(fr, omega=450.0, temp=90.0):
    fr, omega, temp = np.broadcast_arrays(np.atleast_1d(np.asarray(fr, float)),
                                          np.atleast_1d(np.asarray(omega, float)),
                                          np.atleast_1d(np.asarray(temp, float)))
    return BearingOperatingState(omega_planet=omega, omega_carrier=np.zeros_like(omega),
                                 radial_load=fr, oil_temperature_c=temp)


def test_registry_and_calibration_parameters():
    for name in ("ehl", "xu2007"):
        assert get_loss_model(name).name == name
    assert {"ehl", "paper", "xu2007"} <= set(LOSS_MODELS)
    m = get_loss_model("ehl")
    assert m.needs_geometry
    assert len(EHLLossModel.CALIBRATION_PARAMETERS) <= 3
    for p in EHLLossModel.CALIBRATION_PARAMETERS:
        assert isinstance(getattr(m, p), float)
    m = get_loss_model("ehl", boundary_friction=0.07, pressure_viscosity=1.5e-8,
                       bearing_boundary_friction=0.1, eyring_stress=3e6)
    assert (m.boundary_friction, m.pressure_viscosity, m.bearing_boundary_friction,
            m.eyring_stress) == (0.07, 1.5e-8, 0.1, 3e6)
    with pytest.raises(ValueError):
        get_loss_model("ehl", load_share="nonsense")


def test_paper_model_needs_a_file():
    with pytest.raises(ValueError, match="coefficients_path"):
        get_loss_model("paper")
    template = resources.files("gearloss_core").joinpath("data",
                                                         "paper_coefficients_template.toml")
    with pytest.raises(ValueError, match="missing table"):
        PaperRegressionModel(str(template))
    with pytest.raises(ValueError, match="not found"):
        PaperRegressionModel("/nonexistent/coefficients.toml")


@pytest.mark.parametrize("name", ["ehl", "xu2007"])
def test_zero_load_and_zero_speed_give_exact_zero(name):
    m = get_loss_model(name)
    for mesh in (SUN_PLANET, RING_PLANET):
        r = m.mesh_loss(mesh, mesh_state([0.0, 500.0, 0.0], [300.0, 0.0, 0.0]))
        assert np.all(r.sliding == 0.0) and np.all(r.rolling == 0.0)
        assert np.all(np.isfinite(r.sliding)) and np.all(np.isfinite(r.rolling))
    b = m.bearing_loss(STAGE, STAGE.bearing, bearing_state([0.0, 1000.0, 0.0], [450.0, 0.0, 0.0]))
    assert np.all(b.total == 0.0)
    assert m.bearing_loss(STAGE, None, bearing_state(1000.0)).total[0] == 0.0


@pytest.mark.parametrize("name", ["ehl", "xu2007"])
def test_mesh_loss_monotone_in_load_and_speed(name):
    m = get_loss_model(name)
    for mesh in (SUN_PLANET, RING_PLANET):
        r = m.mesh_loss(mesh, mesh_state([200.0, 500.0, 1000.0, 2000.0]))
        total = r.sliding + r.rolling
        assert np.all(np.diff(total) > 0)
        r = m.mesh_loss(mesh, mesh_state(800.0, [50.0, 150.0, 300.0, 600.0]))
        assert np.all(np.diff(r.sliding + r.rolling) > 0)
        assert np.all(np.isfinite(r.min_film_parameter))
        assert np.all((r.mean_friction_coefficient > 0) & (r.mean_friction_coefficient < 0.2))


def test_bearing_loss_monotone_in_load_and_speed_and_temperature():
    m = get_loss_model("ehl")
    b = m.bearing_loss(STAGE, STAGE.bearing, bearing_state([200.0, 1000.0, 3000.0]))
    assert np.all(np.diff(b.total) > 0)
    b = m.bearing_loss(STAGE, STAGE.bearing, bearing_state(1000.0, [100.0, 300.0, 600.0]))
    assert np.all(np.diff(b.total) > 0)
    b = m.bearing_loss(STAGE, STAGE.bearing, bearing_state(1000.0, 450.0, [40.0, 90.0]))
    assert b.total[0] > b.total[1]  # paper Fig. 5(c): bearing loss higher at 40 °C
    assert np.all(b.min_film_parameter > 0)


def test_bearing_load_terms_selectable():
    st = bearing_state(2000.0)
    p = {t: get_loss_model("ehl", bearing_load_term=t).bearing_loss(STAGE, STAGE.bearing,
                                                                    st).total[0]
         for t in ("none", "skf_sliding", "palmgren_m1")}
    assert p["skf_sliding"] > p["none"] and p["palmgren_m1"] > p["none"]


def test_smoother_gears_lose_less_and_friction_falls_with_film_parameter():
    smooth = TRANS.with_roughness(sun=0.1e-6, planet=0.1e-6, ring=0.1e-6)
    m = get_loss_model("ehl")
    st = mesh_state(1000.0)
    rough = m.mesh_loss(SUN_PLANET, st)
    fine = m.mesh_loss(smooth.stages[1].meshes[0], st)
    assert fine.min_film_parameter[0] > rough.min_film_parameter[0]
    assert fine.mean_friction_coefficient[0] < rough.mean_friction_coefficient[0]
    assert fine.sliding[0] < rough.sliding[0]


def test_no_nan_over_a_loss_map_in_the_solver_and_energy_balance():
    from gearloss_core.evaluation.powerflow import GearTrain
    m = get_loss_model("ehl")
    w = np.array([750.0, 2250.0, 4500.0]) * RPM
    t = np.array([75.0, 150.0, 450.0])
    for g in TRANS.forward_gears:
        r = GearTrain(TRANS, g).solve(w, input_torque=t, oil_temperature_c=90.0, loss_model=m)
        assert np.all(np.isfinite(r.total_loss))
        np.testing.assert_allclose(r.input_power - r.output_power, r.total_loss, rtol=1e-6,
                                   atol=1e-6)
        if g != 6:  # direct drive: no relative motion
            assert np.all(r.total_loss > 0)


def _write_coefficients(tmp_path, asp, vis, rol, brg):
    lines = ["[conventions]", 'modulus = "e_prime"', "psi_scale = 1.0"]
    for table, prefix, vals in (("mesh_asperity", "a", asp), ("mesh_viscous", "a", vis),
                                ("mesh_rolling", "b", rol), ("bearing_rolling", "b", brg)):
        lines.append(f"[{table}]")
        lines += [f"{prefix}{i + 1} = {v!r}" for i, v in enumerate(vals)]
    p = tmp_path / "coeffs.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_paper_model_constant_forms_integrate_like_eqs_14_16_19(tmp_path):
    # μ_a = e^a10, μ_v ≈ 0 (a9 = -60), Ψ = e^b1 everywhere: the sums become hand computable.
    asp = [0.0] * 14
    asp[9] = math.log(0.05)
    vis = [0.0] * 13
    vis[8] = -60.0
    rol = [0.0] * 13
    rol[0] = math.log(200.0)
    brg_c = [0.0] * 11
    brg_c[0] = math.log(50.0)
    m = get_loss_model("paper", coefficients_path=str(_write_coefficients(tmp_path, asp, vis,
                                                                          rol, brg_c)))
    ft, omega = 900.0, 300.0
    r = m.mesh_loss(SUN_PLANET, mesh_state(ft, omega))
    g = _grid(SUN_PLANET, m.segments, m.positions, m.load_distribution)
    q = ft * g.normal_force_per_tangential * g.q_per_newton
    us = np.abs(g.u_a_per_omega - g.u_b_per_omega) * omega
    active = g.length > 0
    hand_sl = 0.05 * np.where(active, q * g.length * us, 0).sum() / g.positions
    hand_ro = 200.0 * np.where(active, g.length, 0).sum() / g.positions
    assert r.sliding[0] == pytest.approx(hand_sl, rel=1e-9)
    assert r.rolling[0] == pytest.approx(hand_ro, rel=1e-9)
    # bearing: Ψ l at inner and outer race of each loaded roller (|ψ| < 90°), cage-averaged
    b = STAGE.bearing
    z, k = b.rollers, m.cage_positions
    psi = 2 * np.pi * (np.arange(k)[:, None] / k / z + np.arange(z)[None, :] / z)
    loaded = (np.cos(psi) > 1e-12).sum(axis=1).mean()
    bl = m.bearing_loss(STAGE, b, bearing_state(1500.0, 450.0))
    assert bl.total[0] == pytest.approx(50.0 * b.roller_length * 2 * loaded, rel=1e-9)


def test_paper_model_synthetic_set_hand_evaluation_at_one_segment(tmp_path):
    asp = [0.1, -0.2, 0.3, 0.05, 0.4, -0.1, 0.2, 0.15, -0.05, -2.0, 0.3, 0.2, -0.1, 0.5]
    vis = [0.05, 0.0001, -0.1, 0.001, 0.02, 0.3, -0.1, 0.05, 1.0, 0.0001, 0.5, 0.2, 0.1]
    rol = [3.0, 0.2, 0.1, 0.05, -0.1, 0.2, 0.3, 0.1, 0.0001, 0.05, 0.001, 0.02, 0.3]
    brg_c = [2.0] + [0.0] * 10
    m = PaperRegressionModel(_write_coefficients(tmp_path, asp, vis, rol, brg_c))
    ft, omega, temp = 900.0, 300.0, 90.0
    st = mesh_state(ft, omega, temp)
    c = m._mesh_context(SUN_PLANET, st)
    mu = c["scatter"](m._friction(c))[0]
    psi = c["scatter"](m._rolling_density(c))[0]
    g = _grid(SUN_PLANET, m.segments, m.positions, m.load_distribution)
    idx = np.argwhere(g.length > 0)
    i, j = idx[len(idx) // 3]
    # independent evaluation of Eqs. 15b, 15a, 17 at segment (i, j)
    lub = m.lubricant
    eta0 = float(lub.dynamic_viscosity(temp))
    alpha = float(lub.pressure_viscosity(temp))
    e = 206e9 / 0.91
    ua, ub = g.u_a_per_omega[i, j] * omega, g.u_b_per_omega[i, j] * omega
    ur, us = 0.5 * (ua + ub), abs(ua - ub)
    r = g.radius_eq[i, j]
    wq = ft * g.normal_force_per_tangential * g.q_per_newton[i, j]
    ph = math.sqrt(wq * e / (2 * math.pi * r))
    rq = 0.5e-6
    sco_m, seq_m = math.hypot(rq, rq), rq / 2
    th, u, sr = ur * eta0 / (e * sco_m), ur * eta0 / (e * r), us / ur
    gg, p, req, sco, seq = alpha * e, ph / e, r / 5e-3, sco_m / 1e-6, seq_m / 1e-6
    a = asp
    mu_a = (th ** (a[0] * p) * sr ** (a[1] * p) * u ** (a[2] * th + a[3] * math.log(seq))
            * p ** (a[4] + a[5] * math.log(req) + a[6] * math.log(seq)) * sco ** (a[7] * sr)
            * seq ** (a[8] * math.log(req))
            * math.exp(a[9] + a[10] * th * u + sr * (a[11] * sco + a[12] * seq) + a[13] * p))
    a = vis
    rhs = (sr ** (a[0] * math.log(th) + a[1] * gg + a[2] * math.log(req)) * gg ** (a[3] * p)
           * p ** (a[4] * math.log(u)) * req ** (a[5] * p + a[6] * math.log(seq))
           * sco ** (a[7] * u) * math.exp(a[8] + sr * (a[9] * gg + a[10] * p) + a[11] * u * p
                                          + a[12] * p * sco))
    mu_v = lub.eyring_stress / ph * math.asinh(rhs)
    b = rol
    psi_hand = (math.exp(b[0] + b[1] * sr) * u ** (b[10] * math.log(u) + b[11] * req)
                * p ** (b[2] * u + b[3] * math.log(gg) + b[4] * math.log(req)
                        + b[5] * math.log(sco))
                * sco ** (b[12] * p) * th ** (b[7] * sr + b[8] * gg + b[9] * math.log(req))
                * sr ** (b[6] * th * u))
    assert mu[i, j] == pytest.approx(mu_a + mu_v, rel=1e-9)
    assert psi[i, j] == pytest.approx(psi_hand, rel=1e-9)
    r_all = m.mesh_loss(SUN_PLANET, st)
    assert np.isfinite(r_all.sliding[0]) and np.isfinite(r_all.rolling[0])


def test_xu2007_model_uses_xu_friction():
    m = get_loss_model("xu2007")
    r = m.mesh_loss(SUN_PLANET, mesh_state(1000.0))
    assert 0.005 < r.mean_friction_coefficient[0] < 0.1
    e = get_loss_model("ehl-uncalibrated").mesh_loss(SUN_PLANET, mesh_state(1000.0))
    assert r.rolling[0] == pytest.approx(e.rolling[0])  # same rolling law
    assert r.sliding[0] != pytest.approx(e.sliding[0])


def test_calibration_parameters_move_the_losses():
    st = mesh_state(1000.0)
    base = get_loss_model("ehl-uncalibrated")
    r0 = base.mesh_loss(SUN_PLANET, st)
    r1 = get_loss_model("ehl-uncalibrated", boundary_friction=0.05).mesh_loss(SUN_PLANET, st)
    assert r1.sliding[0] < r0.sliding[0] and r1.rolling[0] == pytest.approx(r0.rolling[0])
    r2 = get_loss_model("ehl-uncalibrated", pressure_viscosity=2.0e-8).mesh_loss(SUN_PLANET, st)
    assert r2.rolling[0] < r0.rolling[0]  # f_l ∝ α^-0.342
    assert r2.min_film_parameter[0] > r0.min_film_parameter[0]
    r3 = get_loss_model("ehl-uncalibrated", rolling_traction_factor=0.25).mesh_loss(SUN_PLANET, st)
    assert r3.rolling[0] == pytest.approx(0.25 * r0.rolling[0], rel=1e-12)
    assert r3.sliding[0] == pytest.approx(r0.sliding[0], rel=1e-12)
    bs = bearing_state(2000.0)
    b0 = base.bearing_loss(STAGE, STAGE.bearing, bs).total[0]
    b1 = get_loss_model("ehl-uncalibrated", bearing_boundary_friction=0.3).bearing_loss(
        STAGE, STAGE.bearing, bs).total[0]
    assert b1 > b0
    # the calibrated default uses Palmgren's load term: its f1 moves the bearing loss
    c0 = get_loss_model("ehl").bearing_loss(STAGE, STAGE.bearing, bs).total[0]
    c1 = get_loss_model("ehl", palmgren_f1=6e-4).bearing_loss(STAGE, STAGE.bearing, bs).total[0]
    assert c1 > c0


def test_skf_bearing_rolling_option_matches_catalogue_moment():
    from gearloss_core.physics import bearing as brg
    from gearloss_core.gearbox.lubricant import PAPER_ATF
    st = bearing_state(1500.0, 450.0)
    m = get_loss_model("ehl", bearing_rolling="skf", bearing_load_term="none")
    p = m.bearing_loss(STAGE, STAGE.bearing, st).total[0]
    b = STAGE.bearing
    n = 450.0 / RPM
    nu = float(PAPER_ATF.kinematic_viscosity(90.0)) * 1e6
    dm = b.pitch_diameter * 1e3
    g_rr = 1.09e-6 * dm ** 2.41 * 1500.0 ** 0.31
    phi_ish = 1 / (1 + 1.84e-9 * (n * dm) ** 1.28 * nu ** 0.64)
    assert p == pytest.approx(phi_ish * g_rr * (nu * n) ** 0.6 * 1e-3 * 450.0, rel=1e-9)
    with pytest.raises(ValueError):
        get_loss_model("ehl", bearing_rolling="magic")


def test_bearings_batched_equal_one_by_one():
    """All bearings of a gear in one padded evaluation (13 and 15 rollers) give what each gives
    alone."""
    from gearloss_core import load_transmission

    stages = load_transmission().stages
    model = get_loss_model("ehl")
    states = [bearing_state(1000.0 + 500 * i, 150.0 + 50 * i) for i in range(len(stages))]
    batch = model.bearing_losses(stages, [st.bearing for st in stages], states)
    for st, s, b in zip(stages, states, batch):
        one = model.bearing_loss(st, st.bearing, s)
        assert b.total[0] == pytest.approx(one.total[0], rel=1e-12) and b.total[0] > 0
        assert b.min_film_parameter[0] == pytest.approx(one.min_film_parameter[0], rel=1e-12)
