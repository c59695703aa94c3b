"""Calibration to measured losses: recovery of known parameters from model-generated data with
noise, intervals that shrink with more data, the identifiability warning for the paper's
two-point dataset, the calibration file round trip and the CSV reader."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gearloss_core.analysis import calibration as cal
from gearloss_core.chain import TransmissionModel

RPM = math.pi / 30
TRUTH = {"boundary_friction": 0.07, "palmgren_f1": 3.6e-4}  # not the start values (0.061, 2.8e-4)
FIXED = {"bearing_load_term": "palmgren_m1", "rolling_traction_factor": 0.28}
NOISE = 0.02  #: relative std. dev. of the synthetic measurement noise (2 % of the loss)


def synthetic(repeats: int, seed: int = 1) -> cal.CalibrationData:
    """Model-generated losses with the TRUTH parameters at 3 gears x 2 speeds x 2 torques, each
    point repeated, plus Gaussian noise of NOISE relative (fixed seed)."""
    tm = TransmissionModel(None, "ehl-uncalibrated", scope="load-dependent", **FIXED, **TRUTH)
    grid = [(g, s, t) for g in (2, 5, 7) for s in (1500.0, 3000.0) for t in (80.0, 250.0)]
    g, s, t = (np.repeat(np.array(c), repeats) for c in zip(*grid))
    temp = np.full(g.size, 90.0)
    loss = tm.solve_samples(g, s * RPM, t, temp).scatter(lambda r: r.total_loss)
    noisy = loss * (1 + NOISE * np.random.default_rng(seed).standard_normal(loss.size))
    return cal.CalibrationData(g, s * RPM, t, temp, loss=noisy)


@pytest.fixture(scope="module")
def fits():
    small = cal.calibrate_to_data(synthetic(1), list(TRUTH), loss="linear", fixed=FIXED,
                                  kfold=3)
    large = cal.calibrate_to_data(synthetic(3), list(TRUTH), loss="linear", fixed=FIXED)
    return small, large


def test_recovers_known_parameters_inside_intervals(fits):
    for res in fits:
        for name, true in TRUTH.items():
            lo, hi = res["intervals"][name]
            assert lo < true < hi, (name, res["parameters"][name], (lo, hi))
        assert res["identifiable"] and not res["warnings"]
        # residuals are the noise: rms about NOISE x the mean loss (a few hundred W)
        rel = res["statistics"]["rms_residual_w"] / np.mean(res["measured_w"])
        assert 0.5 * NOISE < rel < 2 * NOISE


def test_intervals_shrink_with_more_data(fits):
    small, large = fits
    for name in TRUTH:
        w_small = np.diff(small["intervals"][name])[0]
        w_large = np.diff(large["intervals"][name])[0]
        # 3x the data: about 1/sqrt(3) the width; at least 30 % narrower
        assert w_large < 0.7 * w_small, (name, w_small, w_large)


def test_kfold_error_is_of_the_noise_size(fits):
    small, _ = fits
    kf = small["kfold"]
    assert kf["k"] == 3
    assert kf["fit_rms_w"] <= kf["rms_error_w"] < 3 * kf["fit_rms_w"]


def test_correlation_is_a_correlation_matrix(fits):
    c = np.array(list(fits[1]["correlation"].values()))
    assert np.allclose(c, c.T) and np.allclose(np.diag(c), 1.0)
    assert np.all(np.linalg.eigvalsh(c) > -1e-12)


def test_per_gear_residuals_add_up(fits):
    res = fits[0]
    r = res["predicted_w"] - res["measured_w"]
    for g, d in res["per_gear"].items():
        k = res["gear"] == g
        assert d["points"] == k.sum()
        assert d["mean_residual_w"] == pytest.approx(r[k].mean())


def test_calibration_file_round_trip(fits, tmp_path):
    res = fits[0]
    path = cal.write_calibration_file({**res, "data_file": "x.csv", "data_sha256": "ab"},
                                      tmp_path / "c.toml")
    loaded = cal.load_calibration_file(path)
    assert loaded["parameters"] == pytest.approx(res["parameters"])
    assert loaded["intervals"]["palmgren_f1"] == pytest.approx(list(res["intervals"]
                                                                    ["palmgren_f1"]))
    assert loaded["calibration"]["data_sha256"] == "ab"
    assert loaded["calibration"]["scope"] == "load-dependent"
    tm = cal.model_from_calibration(path, scope="load-dependent")
    direct = TransmissionModel(None, "ehl-uncalibrated", scope="load-dependent",
                               **FIXED, **res["parameters"])
    a = tm.solve(5, 2000 * RPM, 120.0).total_loss[0]
    b = direct.solve(5, 2000 * RPM, 120.0).total_loss[0]
    assert a == pytest.approx(b, rel=1e-12)


def test_paper_two_point_dataset_is_flagged_underdetermined(tmp_path):
    """`gearloss calibrate` with no --data fits the bundled paper totals: three parameters from
    two points; the output says so, the file records it, and --calibration loads it."""
    out = tmp_path / "paper.toml"
    run = subprocess.run([sys.executable, "-m", "gearloss_core.cli", "calibrate", "--out",
                          str(out), "--loss", "linear"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    assert "underdetermined: 3 parameters, 2 data points" in run.stdout
    assert "NOT identifiable" in run.stdout
    c = cal.load_calibration_file(out)
    assert c["calibration"]["identifiable"] is False
    assert math.isinf(c["calibration"]["condition_number"])
    assert all(math.isnan(v) for iv in c["intervals"].values() for v in iv)
    solve = subprocess.run([sys.executable, "-m", "gearloss_core.cli", "solve", "--gear", "7",
                            "--speed-rpm", "2250", "--torque-nm", "150", "--scope",
                            "load-dependent", "--calibration", str(out), "--json"],
                           capture_output=True, text=True, timeout=120)
    assert solve.returncode == 0, solve.stderr
    assert json.loads(solve.stdout)["total_loss_w"] == pytest.approx(129.0, rel=1e-3)


def test_csv_output_torque_gives_p_in_minus_p_out(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("gear,input_speed_rpm,input_torque_nm,oil_temp_c,output_torque_nm,"
                 "output_speed_rpm,weight\n2,2000,100,80,300,620,2\n7,1500,90,70,75,1800,1\n")
    d = cal.read_calibration_csv(p)
    tm = TransmissionModel(None, "none")
    expect = np.array([2000 * RPM * 100 - 620 * RPM * 300, 1500 * RPM * 90 - 1800 * RPM * 75])
    assert cal.measured_loss(d, tm) == pytest.approx(expect)
    assert list(d.weight) == [2, 1] and len(d.sha256) == 64
    q = tmp_path / "k.csv"  # no output speed: the kinematic one, input / ratio
    q.write_text("gear,input_speed_rpm,input_torque_nm,oil_temp_c,output_torque_nm\n"
                 "3,2000,100,80,200\n")
    r3 = tm.ratio(3)
    assert cal.measured_loss(cal.read_calibration_csv(q), tm)[0] == pytest.approx(
        2000 * RPM * (100 - 200 / r3))


@pytest.mark.parametrize("text, message", [
    ("gear,input_speed_rpm,input_torque_nm,loss_w\n2,1,1,1\n", "missing column(s) oil_temp_c"),
    ("gear,input_speed_rpm,input_torque_nm,oil_temp_c\n2,1,1,1\n", "loss_w or output_torque"),
    ("gear,input_speed_rpm,input_torque_nm,oil_temp_c,loss_w\n2,x,1,1,1\n", "not a number"),
    ("gear,input_speed_rpm,input_torque_nm,oil_temp_c,loss_w\n", "no data rows"),
])
def test_csv_errors(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(cal.CalibrationError, match=message.replace("(", r"\(").replace(")", r"\)")):
        cal.read_calibration_csv(p)


def test_unknown_parameter_and_point_outside_the_model(tmp_path):
    d = cal.CalibrationData(np.array([2]), np.array([2000 * RPM]), np.array([100.0]),
                            np.array([90.0]), loss=np.array([300.0]))
    with pytest.raises(cal.CalibrationError, match="not a calibratable parameter"):
        cal.calibrate_to_data(d, ["eyring_stress"])
    far = cal.CalibrationData(np.array([2]), np.array([2000 * RPM]), np.array([1e5]),
                              np.array([90.0]), loss=np.array([300.0]))
    with pytest.raises(cal.CalibrationError, match="outside the model's validity"):
        cal.calibrate_to_data(far, ["boundary_friction"])


def test_declared_parameters_and_bounds():
    decl = cal.calibratable_parameters("ehl-uncalibrated")
    assert set(cal.DEFAULT_START) <= set(decl)
    for name, (lo, hi) in decl.items():
        assert 0 < lo < hi


def test_bag_reader_measured_loss_is_p_in_minus_p_out():
    """`--data BAG`: valid samples with a measured output shaft, every N-th; the loss is
    ω_in·T_in − ω_out·T_out of the bag's own numbers (read here with bagio directly)."""
    from pathlib import Path

    from gearloss_ros import bagio, calibration_bag  # noqa: F401  (registers the reader)

    bag = Path(__file__).resolve().parents[1] / "bags" / "highway"
    d = cal.read_calibration_data(bag, every=50)
    assert 100 < len(d) < 300 and d.sha256 == cal.file_sha256(bag)
    inp = bagio.read_inputs(bag)
    by_stamp = {float(w): (w, t, wo, to) for w, t, wo, to in
                zip(inp.speed, inp.torque, inp.out_speed, inp.out_torque)}
    tm = TransmissionModel(None, "none")
    loss = cal.measured_loss(d, tm)
    for i in range(0, len(d), 17):
        w, t, wo, to = by_stamp[float(d.input_speed[i])]
        assert loss[i] == pytest.approx(w * t - wo * to, rel=1e-12)
    assert set(np.unique(d.gear)) <= set(tm.transmission.gears) and 0 not in d.gear


def test_bag_reader_takes_the_gears_of_the_given_transmission():
    """`gearloss calibrate --transmission X --data BAG`: the gears and limits are X's. With the
    3-speed TorqueFlite, the urban bag's samples in gears above 3 are not gears of that box and
    are left out (with the 8-speed they are data)."""
    from pathlib import Path

    from gearloss_core.gearbox.transmission import load_transmission
    from gearloss_ros import calibration_bag  # noqa: F401  (registers the reader)

    bag = Path(__file__).resolve().parents[1] / "bags" / "urban"
    eight = cal.read_calibration_data(bag, every=5)
    three_speed = load_transmission("torqueflite")
    three = cal.read_calibration_data(bag, every=5, transmission=three_speed)
    assert set(np.unique(eight.gear)) - set(three_speed.gears), "bag has no gear above 3"
    assert set(np.unique(three.gear)) <= set(three_speed.gears)
    assert len(three) < len(eight)
