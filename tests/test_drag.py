"""Load-independent losses: open-clutch/brake drag, bearing no-load drag, seals, and their place in
the power flow (torque and energy balance, open elements per gear, scope)."""

import copy
import dataclasses
import itertools
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from gearloss_core.physics import bearing as brg
from gearloss_core.physics import drag as dg
from gearloss_core import load_transmission
from gearloss_core.chain import TransmissionModel
from gearloss_core.gearbox.lubricant import PAPER_ATF
from gearloss_core.evaluation.powerflow import GearTrain
from gearloss_core.losses import spinloss
from gearloss_core.losses.spinloss import SpinLossModel
from gearloss_core.gearbox.transmission import TransmissionError, transmission_from_dict

RPM = math.pi / 30
RI, RO, H, N = 0.065, 0.078, 0.15e-3, 8
MU, RHO = PAPER_ATF.dynamic_viscosity(90.0), PAPER_ATF.density(90.0)
HUGE_FLOW = 1.0  # m³/s: keeps every gap full (fully wetted regime)


def bundled_doc():
    text = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()
    return tomllib.loads(text)


def hand_disc_torque(mu, dw, ri, ro, h):
    """Newtonian shear between two annular discs by numerical integration of τ r dA."""
    val, _ = integrate.quad(lambda r: mu * dw * r / h * r * 2 * math.pi * r, ri, ro)
    return val


# ------------------------------------------------------------------ the film model
def test_fully_wetted_drag_is_the_couette_torque_linear_in_speed_and_viscosity():
    dws = np.array([1.0, 10.0, 50.0])
    for mu in (MU, 3 * MU):
        t, r_e = dg.open_clutch_drag_torque(mu, RHO, 0.0, dws, RI, RO, H, N, HUGE_FLOW,
                                            air_viscosity=0.0)
        assert np.all(r_e == RO)
        hand = np.array([N * hand_disc_torque(mu, dw, RI, RO, H) for dw in dws])
        np.testing.assert_allclose(t, hand, rtol=1e-10)
        # closed form of the issue: T = π μ Δω (r_o⁴ − r_i⁴)/(2h) per interface
        np.testing.assert_allclose(t, N * math.pi * mu * dws * (RO**4 - RI**4) / (2 * H),
                                   rtol=1e-12)
    t1 = dg.open_clutch_drag_torque(MU, RHO, 0.0, 20.0, RI, RO, H, N, HUGE_FLOW)[0]
    t2 = dg.open_clutch_drag_torque(MU, RHO, 0.0, 40.0, RI, RO, H, N, HUGE_FLOW)[0]
    t3 = dg.open_clutch_drag_torque(2 * MU, RHO, 0.0, 20.0, RI, RO, H, N, HUGE_FLOW)[0]
    assert t2 / t1 == pytest.approx(2.0, rel=1e-12)
    # the air term of the (empty) remainder is zero when the gap is full
    assert t3 / t1 == pytest.approx(2.0, rel=1e-12)


def test_zero_drag_at_zero_relative_speed():
    w = np.array([0.0, 100.0, 400.0])
    for flow in (HUGE_FLOW, 1e-5, 0.0):
        t, _ = dg.open_clutch_drag_torque(MU, RHO, w, w, RI, RO, H, N, flow)
        assert np.all(t == 0.0)


def _pumping_factor_by_finite_differences(w1, w2, m=400):
    """∫u dz of μ u'' = −ρ r (ω1 + Δω z/h)², u(0) = u(h) = 0, per ρ r h³/μ (independent of the
    closed form): second-order finite differences on z/h."""
    z = np.linspace(0.0, 1.0, m + 1)
    dz = z[1] - z[0]
    f = -(w1 + (w2 - w1) * z[1:-1]) ** 2
    a = (np.diag(-2 * np.ones(m - 1)) + np.diag(np.ones(m - 2), 1)
         + np.diag(np.ones(m - 2), -1)) / dz**2
    u = np.concatenate([[0.0], np.linalg.solve(a, f), [0.0]])
    return integrate.trapezoid(u, z)


@pytest.mark.parametrize("w1,w2", [(0.0, 300.0), (150.0, 300.0), (300.0, 300.0),
                                   (-200.0, 100.0)])
def test_pumping_factor_against_finite_differences(w1, w2):
    k = dg.centrifugal_pumping_factor(w1, w2)
    assert k == pytest.approx(_pumping_factor_by_finite_differences(w1, w2), rel=1e-4)


def test_wetted_radius_satisfies_flow_continuity_and_edge_pressures():
    """At r_e the pressure integrated from r_i (ambient) by the radial momentum balance with the
    supplied flow returns to ambient: dp/dr = 12 ρ K r − 6 μ Q/(π h³ r)."""
    w1, w2 = 40.0, 160.0
    q_dry = float(dg.gap_pumping_flow(RHO, MU, w1, w2, RI, RI * (1 + 1e-9), H))
    q_full = float(dg.gap_pumping_flow(RHO, MU, w1, w2, RI, RO, H))
    q = 0.5 * (q_dry + q_full)  # a partly wetted gap
    r_e = float(dg.wetted_outer_radius(q, RHO, MU, w1, w2, RI, RO, H))
    assert RI < r_e < RO
    assert float(dg.gap_pumping_flow(RHO, MU, w1, w2, RI, r_e, H)) == pytest.approx(q, rel=1e-12)
    # wide annuli too (r_o/r_i = 3), over the whole partly wetted range
    qs = np.linspace(1.001, 0.999 * float(dg.gap_pumping_flow(RHO, MU, w1, w2, 0.03, 0.09, H))
                     / float(dg.gap_pumping_flow(RHO, MU, w1, w2, 0.03, 0.03 * (1 + 1e-9), H)),
                     50) * float(dg.gap_pumping_flow(RHO, MU, w1, w2, 0.03, 0.03 * (1 + 1e-9), H))
    r_w = dg.wetted_outer_radius(qs, RHO, MU, w1, w2, 0.03, 0.09, H)
    np.testing.assert_allclose(dg.gap_pumping_flow(RHO, MU, w1, w2, 0.03, r_w, H), qs, rtol=1e-12)
    k = _pumping_factor_by_finite_differences(w1, w2)
    p_e, _ = integrate.quad(lambda r: 12 * RHO * k * r - 6 * MU * q / (math.pi * H**3 * r),
                            RI, r_e)
    scale = 12 * RHO * k * (r_e**2 - RI**2) / 2  # size of either term
    assert abs(p_e) < 1e-3 * scale


def test_drag_peaks_and_declines_when_the_flow_no_longer_fills_the_gap():
    dw = np.linspace(1.0, 600.0, 600)
    q = 2.0 / 60e3  # 2 L/min per pack
    t, r_e = dg.open_clutch_drag_torque(MU, RHO, 0.0, dw, RI, RO, H, N, q)
    k = int(np.argmax(t))
    assert 0 < k < dw.size - 1, "an interior peak"
    assert np.all(r_e[:k] == RO), "full gap up to the peak"
    assert np.all(np.diff(t[:k]) > 0), "rising (linearly) while full"
    assert r_e[-1] < RO and t[-1] < 0.2 * t[k], "falls well below the peak at high speed"
    # the peak sits where the pumping capacity of the full gap equals the supply
    q_full = dg.gap_pumping_flow(RHO, MU, 0.0, dw[k], RI, RO, H) * N
    assert q_full == pytest.approx(q, rel=0.02)
    # more flow: later and higher peak
    t2, _ = dg.open_clutch_drag_torque(MU, RHO, 0.0, dw, RI, RO, H, N, 2 * q)
    assert np.argmax(t2) > k and t2.max() > t.max()


def test_drag_rises_in_cold_oil():
    dw = np.linspace(10.0, 600.0, 60)
    q = 1.0 / 60e3
    t90, _ = dg.open_clutch_drag_torque(PAPER_ATF.dynamic_viscosity(90.0), PAPER_ATF.density(90.0),
                                        0.0, dw, RI, RO, H, N, q)
    t40, _ = dg.open_clutch_drag_torque(PAPER_ATF.dynamic_viscosity(40.0), PAPER_ATF.density(40.0),
                                        0.0, dw, RI, RO, H, N, q)
    assert np.all(t40 >= t90) and t40.max() > 2.0 * t90.max()


def test_palmgren_no_load_torque_hand_value():
    nu, n_rpm, dm, f0 = 8e-6, 3000.0, 0.0217, 3.0
    m0 = brg.palmgren_torques(0.0, n_rpm * RPM, nu, dm, f0)[0]
    hand = 1e-7 * f0 * (8.0 * 3000.0) ** (2 / 3) * 21.7**3 * 1e-3  # N·mm -> N·m
    assert float(m0) == pytest.approx(hand, rel=1e-12)
    low = brg.palmgren_torques(0.0, 100 * RPM, nu, dm, f0)[0]  # ν n = 800 < 2000
    assert float(low) == pytest.approx(160e-7 * f0 * 21.7**3 * 1e-3, rel=1e-12)
    assert float(brg.palmgren_torques(0.0, 0.0, nu, dm, f0)[0]) == 0.0


# ------------------------------------------------------------------ in the power flow
@pytest.fixture(scope="module")
def total_model():
    return TransmissionModel()


def test_open_elements_per_gear_match_the_shift_table(total_model):
    doc = bundled_doc()
    every = set(doc["shift_elements"])
    for name, engaged in doc["gears"].items():
        gear = -1 if name == "R" else int(name)
        res = total_model.solve(gear, 2250 * RPM, 150.0)
        assert set(res.spin.elements) == every - set(engaged), name
        assert len(res.spin.elements) == 2  # two of five elements open in every gear


@pytest.mark.parametrize("model", ["ehl", "none"])
def test_energy_balance_with_drag(model):
    tm = TransmissionModel(None, model)
    for gear in (1, 2, 4, 6, 7, 8, -1):
        w = np.array([800, 2250, 4500]) * RPM
        res = tm.solve(gear, w, np.array([30.0, 150.0, 400.0]), oil_temperature_c=[40, 90, 90])
        assert np.all(res.load_independent_loss > 0)
        bal = res.input_power - res.output_power - res.total_loss
        assert np.max(np.abs(bal) / np.abs(res.input_power)) <= 1e-9
        if model == "none":  # lossless gears: the whole loss is the drag
            np.testing.assert_allclose(res.input_power - res.output_power,
                                       res.load_independent_loss, rtol=1e-9)


def test_drag_torques_are_equal_and_opposite_and_brake_drag_goes_to_the_housing():
    """Lossless gears, drag only, prescribed output torque 0 with the input driving: the input
    torque times input speed equals the sum of drag powers, and member external torques close
    the balance (the planets carry nothing)."""
    tm = TransmissionModel(None, "none")
    res = tm.solve(8, 2250 * RPM, output_torque=0.0)
    assert res.input_torque[0] * res.input_speed[0] == pytest.approx(
        float(res.load_independent_loss[0]), rel=1e-9)
    for m, t in res.member_torques.items():
        if m.startswith(("p", "q")):
            assert abs(t[0]) < 1e-9


def test_drag_rises_at_cold_oil_in_the_transmission(total_model):
    # gears whose open brake A spins at 1000-1800 rpm: dry gap at 90 °C, full film at 40 °C
    for gear in (3, 4):
        hot = total_model.solve(gear, 1000 * RPM, 50.0, oil_temperature_c=90.0)
        cold = total_model.solve(gear, 1000 * RPM, 50.0, oil_temperature_c=40.0)
        assert cold.clutch_drag_loss[0] > hot.clutch_drag_loss[0]


def test_paper_scope_has_no_load_independent_losses():
    tp = TransmissionModel(scope="load-dependent")
    res = tp.solve(2, 2250 * RPM, 150.0)
    assert res.spin is None and res.load_independent_loss[0] == 0.0
    assert res.point()["scope"] == "load-dependent"
    direct = GearTrain(tp.transmission, 2).solve(2250 * RPM, 150.0, loss_model=tp.loss_model)
    assert res.total_loss[0] == direct.total_loss[0]
    with pytest.raises(ValueError, match="scope"):
        TransmissionModel(scope="everything")


def test_planet_bearing_no_load_only_where_the_load_model_gives_none():
    trans = load_transmission()
    ehl = TransmissionModel(trans).loss_model
    train = GearTrain(trans, 8)  # gear 8 loads stage 2 only
    res = train.solve(2250 * RPM, 150.0, loss_model=ehl, spin_loss_model=SpinLossModel())
    loaded = {st.name for st in res.stages if st.loaded[0]}
    assert loaded == {"RS2"}
    nu = PAPER_ATF.kinematic_viscosity(90.0)
    for st, sr in zip(trans.stages, res.stages):
        part = res.spin.planet_bearings[st.name]
        if st.name in loaded:
            assert part.power_w[0] == 0.0
        else:
            wpc = sr.planet_speed[0]
            hand = st.planets * brg.palmgren_torques(0.0, wpc, nu, st.bearing.pitch_diameter,
                                                     3.0)[0] * abs(wpc)
            assert part.power_w[0] == pytest.approx(float(hand), rel=1e-12)
    every = train.solve(2250 * RPM, 150.0, loss_model=ehl,
                        spin_loss_model=SpinLossModel(planet_bearing_no_load="all"))
    assert every.spin.planet_bearings["RS2"].power_w[0] > 0


def _with_parts(doc):
    doc = copy.deepcopy(doc)
    doc["support_bearings"] = [{"name": "in", "members": ["c2"], "pitch_diameter_mm": 50.0,
                                "f0": 2.0}]
    doc["seals"] = [{"name": "out", "members": ["c4"], "friction_torque_nm": 0.2},
                    {"name": "ring", "members": ["c2", "c4"], "friction_torque_nm": 0.1}]
    return doc


def test_support_bearings_and_seals():
    trans = transmission_from_dict(_with_parts(bundled_doc()))
    tm = TransmissionModel(trans, "none")
    res = tm.solve(2, 2250 * RPM, 150.0)
    w_in, w_out = res.input_speed[0], res.output_speed[0]
    assert res.spin.seals["out"].power_w[0] == pytest.approx(0.2 * abs(w_out))
    assert res.spin.seals["ring"].power_w[0] == pytest.approx(0.1 * abs(w_in - w_out))
    nu = PAPER_ATF.kinematic_viscosity(90.0)
    m0 = 1e-7 * 2.0 * (nu * 1e6 * 2250) ** (2 / 3) * 50.0**3 * 1e-3
    assert res.spin.support_bearings["in"].power_w[0] == pytest.approx(m0 * w_in, rel=1e-12)
    bal = res.input_power - res.output_power - res.total_loss
    assert abs(bal[0]) <= 1e-9 * res.input_power[0]
    assert res.seal_loss[0] == pytest.approx(0.2 * abs(w_out) + 0.1 * abs(w_in - w_out))
    direct = TransmissionModel(trans, "none").solve(6, 2250 * RPM, 150.0)  # direct drive
    assert direct.spin.seals["ring"].power_w[0] == 0.0


@pytest.mark.parametrize("change,match", [
    ({"interfaces": 0}, "interfaces must be an integer >= 1"),
    ({"interfaces": 2.5}, "interfaces"),
    ({"outer_radius_mm": 60.0}, "must exceed inner_radius_mm"),
    ({"clearance_mm": -0.1}, "clearance_mm' must be a positive"),
    ({"clearance_mm": 20.0}, "not small against the inner radius"),
    ({"cooling_flow_l_min": -1.0}, "cooling_flow_l_min must be >= 0"),
    ({"groove_factor": 1.5}, r"groove_factor must be a number in \(0, 1\]"),
    ({"groove_factor": True}, "groove_factor"),
    ({"viscosity": 3}, "unknown field"),
])
def test_bad_drag_data_are_rejected_with_a_message(change, match):
    doc = bundled_doc()
    doc["shift_elements"]["C"]["drag"].update(change)
    with pytest.raises(TransmissionError, match=match):
        transmission_from_dict(doc)


def test_bad_support_bearing_and_seal_data_are_rejected():
    doc = _with_parts(bundled_doc())
    doc["seals"][0]["members"] = ["p1"]
    with pytest.raises(TransmissionError, match="planet 'p1' cannot"):
        transmission_from_dict(doc)
    doc = _with_parts(bundled_doc())
    doc["support_bearings"][0]["f0"] = 0.0
    with pytest.raises(TransmissionError, match="'f0' must be a positive"):
        transmission_from_dict(doc)
    doc = _with_parts(bundled_doc())
    doc["seals"][1]["members"] = ["c2", "c4", "s1"]
    with pytest.raises(TransmissionError, match="one member .* or two"):
        transmission_from_dict(doc)


# ------------------------------------------------------------------ message mapping
def test_message_fields_map_the_solver_result_field_by_field():
    from gearloss_ros.loss_message import FLOAT_ARRAY_FIELDS, invalid_fields, loss_fields

    res = TransmissionModel().solve(7, np.array([1500.0, 3000.0]) * RPM, np.array([80.0, 200.0]),
                                    oil_temperature_c=np.array([40.0, 90.0]))
    for i in range(2):
        f = loss_fields(res, i)
        parts = res.spin
        assert f["scope"] == "total"
        assert f["open_elements"] == sorted(parts.elements) == ["B", "E"]
        for k, name in enumerate(f["open_elements"]):
            p = parts.elements[name]
            assert f["open_element_slip"][k] == float(p.relative_speed[i])
            assert f["open_element_drag"][k] == float(p.torque[i])
            assert f["open_element_loss"][k] == float(p.power_w[i])
        # sums by a separate loop over the parts
        drag = sum(float(p.power_w[i]) for p in parts.elements.values())
        no_load = sum(float(p.power_w[i]) for p in parts.planet_bearings.values())
        assert f["clutch_drag_loss"] == pytest.approx(drag, rel=1e-14)
        assert f["bearing_no_load_loss"] == pytest.approx(no_load, rel=1e-14)
        assert f["seal_loss"] == 0.0
        assert f["load_independent_loss"] == pytest.approx(drag + no_load, rel=1e-14)
        stages = sum(float(st.total_w[i]) for st in res.stages)
        assert f["load_dependent_loss"] == pytest.approx(stages, rel=1e-14)
        assert f["total_loss"] == pytest.approx(stages + drag + no_load, rel=1e-14)
        assert f["input_power"] - f["output_power"] == pytest.approx(f["total_loss"], rel=1e-9)
    paper = loss_fields(TransmissionModel(scope="load-dependent").solve(7, 2000 * RPM, 100.0), 0)
    assert paper["scope"] == "load-dependent" and paper["open_elements"] == []
    assert paper["load_independent_loss"] == 0.0
    assert paper["load_dependent_loss"] == paper["total_loss"]
    bad = invalid_fields(0, "neutral", 2)
    assert math.isnan(bad["load_independent_loss"]) and bad["open_elements"] == []
    assert set(FLOAT_ARRAY_FIELDS) <= set(bad)


def test_message_definition_documents_the_new_fields_with_units():
    from gearloss_ros.bagio import REPO_MSG_DIR

    text = (REPO_MSG_DIR / "GearTrainLoss.msg").read_text()
    decl = {}
    for line in text.splitlines():
        code, _, comment = line.partition("#")
        if code.split() and len(code.split()) == 2:
            decl[code.split()[1]] = (code.split()[0], comment)
    want = {"scope": "string", "load_dependent_loss": "float64",
            "load_independent_loss": "float64", "clutch_drag_loss": "float64",
            "bearing_no_load_loss": "float64", "seal_loss": "float64",
            "open_elements": "string[]", "open_element_slip": "float64[]",
            "open_element_drag": "float64[]", "open_element_loss": "float64[]"}
    units = {"open_element_slip": "rad/s", "open_element_drag": "N*m"}
    for name, typ in want.items():
        assert decl[name][0] == typ, name
        if typ.startswith("float64"):
            assert units.get(name, "W") in decl[name][1], name


def test_film_heating_is_self_consistent_and_lowers_a_flooded_drag():
    trans = load_transmission()
    d = trans.shift_elements["A"].drag
    heated, iso = SpinLossModel(), SpinLossModel(film_heating=False)
    w = np.array([50.0, 105.0, 400.0])  # brake A slipping; 40 °C: full, full, dry
    t_in = np.full(3, 40.0)
    torque, r_e, t_f = heated.clutch_drag(d, 0.0, w, t_in)
    p = torque * w
    lub = PAPER_ATF
    dt = p / (lub.density(t_f) * 2000.0 * d.cooling_flow)
    # solved (wetted and dry: a dry gap's ΔT still changes with ρ(T_f)) to the stated tolerance
    np.testing.assert_allclose(t_f, t_in + 0.5 * dt, rtol=0, atol=2e-9)
    assert spinloss.HEATING_TOLERANCE_K == 1e-9
    # the torque is the isothermal model evaluated at the film temperature
    ref, _ = dg.open_clutch_drag_torque(lub.dynamic_viscosity(t_f), lub.density(t_f), 0.0, w,
                                        d.inner_radius, d.outer_radius, d.clearance,
                                        d.interfaces, d.cooling_flow)
    np.testing.assert_allclose(torque, ref, rtol=1e-9)
    t_iso, _, t_same = iso.clutch_drag(d, 0.0, w, t_in)
    assert np.all(t_same == t_in)
    assert torque[1] < t_iso[1] and t_f[1] > t_in[1] + 5  # flooded at 105 rad/s: heats up
    assert torque[2] == pytest.approx(t_iso[2], rel=1e-6)  # dry gap: air shear, no heating


# ------------------------------------------------------------------ command line
def _cli(*args):
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "gearloss_core.cli", *args],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout if "--json" not in args else json.loads(proc.stdout)


def test_solve_json_and_table_split_the_losses_by_scope():
    d = _cli("solve", "--gear", "8", "--speed-rpm", "2250", "--torque-nm", "150", "--json")
    assert d["scope"] == "total"
    assert d["total_loss_w"] == pytest.approx(d["load_dependent_loss_w"]
                                              + d["load_independent_loss_w"], rel=1e-12)
    assert d["load_dependent_loss_w"] == pytest.approx(sum(st["total_w"] for st in d["stages"]),
                                                       rel=1e-12)
    spin = d["load_independent"]
    assert set(spin["elements"]) == {"B", "C"}
    assert d["clutch_drag_loss_w"] == pytest.approx(
        sum(p["power_w"] for p in spin["elements"].values()), rel=1e-12)
    assert d["input"]["power_w"] - d["output"]["power_w"] == pytest.approx(d["total_loss_w"],
                                                                           rel=1e-9)
    p = _cli("solve", "--gear", "8", "--speed-rpm", "2250", "--torque-nm", "150", "--json",
             "--scope", "load-dependent")
    assert p["scope"] == "load-dependent" and p["load_independent"] is None
    assert p["load_independent_loss_w"] == 0.0 and p["total_loss_w"] == p["load_dependent_loss_w"]
    table = _cli("solve", "--gear", "8", "--speed-rpm", "2250", "--torque-nm", "150")
    assert "load-independent" in table and "brake" in table


@pytest.mark.parametrize("element,flow_factor", [("A", 0.1), ("A", 1.0), ("A", 3.0), ("C", 0.5),
                                                 ("C", 1.0)])
def test_film_temperature_against_plain_bisection(element, flow_factor):
    """The production solve (safeguarded Newton, converged to |residual| ≤ 1e-9 K) against a
    separate 200-step bisection of T_f = T_in + ½ P(T_f)/(ρ(T_f) c_p Q) with the isothermal
    model on a bracket that certainly holds the root, over slip speeds × oil temperatures that
    cross the full/partly wetted/dry transitions (a dense grid: every point must converge)."""
    el = load_transmission().shift_elements[element].drag
    d = dataclasses.replace(el, cooling_flow=el.cooling_flow * flow_factor)
    s, c = np.meshgrid(np.geomspace(1.0, 7000.0, 150) * RPM, np.linspace(-20.0, 140.0, 33),
                       indexing="ij")
    w, t_in = s.ravel(), c.ravel()
    iso = SpinLossModel(film_heating=False)

    def excess(t):
        p = iso.clutch_drag(d, 0.0, w, t)[0] * w
        return t_in + 0.5 * p / (PAPER_ATF.density(t) * 2000.0 * d.cooling_flow) - t

    lo, hi = t_in.copy(), t_in + 2 * np.maximum(excess(t_in), 0.0) + 1.0
    assert np.all(excess(hi) < 0)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        up = excess(mid) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    torque, r_e, t_f = SpinLossModel().clutch_drag(d, 0.0, w, t_in)
    # the stated tolerance: |residual| ≤ 1e-9 K as the solve evaluates it; re-evaluated here it
    # carries the round-off of the wetted radius (amplified where r_e − r_i → 0 at the dry
    # transition: ~1e-9 K per 1e-12 K of T), so 1e-8 K; T_f itself is then within 1.5e-9 K
    assert np.all(np.abs(excess(t_f)) <= 1e-8)
    np.testing.assert_allclose(t_f, 0.5 * (lo + hi), rtol=0, atol=1.5e-9)
    wetted = r_e > d.inner_radius
    assert 50 < np.count_nonzero(wetted) < w.size - 50  # both regimes on the grid
    assert np.all(t_f > t_in)


# ------------------------------------------------------------------ equivalence with the
# spin evaluation before it was made faster (values in tests/data/spin_reference.npz, written by
# scripts/make_spin_reference.py from that code)
SPIN_REFERENCE = Path(__file__).parent / "data" / "spin_reference.npz"


@pytest.mark.parametrize("element", ["A", "B", "C", "D", "E"])
def test_open_element_drag_matches_the_stored_reference(element):
    """Drag torque, wetted radius and film temperature of every drag element of the bundled
    8-speed over slip speeds × oil temperatures × cooling flows, ≤ 1e-9 relative to the values
    the previous implementation computed (fixed-count Newton and film-temperature steps; the
    film temperatures updated where that sequence had not converged, see
    scripts/make_spin_reference.py), the film temperature within 2e-9 K."""
    ref = np.load(SPIN_REFERENCE)
    drag = load_transmission().shift_elements[element].drag
    model = SpinLossModel()
    w1, w2, temp, factor = ref["omega_1"], ref["omega_2"], ref["oil_c"], ref["flow_factor"]
    wetted = 0
    for f in np.unique(factor):
        sel = factor == f
        d = dataclasses.replace(drag, cooling_flow=drag.cooling_flow * f)
        torque, r_e, t_f = model.clutch_drag(d, w1[sel], w2[sel], temp[sel])
        np.testing.assert_allclose(torque, ref[f"{element}|torque"][sel], rtol=1e-9, atol=0)
        np.testing.assert_allclose(r_e, ref[f"{element}|wetted_radius"][sel], rtol=1e-9, atol=0)
        # T_f: both converged solves (|residual| ≤ 1e-9 K), so within twice that, in K
        np.testing.assert_allclose(t_f, ref[f"{element}|film_temperature_c"][sel], rtol=0,
                                   atol=2 * spinloss.HEATING_TOLERANCE_K)
        wetted += np.count_nonzero((r_e > d.inner_radius) & (t_f > temp[sel]))
    assert wetted > 50  # the grid exercises the film-temperature solve, not only dry gaps


def test_open_elements_as_one_array_equal_one_at_a_time():
    """evaluate() solves all open elements and points as one array; each element alone, point
    by point, gives the same values (a point's result does not depend on the batch)."""
    trans = load_transmission()
    model = SpinLossModel()
    rng = np.random.default_rng(3)
    n = 40
    w1 = rng.uniform(-300.0, 300.0, (3, n)) * np.array([[0.0], [1.0], [1.0]])
    w2 = w1 + rng.uniform(0.0, 700.0, (3, n))
    temp = rng.uniform(-10.0, 120.0, n)
    drags = [trans.shift_elements[e].drag for e in ("A", "C", "E")]
    torque, r_e, t_f = model.open_elements_drag(drags, w1, w2, temp)
    for i, d in enumerate(drags):
        for j in range(n):
            one = [float(v) for v in model.clutch_drag(d, w1[i, j], w2[i, j], temp[j])]
            assert [torque[i, j], r_e[i, j], t_f[i, j]] == pytest.approx(one, rel=1e-12)


def test_gap_kernel_equals_the_equations_term_by_term():
    """OpenClutchGaps (terms hoisted out of the temperature loop) against the module's separate
    functions: Couette torque of the wetted annulus plus the air-sheared rest, with r_e from
    gap_pumping_flow(r_e) = Q/N solved by a plain bisection."""
    w2 = np.geomspace(5.0, 600.0, 60)
    partial = 0
    for temp, q in itertools.product((20.0, 40.0, 90.0), (2e-6, 1e-5, 5e-5, 2e-4)):
        mu, rho = PAPER_ATF.dynamic_viscosity(temp), PAPER_ATF.density(temp)
        torque, r_e = dg.OpenClutchGaps(0.0, w2, RI, RO, H, N, q).torque(
            np.full(w2.size, mu), np.full(w2.size, rho))
        lo, hi = np.full(w2.size, RI), np.full(w2.size, RO)
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            more = dg.gap_pumping_flow(rho, mu, 0.0, w2, RI, mid, H) < q / N
            lo, hi = np.where(more, mid, lo), np.where(more, hi, mid)
        full = dg.gap_pumping_flow(rho, mu, 0.0, w2, RI, RO, H) <= q / N
        dry = 2 * math.pi * rho * dg.centrifugal_pumping_factor(0.0, w2) * H**3 * RI**2 / mu > q / N
        r_ref = np.where(full, RO, np.where(dry, RI, 0.5 * (lo + hi)))
        np.testing.assert_allclose(r_e, r_ref, rtol=1e-12)
        hand = N * (dg.couette_drag_torque(mu, w2, RI, r_ref, H)
                    + dg.couette_drag_torque(dg.AIR_VISCOSITY, w2, r_ref, RO, H))
        np.testing.assert_allclose(torque, hand, rtol=1e-10)
        partial += np.count_nonzero(~full & ~dry)
    assert partial > 10


def test_torque_slope_against_central_differences():
    """d(drag torque)/d(oil temperature) of OpenClutchGaps.torque_slope (used by the Newton
    steps of the film-temperature solve) against central differences of the torque over the
    oil state, in full, partly wetted and dry gaps."""
    lub = PAPER_ATF
    w2 = np.geomspace(5.0, 600.0, 80)
    gaps = dg.OpenClutchGaps(0.0, w2, RI, RO, H, N, 2e-5)
    a = lub.thermal_expansion
    regimes = set()
    for temp in (20.0, 40.0, 90.0):
        t = np.full(w2.size, temp)
        rho = lub.density(t)
        dln_mu = -lub.temperature_viscosity(t)
        dln_nu = dln_mu + a / (1.0 - a * (t - 15.0))
        torque, r_e, slope = gaps.torque_slope(lub.dynamic_viscosity(t), rho, dln_mu, dln_nu)
        h = 1e-4
        up = gaps.torque(lub.dynamic_viscosity(t + h), lub.density(t + h))
        down = gaps.torque(lub.dynamic_viscosity(t - h), lub.density(t - h))
        fd = (up[0] - down[0]) / (2 * h)
        # away from the two kinks (full/partly wetted, partly wetted/dry) where the one-sided
        # slopes differ
        smooth = (up[1] == r_e) & (down[1] == r_e) | ((up[1] < RO) & (down[1] < RO)
                                                       & (up[1] > RI) & (down[1] > RI))
        np.testing.assert_allclose(slope[smooth], fd[smooth], rtol=1e-6, atol=1e-12)
        np.testing.assert_array_equal(torque, gaps.torque(lub.dynamic_viscosity(t), rho)[0])
        regimes |= {"full" if r == RO else "dry" if r == RI else "partial" for r in r_e[smooth]}
    assert regimes == {"full", "partial", "dry"}
