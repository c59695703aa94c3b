"""Power-flow solver (paper §2.1–2.3): kinematics, torque balance, loss torques, iteration."""

import copy
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from gearloss_core import LossModel, MeshLoss, BearingLoss, load_transmission
from gearloss_core.chain import TransmissionModel
from gearloss_core.evaluation.powerflow import ConvergenceError, GearTrain
from gearloss_core.gearbox.transmission import TransmissionError, transmission_from_dict

RPM = math.pi / 30

# the paper's 8-speed: published 8HP70 ratios and the paper's loaded stages per gear
REFERENCE_RATIOS = {1: 4.6957, 2: 3.1304, 3: 2.1039, 4: 1.6667, 5: 1.2845, 6: 1.0,
                    7: 0.8392, 8: 0.6667, -1: -3.2968}
REFERENCE_LOADED = {1: {4}, 2: {2, 4}, 3: {1, 4}, 4: {1, 2}, 5: {1, 2, 3, 4}, 6: set(),
                    7: {2, 3}, 8: {2}, -1: {2, 3, 4}}


@pytest.fixture(scope="module")
def zf():
    return load_transmission()


def bundled_doc():
    text = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()
    return tomllib.loads(text)


# ------------------------------------------------------------------ the 8-speed example
@pytest.mark.parametrize("gear", sorted(REFERENCE_RATIOS))
def test_ratios_match_reference(zf, gear):
    assert GearTrain(zf, gear).ratio == pytest.approx(REFERENCE_RATIOS[gear], abs=1e-4)


@pytest.mark.parametrize("gear", sorted(REFERENCE_LOADED))
def test_loaded_stage_pattern(zf, gear):
    res = GearTrain(zf, gear).solve(2250 * RPM, 150.0)
    loaded = {i + 1 for i, st in enumerate(res.stages) if st.loaded[0]}
    assert loaded == REFERENCE_LOADED[gear]


def test_gear2_speed_and_torque_table(zf):
    """Gear 2 at 2250 rpm, 150 N·m input, lossless (rpm, N·m): an independent reference table
    of the configuration (docs/transmission_file.rst)."""
    table = {  # stage: (ω_s, ω_c, ω_r, ω_p−ω_c, T_s, T_c, T_r)
        1: (0, 0, 0, 0, 123.19, -369.57, 246.38),
        2: (0, 2250, 3375, 4320, -50.00, 150.00, -100.00),
        3: (3375, 3375, 3375, 0, 0, 0, 0),
        4: (3375, 718.75, 0, -1970.77, 100.00, -469.57, 369.57),
    }
    res = GearTrain(zf, 2).solve(2250 * RPM, 150.0)
    w, t = res.member_speeds, res.member_torques
    for n, (ws, wc, wr, wpc, ts, tc, tr) in table.items():
        got = (w[f"s{n}"][0] / RPM, w[f"c{n}"][0] / RPM, w[f"r{n}"][0] / RPM,
               (w[f"p{n}"][0] - w[f"c{n}"][0]) / RPM)
        assert got == pytest.approx((ws, wc, wr, wpc), abs=0.01)
        assert (t[f"s{n}"][0], t[f"c{n}"][0], t[f"r{n}"][0]) == pytest.approx((ts, tc, tr),
                                                                              abs=0.01)
        assert t[f"p{n}"][0] == pytest.approx(0.0, abs=1e-9)
    assert res.output_torque[0] == pytest.approx(469.57, abs=0.01)
    assert res.output_speed[0] / RPM == pytest.approx(718.75, abs=0.01)
    assert res.input_power[0] == pytest.approx(35.34e3, rel=1e-3)


def test_reverse_circulates_power(zf):
    """Reverse circulates about 2.7 times the input power through the meshes (a property of the
    configuration, docs/transmission_file.rst)."""
    res = GearTrain(zf, -1).solve(2250 * RPM, 150.0)
    mesh_power = 0.0
    for st in res.stages:
        for m in st.meshes.values():
            mesh_power += m.count * abs(m.torque_a[0] * m.relative_speed_a[0])
    ratio = (mesh_power / 2) / res.input_power[0]  # two meshes share one stage's circulating power
    assert 2.3 < ratio < 3.1


@pytest.mark.parametrize("gear", sorted(REFERENCE_RATIOS))
def test_lossless_power_balance(zf, gear):
    speeds = np.array([750, 2250, 4500]) * RPM
    res = GearTrain(zf, gear).solve(speeds, np.array([75.0, 150.0, -450.0]))
    np.testing.assert_allclose(res.output_power, res.input_power, rtol=1e-9)
    # Σ T ω over all members (planets weighted by their branch count) is zero (paper Eq. 12)
    total = np.zeros(3)
    for st in zf.stages:
        for m in st.members:
            weight = st.planets if m in st.planet_members else 1
            total += weight * res.member_torques[m] * res.member_speeds[m]
    np.testing.assert_allclose(total, 0.0, atol=1e-9 * res.input_power.max())


def test_input_and_output_torque_prescriptions_agree(zf):
    gt = GearTrain(zf, 3)
    a = gt.solve(2000 * RPM, 200.0)
    b = gt.solve(2000 * RPM, output_torque=a.output_torque)
    assert b.input_torque[0] == pytest.approx(200.0, rel=1e-12)


# ------------------------------------------------------------------ a test loss model
class ProportionalLoss(LossModel):
    """Deterministic load- and speed-dependent losses for checking the solver (not physics):
    each mesh loses a fraction of its carrier-frame mesh power plus a speed term; each bearing
    loses load × speed × a length."""

    name = "test-proportional"

    def __init__(self, mesh_fraction=0.01, spin_w_per_rad_s=0.02, bearing_m=2e-4):
        self.f, self.c, self.lb = mesh_fraction, spin_w_per_rad_s, bearing_m

    def mesh_loss(self, mesh, s):
        p = np.abs(s.torque_a * s.omega_a)
        sliding = self.f * p
        rolling = self.c * np.abs(s.omega_a) * (np.abs(s.torque_a) > 0)
        return MeshLoss(sliding, rolling, np.ones_like(p), np.full_like(p, self.f))

    def bearing_loss(self, stage, bearing, s):
        return BearingLoss(self.lb * np.abs(s.radial_load * s.omega_planet),
                           np.ones_like(s.omega_planet))


@pytest.mark.parametrize("gear", sorted(REFERENCE_RATIOS))
@pytest.mark.parametrize("known", ["input", "output"])
def test_energy_balance_with_losses(zf, gear, known):
    model = TransmissionModel(zf, ProportionalLoss())
    speeds = np.array([750.0, 2250.0, 4500.0, 3000.0]) * RPM
    torques = np.array([75.0, 150.0, 450.0, -200.0])
    if known == "input":
        res = model.solve(gear, speeds, torques)
    else:
        ratio = model.ratio(gear)
        res = model.solve(gear, speeds, output_torque=torques * ratio)
    assert res.converged.all()
    assert res.iterations >= 1
    balance = res.input_power - res.output_power
    np.testing.assert_allclose(balance, res.total_loss, rtol=1e-9,
                               atol=1e-9 * np.abs(res.input_power).max())
    if gear != 6:
        assert np.all(res.total_loss > 0)
    # losses do not change which stages are loaded (paper assumption (i)); only those lose power
    for k, st in enumerate(res.stages):
        assert st.loaded.all() == ((k + 1) in REFERENCE_LOADED[gear])
        if (k + 1) not in REFERENCE_LOADED[gear]:
            assert np.all(st.total_w == 0.0)
    # losses never make output exceed input: |P_out| < |P_in| in drive, reversed when coasting
    drive = res.input_power > 0
    slack = 1 + 1e-12  # direct drive: equal to round-off
    assert np.all(np.abs(res.output_power[drive]) <= slack * np.abs(res.input_power[drive]))
    assert np.all(np.abs(res.input_power[~drive]) <= slack * np.abs(res.output_power[~drive]))
    # unconnected planets carry no external torque after convergence (Eq. 8a)
    for st in zf.stages:
        for p in st.planet_members:
            np.testing.assert_allclose(res.member_torques[p], 0.0, atol=1e-8)


def test_direct_drive_has_no_mesh_loss(zf):
    res = TransmissionModel(zf, ProportionalLoss(), scope="load-dependent").solve(
        6, 2250 * RPM, 150.0)
    assert res.total_loss[0] == pytest.approx(0.0, abs=1e-9)
    assert res.efficiency[0] == pytest.approx(1.0)
    # with the load-independent losses only the open brakes A and B (at input speed) drag
    total = TransmissionModel(zf, ProportionalLoss()).solve(6, 2250 * RPM, 150.0)
    assert total.load_dependent_loss[0] == pytest.approx(0.0, abs=1e-9)
    assert set(total.spin.elements) == {"A", "B"}
    assert total.clutch_drag_loss[0] > 0
    assert total.total_loss[0] == pytest.approx(total.clutch_drag_loss[0], rel=1e-12)


def test_zero_torque_and_zero_speed_limits(zf):
    model = TransmissionModel(zf, ProportionalLoss(spin_w_per_rad_s=0.0))
    res = model.solve(2, np.array([0.0, 2250 * RPM]), np.array([150.0, 0.0]))
    np.testing.assert_allclose(res.load_dependent_loss, 0.0, atol=1e-12)
    # at zero speed nothing drags; spinning at zero torque the open elements still do
    assert res.load_independent_loss[0] == 0.0 and res.load_independent_loss[1] > 0
    paper = TransmissionModel(zf, ProportionalLoss(spin_w_per_rad_s=0.0), scope="load-dependent")
    res = paper.solve(2, np.array([0.0, 2250 * RPM]), np.array([150.0, 0.0]))
    np.testing.assert_allclose(res.total_loss, 0.0, atol=1e-12)
    assert np.isnan(res.efficiency).all()  # no power flows
    # the centrifugal bearing load of a spinning but unloaded stage is counted only on request
    spin = TransmissionModel(zf, ProportionalLoss(spin_w_per_rad_s=0.0),
                             unloaded_stage_bearing_loss=True).solve(2, 2250 * RPM, 0.0)
    assert spin.bearing_loss[0] > 0  # (and the meshes that must now drive it lose a little)
    assert spin.input_power[0] - spin.output_power[0] == pytest.approx(spin.total_loss[0])


def test_losses_raise_input_power_at_fixed_output(zf):
    """Paper §2.3: at a given output power, including losses increases the input power."""
    lossless = GearTrain(zf, 2).solve(2250 * RPM, output_torque=469.57)
    lossy = TransmissionModel(zf, ProportionalLoss()).solve(2, 2250 * RPM, output_torque=469.57)
    assert lossy.input_torque[0] > lossless.input_torque[0]
    assert lossy.output_power[0] == pytest.approx(lossless.output_power[0])


def test_nonconvergence_is_reported(zf):
    class Runaway(ProportionalLoss):
        def mesh_loss(self, mesh, s):  # a loss larger than the power: no fixed point
            ml = super().mesh_loss(mesh, s)
            return MeshLoss(ml.sliding * 300, ml.rolling, ml.min_film_parameter,
                            ml.mean_friction_coefficient)

    model = TransmissionModel(zf, Runaway(), max_iterations=8)
    with pytest.raises(ConvergenceError, match="did not converge"):
        model.solve(2, 2250 * RPM, 150.0)
    res = model.solve(2, 2250 * RPM, 150.0, raise_on_nonconvergence=False)
    assert not res.converged[0] and res.residual[0] > 0


# ------------------------------------------------------------------ textbook planetary sets
def simple_set(kind="single", zs=30, zp=20, zq=None, zr=70, planets=4, inp="s1", out="c1",
               brake="r1"):
    m = 2.0  # mm, spur gears at reference centre distances
    stage = {"name": "PS", "kind": kind, "planets": planets, "normal_module_mm": m,
             "normal_pressure_angle_deg": 20.0, "helix_angle_deg": 0.0,
             "center_distance_mm": m * (zs + zp) / 2, "face_width_mm": 20.0,
             "sun": {"teeth": zs}, "planet": {"teeth": zp}, "ring": {"teeth": zr}}
    if kind == "double":
        stage["outer_planet"] = {"teeth": zq}
        stage["equal_spacing"] = False
        stage["planet_center_distance_mm"] = m * (zp + zq) / 2
        stage["ring_center_distance_mm"] = m * (zr - zq) / 2
    return {"stages": [stage], "configuration": {"connections": [], "input": inp, "output": out},
            "shift_elements": {"X": {"type": "brake", "members": [brake]}},
            "gears": {"1": ["X"]}}


@pytest.mark.parametrize("inp,out,brake,expected", [
    ("s1", "c1", "r1", 1 + 70 / 30),       # sun in, ring fixed
    ("r1", "c1", "s1", 1 + 30 / 70),       # ring in, sun fixed
    ("s1", "r1", "c1", -70 / 30),          # carrier fixed
    ("c1", "s1", "r1", 1 / (1 + 70 / 30)),  # overdrive
])
def test_single_planet_textbook_ratios(inp, out, brake, expected):
    tr = transmission_from_dict(simple_set(inp=inp, out=out, brake=brake))
    gt = GearTrain(tr, 1)
    assert gt.ratio == pytest.approx(expected, rel=1e-12)
    res = gt.solve(100.0, 10.0)
    # torque ratio = speed ratio, sum of external torques is zero (static equilibrium)
    assert res.output_torque[0] == pytest.approx(10.0 * expected, rel=1e-12)
    total = sum(res.member_torques[m][0] for m in ("s1", "c1", "r1"))
    assert total == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("inp,out,brake,expected", [
    ("s1", "c1", "r1", 1 - 90 / 30),      # Willis: (ωs−ωc)/(ωr−ωc) = +Zr/Zs
    ("r1", "c1", "s1", (90 - 30) / 90),
    ("s1", "r1", "c1", 90 / 30),          # carrier fixed: sun and ring turn the same way
])
def test_double_planet_textbook_ratios(inp, out, brake, expected):
    tr = transmission_from_dict(simple_set(kind="double", zs=30, zp=15, zq=16, zr=90,
                                           planets=3, inp=inp, out=out, brake=brake))
    gt = GearTrain(tr, 1)
    assert gt.ratio == pytest.approx(expected, rel=1e-12)
    sp = gt.unit_member_speeds()
    # inner and outer planet turn in opposite directions in the carrier frame, in teeth ratio
    assert (sp["p1"] - sp["c1"]) / (sp["q1"] - sp["c1"]) == pytest.approx(-16 / 15)
    res = TransmissionModel(tr, ProportionalLoss()).solve(1, 300.0, 20.0)
    assert res.total_loss[0] > 0
    assert res.input_power[0] - res.output_power[0] == pytest.approx(res.total_loss[0], rel=1e-9)
    assert len(res.stages[0].meshes) == 3


# ------------------------------------------------------------------ rejections
def reject(doc, match):
    with pytest.raises(TransmissionError, match=match):
        tr = transmission_from_dict(doc)
        for g in tr.gears:
            GearTrain(tr, g)


def test_reject_unknown_member_in_connection():
    doc = bundled_doc()
    doc["configuration"]["connections"].append(["c3", "x9"])
    reject(doc, r"unknown member 'x9'")


def test_reject_unknown_member_in_shift_element():
    doc = bundled_doc()
    doc["shift_elements"]["B"]["members"] = ["r7"]
    reject(doc, r"shift element B: unknown member 'r7'")


def test_reject_gear_with_unknown_element():
    doc = bundled_doc()
    doc["gears"]["3"] = ["B", "C", "Z"]
    reject(doc, r"gear 3: unknown shift element 'Z'")


def test_reject_under_constrained_gear():
    doc = bundled_doc()
    doc["gears"]["2"] = ["A", "B"]
    reject(doc, r"gear 2 \(A\+B\): under-constrained: 2 degrees of freedom remain; free members")


def test_reject_over_constrained_gear():
    doc = bundled_doc()
    doc["gears"]["2"] = ["A", "B", "C", "E"]
    reject(doc, r"gear 2 .*over-constrained")


def test_reject_brake_on_input():
    doc = bundled_doc()
    doc["shift_elements"]["F"] = {"type": "brake", "members": ["c2"]}
    doc["gears"]["3"] = ["F", "B", "C"]
    reject(doc, r"input c2 is held by a brake")


def test_clutch_inside_one_shaft_does_not_hold_anything():
    """A clutch between members already one shaft is redundant (accepted, test_topology); it
    cannot replace a missing element: the gear stays under-constrained and says which clutch
    joins members of one shaft."""
    doc = bundled_doc()
    doc["shift_elements"]["F"] = {"type": "clutch", "members": ["s1", "s2"]}
    doc["gears"]["3"] = ["F", "B", "C"]
    reject(doc, r"gear 3 \(F\+B\+C\): under-constrained: .*clutch F joins members that are "
                r"already one shaft")


def test_reject_ring_too_small():
    doc = bundled_doc()
    doc["stages"][3]["ring"]["teeth"] = 50
    reject(doc, r"stage 4 \(RS4\): inconsistent tooth counts: ring 50 must exceed")


def test_reject_assembly_condition():
    doc = bundled_doc()
    doc["stages"][0]["ring"]["teeth"] = 97
    reject(doc, r"stage 1 \(RS1\): inconsistent tooth counts: 4 equally spaced planets")


def test_reject_planet_as_output_and_bad_fields():
    doc = bundled_doc()
    doc["configuration"]["output"] = "p4"
    reject(doc, r"planet 'p4' cannot be connected")
    doc = bundled_doc()
    doc["stages"][0]["sun"]["teeth"] = 2.5
    reject(doc, r"stage 1 \(RS1\).sun: field 'teeth' has the wrong type")
    doc = bundled_doc()
    doc["stages"][1]["colour"] = "red"
    reject(doc, r"stage 2 \(RS2\): unknown field\(s\) \['colour'\]")
    doc = bundled_doc()
    del doc["stages"][2]["ring"]
    reject(doc, r"stage 3 \(RS3\): missing gear 'ring'")
    doc = bundled_doc()
    doc["stages"][0]["bearing"]["outer_race_diameter_mm"] = 30.0
    reject(doc, r"bearing: race diameters .* do not fit rollers")


def test_unknown_gear_and_file_errors(zf, tmp_path):
    with pytest.raises(TransmissionError, match=r"unknown gear 9"):
        GearTrain(zf, 9)
    with pytest.raises(TransmissionError, match="not found"):
        load_transmission(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[stages\nname=1")
    with pytest.raises(TransmissionError, match="not valid TOML"):
        load_transmission(bad)


def test_roughness_override(zf):
    smooth = zf.with_roughness(sun=0.1e-6, bearing=0.05e-6)
    for st in smooth.stages:
        assert st.gear("sun").roughness_rq == pytest.approx(0.1e-6)
        assert st.gear("planet").roughness_rq == pytest.approx(0.5e-6)
        assert st.bearing.roughness_rq == pytest.approx(0.05e-6)
        assert st.meshes[0].gear_a.roughness_rq == pytest.approx(0.1e-6)
    with pytest.raises(TransmissionError, match="unknown roughness target"):
        zf.with_roughness(carrier=1e-6)


def test_reject_mesh_that_cannot_work(tmp_path):
    """A file whose gear data cannot form a working mesh is rejected at load, naming the mesh."""
    text = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("center_distance_mm = 60.69", "center_distance_mm = 66.0"))
    with pytest.raises(TransmissionError, match=r"RS3 sun-planet"):
        load_transmission(bad)


def test_speeds_from_output_speed(zf):
    gt = GearTrain(zf, 2)
    a = gt.member_speeds(2250 * RPM)
    b = gt.member_speeds(output_speed=a["c4"])
    for m in a:
        assert b[m] == pytest.approx(a[m], rel=1e-12, abs=1e-12)
    with pytest.raises(ValueError):
        gt.member_speeds(1.0, output_speed=1.0)


# ---------------------------------------------------------------- relaxed iteration
#: urban bag at 13.98 s: 4th gear, input 149.97 rad/s and 3.31 N·m, oil 20.5 °C; with the
#: carrier allocation and the load-independent losses (drag 166 W of 497 W input) the RS2
#: sun-planet torque settles near +5e-5 N·m, where the EHL rolling loss is a steep power of the
#: load: β = 0.5 cycled there (true residual 1.6e-3 N·m), the adaptive β converges.
NEAR_ZERO_TORQUE_SAMPLE = dict(gear=4, input_speed=149.974398, input_torque=3.31134315,
                               oil_temperature_c=20.5)


def _solve(model, gear, input_speed, input_torque, oil_temperature_c, **kw):
    return model.train(gear).solve(input_speed, input_torque,
                                   oil_temperature_c=oil_temperature_c,
                                   loss_model=model.loss_model,
                                   loss_allocation=model.loss_allocation,
                                   spin_loss_model=model.spin_loss_model, **kw)


@pytest.mark.parametrize("allocation", ["carrier", "paper"])
@pytest.mark.parametrize("scope", ["total", "load-dependent"])
def test_near_zero_mesh_torque_converges_to_the_fixed_point(allocation, scope):
    model = TransmissionModel(None, "ehl", loss_allocation=allocation, scope=scope)
    res = _solve(model, **NEAR_ZERO_TORQUE_SAMPLE)
    assert res.converged[0] and res.residual[0] <= 1e-5
    # the same fixed point as a much tighter solve (an independent stopping point)
    tight = _solve(model, **NEAR_ZERO_TORQUE_SAMPLE, torque_tolerance=1e-10,
                   max_iterations=2000)
    assert tight.converged[0]
    assert abs(res.output_torque[0] - tight.output_torque[0]) <= 1e-4
    assert abs(res.total_loss[0] - tight.total_loss[0]) <= 1e-3
    balance = res.input_power - res.output_power - res.total_loss
    assert abs(balance[0]) <= 1e-9 * res.input_power[0]


def test_relaxed_iteration_reaches_the_plain_fixed_point(monkeypatch):
    """Relaxing from the 2nd iteration on (instead of the 9th) changes no converged result
    beyond the tolerance: the convergence test of a relaxed step is on the true residual
    (measured torque change / β), not on the shortened step."""
    import gearloss_core.evaluation.powerflow as pf

    model = TransmissionModel(None, "ehl")
    rng = np.random.default_rng(3)
    w = rng.uniform(50.0, 600.0, 40)
    t = rng.uniform(-300.0, 400.0, 40)
    c = rng.uniform(20.0, 110.0, 40)
    plain = model.solve(3, w, t, oil_temperature_c=c)
    monkeypatch.setattr(pf, "RELAXATION_AFTER", 1)
    relaxed = model.solve(3, w, t, oil_temperature_c=c)
    assert relaxed.converged.all()
    assert (relaxed.point_iterations > plain.point_iterations).any()
    scale = np.maximum(np.abs(plain.output_torque), 1.0)
    # both within ~ε_T/(1 − contraction) of the fixed point
    assert np.max(np.abs(relaxed.output_torque - plain.output_torque) / scale) <= 1e-4
    assert np.max(np.abs(relaxed.total_loss - plain.total_loss)) <= 1e-2
