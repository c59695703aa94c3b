"""The default loss model against what the paper reports (§3, Figs. 3–6), and the physics checks
with the real models. Trends the model misses are strict expected failures stating the value."""

import math

import numpy as np
import pytest

from gearloss_core.analysis.calibration import TARGETS_W, totals
from gearloss_core.losses.models import load_calibration
from gearloss_core.chain import TransmissionModel
from gearloss_core.analysis.validation import GEARS, validate

RPM = math.pi / 30


@pytest.fixture(scope="module")
def report():
    return validate("ehl")


@pytest.fixture(scope="module")
def model():
    return TransmissionModel(None, "ehl")


def test_validate_runs_every_item(report):
    keys = {i.key for i in report.items}
    assert {"total_G2", "total_G7", "ranking", "g8_below_g1", "loaded_stages", "bearing_share",
            "ext_int", "temp_total", "temp_mesh", "temp_bearing", "rough_all", "sf_suns",
            "sf_planets", "max_G2", "max_G7", "linearity", "energy", "iso_mesh", "palmgren",
            "skf"} <= keys
    assert set(report.per_gear) == {str(g) for g in GEARS}


def test_stored_calibration_reproduces_its_targets():
    """The stored parameters still hit the two fitted totals with the current code (fails if the
    physics changed without re-running `gearloss calibrate --write`)."""
    cal = load_calibration()
    assert set(cal["parameters"]) <= {"boundary_friction", "rolling_traction_factor",
                                      "palmgren_f1"} and len(cal["parameters"]) <= 3
    t = totals(cal["parameters"], model="ehl-uncalibrated", **cal["fixed"])
    for g, target in TARGETS_W.items():
        assert t[g] == pytest.approx(target, rel=0.01)


def test_ranking_g2_largest_g7_smallest(report):
    assert report.item("ranking").agrees, report.item("ranking").ours


def test_g8_below_g1(report):
    assert report.item("g8_below_g1").agrees


def test_loaded_stages_match_paper(report):
    assert report.item("loaded_stages").agrees


@pytest.mark.xfail(strict=True, reason="measured bearing share 0.076 (G1) – 0.252 (G5); paper "
                   "1/5–1/3 in every gear. Low gears lose most in the RS4 meshes; the published "
                   "Palmgren load term is too small to lift the bearings to 1/5 there")
def test_bearing_share_between_015_and_040(report):
    for g, d in report.per_gear.items():
        assert 0.15 <= d["bearing_share"] <= 0.40, (g, d["bearing_share"])


def test_smoother_gears_halve_mesh_loss(report):
    assert report.item("rough_all").value < 0.5


def test_temperature_effects(report):
    assert report.item("temp_mesh").value < 1.0  # mesh loss lower at 40 °C
    assert report.item("temp_bearing").value > 1.0  # bearing loss higher at 40 °C
    for d in report.per_gear.values():
        assert d["bearing_40c_w"] > d["bearing_w"]


def test_external_meshes_dominate_low_gears(report):
    assert report.item("ext_int").agrees


@pytest.mark.xfail(strict=True, reason="measured −8 % (suns) and −12.5 % (planets) vs paper −15 % "
                   "and −30 %: at Λ ≈ 0.1–0.2 the asperity load share is too flat in roughness "
                   "(docs/model.rst)")
def test_superfinishing_suns_and_planets(report):
    assert report.item("sf_suns").agrees and report.item("sf_planets").agrees


def test_near_linear_scaling(report):
    assert report.item("linearity").agrees
    assert report.item("max_G2").value == pytest.approx(2710.0, rel=0.10)


# ---------------------------------------------------------------- physics checks, real models
@pytest.mark.parametrize("name", ["ehl", "ehl-uncalibrated", "xu2007"])
def test_energy_balance_every_gear_real_models(name):
    m = TransmissionModel(None, name)
    for g in sorted(m.transmission.gears):
        res = m.solve(g, np.array([750.0, 2250.0, 4500.0]) * RPM, np.array([75.0, 150.0, -300.0]),
                      oil_temperature_c=np.array([40.0, 90.0, 110.0]))
        assert res.converged.all()
        np.testing.assert_allclose(res.input_power - res.output_power, res.total_loss,
                                   rtol=1e-9, atol=1e-9 * np.abs(res.input_power).max())
        assert np.all(np.isfinite(res.total_loss))
        if g != 6:
            assert np.all(res.total_loss > 0)


def test_zero_torque_zero_speed_and_direct_drive(model):
    for g in (1, 2, 5, 7, -1):
        res = model.solve(g, np.array([0.0, 2250 * RPM]), np.array([150.0, 0.0]))
        np.testing.assert_array_equal(res.load_dependent_loss, 0.0)
        assert res.load_independent_loss[0] == 0.0  # nothing spins
    d = model.solve(6, 2250 * RPM, 150.0)
    assert d.mesh_loss[0] == 0.0 and d.load_dependent_loss[0] == 0.0


def test_discretisation_converged(model):
    """Doubling K (segments) and L (positions) changes the losses by less than 0.5 %."""
    from gearloss_core.losses.models import MODEL_POSITIONS, MODEL_SEGMENTS

    fine = TransmissionModel(None, "ehl", segments=2 * MODEL_SEGMENTS,
                             positions=2 * MODEL_POSITIONS)
    for g in GEARS:
        for speed_rpm, torque in ((2250, 150.0), (4500, 450.0), (750, 75.0)):
            a = model.solve(g, speed_rpm * RPM, torque).total_loss[0]
            b = fine.solve(g, speed_rpm * RPM, torque).total_loss[0]
            assert abs(b / a - 1) < 0.005, (g, speed_rpm, torque, a, b)


def test_load_distribution_effect_is_bounded(model):
    """The documented alternative (parabolic tooth-pair stiffness) moves the totals by a few
    per cent, not more: the uniform default is not a hidden tuning knob."""
    alt = TransmissionModel(None, "ehl", load_distribution="parabolic_stiffness")
    for g in (2, 7):
        a = model.solve(g, 2250 * RPM, 150.0).total_loss[0]
        b = alt.solve(g, 2250 * RPM, 150.0).total_loss[0]
        assert 0.85 < b / a < 1.0, (g, a, b)


def test_batch_solve_equals_single_point_solves(model):
    """Each point leaves the iteration when it converges: a batch gives what each point gives
    alone (what makes the live node and the offline analyzer agree)."""
    w = np.array([900.0, 2250.0, 4100.0, 3000.0]) * RPM
    t = np.array([60.0, 150.0, 420.0, -120.0])
    temp = np.array([30.0, 90.0, 100.0, 70.0])
    batch = model.solve(3, w, t, oil_temperature_c=temp)
    for i in range(w.size):
        one = model.solve(3, w[i], t[i], oil_temperature_c=temp[i])
        assert batch.total_loss[i] == pytest.approx(one.total_loss[0], rel=1e-12)
        assert batch.point_iterations[i] == one.point_iterations[0]


@pytest.mark.parametrize("gear,oil_c,speed,torque", [
    (2, 28.8, 105.767204, 0.593780541), (5, 32.1, 156.049781, 3.94069204),
    (2, 34.7, 121.216342, 0.215550537), (5, 33.9, 134.785531, 1.03590943)])
def test_lightly_loaded_wltc_samples_converge(model, gear, oil_c, speed, torque):
    """Samples of the WLTC cycle where plain fixed-point iteration oscillated (a lightly loaded
    stage's mesh torque swinging through zero): the relaxed iteration converges, energy exact."""
    res = model.solve(gear, speed, torque, oil_temperature_c=oil_c)
    assert res.converged[0]
    assert res.input_power[0] - res.output_power[0] == pytest.approx(res.total_loss[0], rel=1e-9)
