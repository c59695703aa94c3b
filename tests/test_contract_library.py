"""Regression tests of issue 8 (library part): the validity contract in TransmissionModel, the
transmission file's [limits], the lubricant domain, roughness plausibility, loader errors."""

import math
import re
from importlib import resources

import numpy as np
import pytest

from gearloss_core.chain import TransmissionModel
from gearloss_core.losses.lossmodel import LossModel, MeshLoss
from gearloss_core.gearbox.transmission import TransmissionError, load_transmission
from gearloss_core.gearbox.validity import OperatingPointError, Status

RPM = math.pi / 30.0
BUNDLED = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()


@pytest.fixture(scope="module")
def model():
    return TransmissionModel()


def test_bad_points_of_an_array_are_nan_and_do_not_poison_the_others(model):
    w = np.array([2250 * RPM, 1e6 * RPM, np.nan, 3000 * RPM, 1500 * RPM, 2000 * RPM])
    t = np.array([150.0, 150.0, 150.0, 1e4, 300.0, 200.0])
    c = np.array([90.0, 90.0, 90.0, 90.0, -300.0, 60.0])
    res = model.solve(3, w, t, oil_temperature_c=c)
    assert res.status.tolist() == [0, 6, 6, 6, 6, 0]
    assert "1e+06 rpm" in res.reason[1] and "not finite" in res.reason[2]
    assert "input torque 10000 N*m outside [-700, 700]" in res.reason[3]
    assert "oil temperature -300 degC" in res.reason[4]
    bad = [1, 2, 3, 4]
    assert np.isnan(res.total_loss[bad]).all() and np.isnan(res.efficiency[bad]).all()
    assert not res.valid[bad].any() and res.valid[[0, 5]].all()
    assert res.input_speed[1] == w[1] and res.oil_temperature_c[4] == -300.0  # inputs kept
    for i in (0, 5):  # each valid point as if solved alone (an independent call)
        alone = model.solve(3, w[i], t[i], oil_temperature_c=c[i])
        assert res.total_loss[i] == pytest.approx(alone.total_loss[0], rel=1e-12)
        assert res.input_power[i] - res.output_power[i] == pytest.approx(res.total_loss[i])


def test_all_points_bad_gives_a_full_nan_result(model):
    res = model.solve(2, np.array([-5.0, np.inf]), np.array([100.0, 100.0]))
    assert len(res) == 2 and res.status.tolist() == [6, 6]
    assert np.isnan(res.total_loss).all() and res.gear == 2
    assert len(res.stages) == 4 and np.isnan(res.stages[0].bearings_w).all()
    empty = model.solve(2, np.array([]), np.array([]))
    assert len(empty) == 0 and empty.total_loss.shape == (0,) and empty.status.shape == (0,)


def test_scalar_bad_points_raise_operating_point_error(model):
    for kw, fragment in ((dict(input_speed=1e6 * RPM, input_torque=150.0), "input speed"),
                         (dict(input_speed=-1.0, input_torque=150.0), "input speed -1 rad/s"),
                         (dict(input_speed=200.0, input_torque=-800.0), "input torque -800"),
                         (dict(input_speed=200.0, output_torque=5000.0),
                          "output torque 5000 N*m in gear 2"),
                         (dict(input_speed=200.0, input_torque=100.0,
                               oil_temperature_c=363.15), "a Kelvin value?")):
        with pytest.raises(OperatingPointError, match=re.escape(fragment)):
            model.solve(2, **kw)
    with pytest.raises(OperatingPointError, match="unknown gear 9") as e:
        model.solve(9, 200.0, 100.0)
    assert e.value.status == Status.UNKNOWN_GEAR
    with pytest.raises(OperatingPointError, match="neutral"):
        model.solve(0, 200.0, 100.0)


def test_near_zero_torque_efficiency_is_nan_not_minus_3e10(model):
    res = model.solve(2, 2250 * RPM, 1e-9)
    assert res.status[0] == Status.OK and res.total_loss[0] > 10.0   # spin losses remain
    assert math.isnan(res.efficiency[0])
    assert res.efficiency_reason[0] == "input power below min_power_for_efficiency"
    # 0.1 N·m: 24 W in, about 70 W lost (spin losses) -> the loss exceeds the transmitted power
    small = model.solve(2, 2250 * RPM, 0.1)
    assert small.total_loss[0] > small.input_power[0] and math.isnan(small.efficiency[0])
    assert small.efficiency_reason[0] == "loss exceeds the transmitted power"


def test_coast_efficiency_is_input_over_output_power(model):
    res = model.solve(2, 2250 * RPM, -150.0)
    pin, pout, loss = res.input_power[0], res.output_power[0], res.total_loss[0]
    assert pin < 0 and pout < 0 and loss > 0
    assert pin - pout == pytest.approx(loss)                        # energy balance
    assert res.efficiency[0] == pytest.approx(pin / pout) and 0 < res.efficiency[0] < 1


def test_sample_series_gives_each_sample_its_verdict(model):
    gears = np.array([2, 2, 0, 9, 3, 2])
    w = np.array([200.0, 1e300, 200.0, 200.0, 200.0, 200.0])   # 1e300 rad/s: no longer "valid"
    t = np.array([100.0, 100.0, 100.0, 100.0, 100.0, 100.0])
    c = np.array([90.0, 90.0, 90.0, 90.0, 90.0, 500.0])
    sol = model.solve_samples(gears, w, t, c, shifting=[False, False, False, False, True, False])
    assert sol.status.tolist() == [0, 6, 2, 7, 3, 6]
    assert sol.valid.tolist() == [True, False, False, False, False, False]
    loss = sol.scatter(lambda r: r.total_loss)
    assert loss[0] == pytest.approx(model.solve(2, 200.0, 100.0).total_loss[0])
    assert np.isnan(loss[1:]).all()


def test_loss_map_cells_outside_the_limits_are_nan(model):
    lm = model.loss_map(2, np.array([1000.0, 9000.0]) * RPM, np.array([100.0, 800.0]))
    assert lm.status.tolist() == [[0, 6], [6, 6]]
    assert np.isnan(lm.total_loss[[0, 1, 1], [1, 0, 1]]).all()
    assert lm.total_loss[0, 0] == pytest.approx(model.solve(2, 1000 * RPM, 100.0).total_loss[0])


def test_array_nonconvergence_is_flagged_per_point_not_raised():
    class Runaway(LossModel):  # a loss growing with the input torque: no fixed point
        def mesh_loss(self, mesh, s):
            n = np.size(s.tangential_force)
            return MeshLoss(np.abs(s.tangential_force) * np.abs(s.omega_a) * 0.02 * 300,
                            np.zeros(n), np.full(n, np.nan), np.full(n, np.nan))

    m = TransmissionModel(None, Runaway(), max_iterations=5)
    res = m.solve(2, np.array([200.0, 1e6]), np.array([150.0, 150.0]))
    assert res.status.tolist() == [Status.NOT_CONVERGED, Status.INVALID_INPUT]


# ------------------------------------------------------------------ files and parameters
def test_limits_table_is_parsed_with_clear_errors(tmp_path):
    assert load_transmission().limits.max_input_torque == 700.0
    for bad, msg in (('max_input_torque_nm = -5.0', "'max_input_torque_nm' must be a positive"),
                     ('max_input_speed_rpm = "fast"', "'max_input_speed_rpm' has the wrong type"),
                     ('max_speed = 1.0', r"\[limits\]: unknown field\(s\) \['max_speed'\]")):
        text = BUNDLED.replace("max_input_speed_rpm = 7500.0", bad) if "speed" in bad else \
            BUNDLED.replace("max_input_torque_nm = 700.0", bad)
        p = tmp_path / "lim.toml"
        p.write_text(text)
        with pytest.raises(TransmissionError, match=f"{p}: .*{msg}"):
            load_transmission(p)
    p.write_text(BUNDLED.replace("max_input_torque_nm = 700.0", "max_input_torque_nm = 400.0"))
    m = TransmissionModel(load_transmission(p))
    assert m.limits.max_input_torque == 400.0
    with pytest.raises(OperatingPointError, match="outside \\[-400, 400\\]"):
        m.solve(2, 200.0, 450.0)


def test_roughness_plausibility_in_files_and_overrides(tmp_path):
    zf = load_transmission()
    with pytest.raises(TransmissionError, match=r"roughness for sun 1e\+06 um outside"):
        zf.with_roughness(sun=1.0)            # 1 m: a unit mistake
    zf.with_roughness(sun=8e-6, rq_range=(1e-8, 1e-5))   # the range is a parameter
    p = tmp_path / "rough.toml"
    p.write_text(BUNDLED.replace("roughness_rq_um = 0.1 }", "roughness_rq_um = 100.0 }", 1))
    with pytest.raises(TransmissionError, match=r"RS1\).bearing: roughness_rq_um 100 outside"):
        load_transmission(p)


def test_loader_names_the_file_for_encoding_nesting_and_kind(tmp_path):
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'name = "f\xfcr"\n')
    with pytest.raises(TransmissionError, match=f"{latin}: not UTF-8 text \\(byte 0xfc"):
        load_transmission(latin)
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "{a=" * 3000 + "1" + "}" * 3000 + "\n")
    with pytest.raises(TransmissionError, match=f"{deep}: not valid TOML: .*nested too deeply"):
        load_transmission(deep)
    with pytest.raises(TransmissionError, match=f"{tmp_path}: not a regular file"):
        load_transmission(tmp_path)
