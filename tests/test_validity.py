"""The validity contract (gearloss_core.gearbox.validity): limits, sample verdicts, efficiency rule."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from gearloss_core.gearbox.lubricant import Lubricant
from gearloss_core.gearbox.transmission import load_transmission
from gearloss_core.gearbox.validity import (RPM, OperatingLimits, OperatingPointError, Status, Timeouts,
                                    check_point, check_samples, efficiency)

KNOWN = (-1, 1, 2, 3, 4, 5, 6, 7, 8)


def test_status_codes_equal_the_message_constants():
    """Status values are the GearTrainLoss.STATUS_* numbers of the message definition file."""
    text = (Path(__file__).parents[1] / "msg_defs" / "msg" / "GearTrainLoss.msg").read_text()
    consts = {m[1]: int(m[2]) for m in re.finditer(r"uint8\s+STATUS_(\w+)\s*=\s*(\d+)", text)}
    assert consts, "no STATUS_ constants found in GearTrainLoss.msg"
    assert {s.name: s.value for s in Status} == consts


def test_limits_come_from_the_file_and_the_lubricant():
    trans = load_transmission()
    lim = OperatingLimits.for_transmission(trans, Lubricant(min_temperature_c=-20.0,
                                                            max_temperature_c=120.0))
    assert lim.max_input_torque == 700.0                     # [limits] of zf8hp70.toml
    assert lim.max_input_speed == pytest.approx(7500.0 * math.pi / 30.0)
    assert (lim.min_oil_temperature_c, lim.max_oil_temperature_c) == (-20.0, 120.0)


def test_verdicts_in_the_nodes_order_with_reasons():
    lim = OperatingLimits()
    cases = [  # gear, speed, torque, temp, shifting -> status, reason fragment
        (2, 200.0, 150.0, 90.0, False, Status.OK, "ok"),
        (2, np.nan, 150.0, 90.0, False, Status.INVALID_INPUT, "not finite"),
        (0, 1e300, 150.0, 90.0, False, Status.INVALID_INPUT, "input speed 1e+300 rad/s"),
        (2, -1.0, 150.0, 90.0, False, Status.INVALID_INPUT, "outside [0, 785.398] rad/s ([0, 7500] rpm)"),
        (2, 200.0, -701.0, 90.0, False, Status.INVALID_INPUT, "input torque -701 N*m outside"),
        (2, 200.0, -700.0, 90.0, False, Status.OK, "ok"),           # coast at the limit: valid
        (0, 200.0, 150.0, np.nan, False, Status.NEUTRAL, "neutral"),
        (3, 200.0, 150.0, 90.0, True, Status.SHIFT_IN_PROGRESS, "shift"),
        (9, 200.0, 150.0, 90.0, False, Status.UNKNOWN_GEAR, "unknown gear 9"),
        (2, 200.0, 150.0, np.inf, False, Status.INVALID_INPUT, "oil temperature not finite"),
        (2, 200.0, 150.0, -300.0, False, Status.INVALID_INPUT, "oil temperature -300 degC"),
        (2, 200.0, 150.0, 363.15, False, Status.INVALID_INPUT, "a Kelvin value? 363.15 K = 90"),
    ]
    g, w, t, temp, sh, codes, texts = (list(c) for c in zip(*cases))
    v = check_samples(lim, g, w, t, temp, KNOWN, sh)
    assert v.status.dtype == np.uint8
    assert v.status.tolist() == [int(c) for c in codes]
    assert v.valid.tolist() == [c == Status.OK for c in codes]
    for got, want in zip(v.reason, texts):
        assert want in got
    # one sample alone gets the same verdict as inside the batch
    for i in range(len(cases)):
        one = check_samples(lim, g[i], w[i], t[i], temp[i], KNOWN, sh[i])
        assert (one.status[0], one.reason[0]) == (v.status[i], v.reason[i])


def test_staleness_and_default_temperature():
    lim, to = OperatingLimits(), Timeouts()
    assert (to.gear_timeout_s, to.oil_temperature_timeout_s) == (0.5, 5.0)  # node defaults
    n = 4
    kw = dict(gear_age_s=[0.1, np.nan, 0.6, -0.7], oil_temperature_age_s=[0.0, 0.0, 0.0, 0.0])
    v = check_samples(lim, [2] * n, [200.0] * n, [100.0] * n, [90.0] * n, KNOWN, **kw)
    assert v.status.tolist() == [0, 4, 4, 4]
    assert v.reason[1] == "no gear received"
    assert v.reason[2] == "stale gear (age 0.6 s > 0.5 s)"
    assert "ahead of the node clock" in v.reason[3]
    ages = [0.0, 6.0, np.nan]
    v = check_samples(lim, [2] * 3, [200.0] * 3, [100.0] * 3, [90.0, 95.0, np.nan], KNOWN,
                      oil_temperature_age_s=ages)
    assert v.status.tolist() == [0, 5, 5]
    v = check_samples(lim, [2] * 3, [200.0] * 3, [100.0] * 3, [90.0, 95.0, np.nan], KNOWN,
                      oil_temperature_age_s=ages, default_oil_temperature_c=80.0)
    assert v.status.tolist() == [0, 1, 1] and v.valid.all()
    assert v.oil_temperature_c.tolist() == [90.0, 80.0, 80.0]
    assert v.reason[1].startswith("ok: default oil temperature 80 degC (stale oil_temperature")


def _reference_status(lim, to, gear, w, t, temp, shift, gear_age, temp_age, default_temp):
    """One sample's status by the rules in the documented order, written on Python floats (an
    independent statement of the contract: the first failing check decides)."""
    if not (math.isfinite(w) and math.isfinite(t)):
        return Status.INVALID_INPUT, temp
    if not lim.min_input_speed <= w <= lim.max_input_speed:
        return Status.INVALID_INPUT, temp
    if not abs(t) <= lim.max_input_torque:
        return Status.INVALID_INPUT, temp
    if math.isnan(gear_age) or abs(gear_age) > to.gear_timeout_s:
        return Status.NO_GEAR, temp
    if gear == 0:
        return Status.NEUTRAL, temp
    if shift:
        return Status.SHIFT_IN_PROGRESS, temp
    if gear not in KNOWN:
        return Status.UNKNOWN_GEAR, temp
    code = Status.OK
    if math.isnan(temp_age) or abs(temp_age) > to.oil_temperature_timeout_s:
        if default_temp is None:
            return Status.NO_OIL_TEMPERATURE, temp
        code, temp = Status.OK_DEFAULT_OIL_TEMPERATURE, default_temp
    if not math.isfinite(temp):
        return Status.INVALID_INPUT, temp
    if not lim.min_oil_temperature_c <= temp <= lim.max_oil_temperature_c:
        return Status.INVALID_INPUT, temp
    return code, temp


@pytest.mark.parametrize("n", [1, 5, 300, 3000])   # the short, medium and long series paths
@pytest.mark.parametrize("default_temp", [None, 80.0])
def test_verdicts_equal_the_rules_sample_by_sample(n, default_temp):
    """check_samples on random batches with every kind of bad input mixed in equals the rules
    applied to each sample alone: status, validity, the oil temperature used (the default
    where it replaced a missing one, else the measured one) and the "ok" reason."""
    lim, to = OperatingLimits(), Timeouts()
    rng = np.random.default_rng(20261225 + n)
    def mixed(good, bad):
        out = good.copy()
        pick = rng.random(n) < 0.15
        out[pick] = rng.choice(bad, pick.sum())
        return out
    special = [np.nan, np.inf, -np.inf]
    w = mixed(rng.uniform(0.0, lim.max_input_speed, n),
              special + [-1.0, lim.max_input_speed, lim.max_input_speed * 1.01, 0.0])
    t = mixed(rng.uniform(-600.0, 600.0, n), special + [-700.0, 700.0, 700.5, -800.0, 0.0])
    temp = mixed(rng.uniform(-10.0, 130.0, n), special + [lim.max_oil_temperature_c,
                                                          lim.min_oil_temperature_c - 0.1, 363.15])
    gears = mixed(rng.choice(np.array(KNOWN), n), np.array([0, 9, -2, 42]))
    shift = rng.random(n) < 0.05
    ga = mixed(rng.uniform(-0.2, 0.4, n), [np.nan, 0.5, 0.50001, -0.7, np.inf])
    ta = mixed(rng.uniform(0.0, 4.0, n), [np.nan, 5.0, 5.1, -6.0])
    v = check_samples(lim, gears, w, t, temp, KNOWN, shift, gear_age_s=ga,
                      oil_temperature_age_s=ta, timeouts=to,
                      default_oil_temperature_c=default_temp)
    want = [_reference_status(lim, to, int(gears[i]), float(w[i]), float(t[i]), float(temp[i]),
                              bool(shift[i]), float(ga[i]), float(ta[i]), default_temp)
            for i in range(n)]
    assert v.status.tolist() == [int(c) for c, _ in want]
    assert v.valid.tolist() == [c in (Status.OK, Status.OK_DEFAULT_OIL_TEMPERATURE)
                                for c, _ in want]
    np.testing.assert_array_equal(v.oil_temperature_c, [x for _, x in want])
    assert all(r == "ok" for r, ok in zip(v.reason, v.status == Status.OK) if ok)
    assert all(r != "ok" for r, ok in zip(v.reason, v.status != Status.OK) if ok)
    if n >= 300:   # the mix reached every status of the check (not the solver's two, and only
        # one of "no oil temperature" / "default oil temperature", by default_temp)
        assert set(v.status.tolist()) >= {s.value for s in Status} - {Status.NOT_CONVERGED,
                                                                      Status.ERROR} - (
            {Status.NO_OIL_TEMPERATURE} if default_temp is not None else
            {Status.OK_DEFAULT_OIL_TEMPERATURE})


def test_check_point_raises_the_documented_exception():
    lim = OperatingLimits()
    check_point(lim, 2, 200.0, 150.0, 90.0, KNOWN)  # valid: returns
    with pytest.raises(OperatingPointError) as e:
        check_point(lim, 2, 1e6 * RPM, 150.0, 90.0, KNOWN)
    assert isinstance(e.value, ValueError)
    assert e.value.quantity == "input speed" and e.value.value == pytest.approx(1e6 * RPM)
    assert "785.398" in e.value.limit and e.value.status == Status.INVALID_INPUT
    with pytest.raises(OperatingPointError, match="neutral") as e:
        check_point(lim, 0, 200.0, 150.0, 90.0, KNOWN)
    assert e.value.status == Status.NEUTRAL
    with pytest.raises(OperatingPointError, match="must be a number"):
        check_point(lim, 2, "fast", 150.0, 90.0, KNOWN)


def test_efficiency_rule():
    pin = np.array([10_000.0, -10_000.0, 2.4e-7, 50.0, -0.5, 0.0, np.inf, 100.0])
    loss = np.array([300.0, 300.0, 40.0, 80.0, 30.0, 10.0, 1.0, 0.0])
    # P_out = P_in - loss (energy balance); coast: loss adds to the power the output supplies
    pout = pin - loss
    eff, why = efficiency(pin, pout, with_reason=True)
    assert eff[0] == pytest.approx(1 - 300 / 10_000)            # drive: P_out/P_in
    assert eff[1] == pytest.approx(10_000 / 10_300)             # coast: P_in/P_out
    assert np.isnan(eff[2]) and "below" in why[2]               # |P_in| < 1 W (the -3e10 % case)
    assert np.isnan(eff[3]) and "exceeds" in why[3]             # loss 80 W > 50 W transmitted
    assert np.isnan(eff[4]) and np.isnan(eff[5]) and np.isnan(eff[6])
    assert eff[7] == 1.0 and why[7] == ""
    defined = np.isfinite(eff)
    assert ((eff[defined] >= 0) & (eff[defined] <= 1)).all()
    # the threshold is a parameter
    assert efficiency(50.0, 49.0, OperatingLimits(min_power_for_efficiency=100.0)) != \
        efficiency(50.0, 49.0)


def test_limits_refuse_nonsense():
    with pytest.raises(ValueError, match="min_oil_temperature_c"):
        OperatingLimits(min_oil_temperature_c=200.0)
    with pytest.raises(ValueError, match="finite"):
        OperatingLimits(max_input_speed=np.inf)
    with pytest.raises(ValueError, match="positive"):
        Timeouts(gear_timeout_s=0.0)


def test_lubricant_domain_is_configurable_and_refused_outside():
    lub = Lubricant()
    assert (lub.min_temperature_c, lub.max_temperature_c) == (-40.0, 150.0)
    with pytest.raises(ValueError, match=r"oil temperature 151 degC outside .*\[-40, 150\]"):
        lub.properties(np.array([90.0, 151.0]))
    assert np.isnan(lub.properties(np.array([np.nan])).dynamic_viscosity[0])
    Lubricant(max_temperature_c=180.0).properties(170.0)       # widened domain: computed
    # ASTM D341's 0.7 form holds above about 2 cSt: the paper ATF reaches it near 190 degC
    with pytest.raises(ValueError, match="2 cSt"):
        Lubricant(max_temperature_c=220.0)
