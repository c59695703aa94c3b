"""Health residual: the core detector against closed forms, and its verdicts on the bundled
healthy and degraded bags (offline analyzer)."""

import math
from pathlib import Path

import numpy as np
import pytest

from gearloss_core.analysis import health

BAGS = Path(__file__).resolve().parents[1] / "bags"
# the bundled degraded bag: bags/make_bags.py DEGRADED (stage RS2 +200 % from 60 s)
CHANGE_S = 60.0
MAX_WARN_DELAY_S = 15.0  #: stated: WARN within 15 s of the change
MAX_ERROR_DELAY_S = 40.0  #: stated: ERROR within 40 s


def test_sigma_is_the_hand_propagation():
    p = health.HealthParams(torque_uncertainty_pct=1.0, torque_floor_nm=0.5,
                            speed_uncertainty_pct=0.2, model_uncertainty_pct=5.0)
    w_in, t_in, w_out, t_out, pm = 200.0, 100.0, 100.0, 195.0, 500.0
    s_in, s_out = 0.01 * 100 + 0.5, 0.01 * 195 + 0.5
    hand = math.sqrt((200 * s_in) ** 2 + (100 * s_out) ** 2 + (0.002 * 20000) ** 2
                     + (0.002 * 19500) ** 2 + (0.05 * 500) ** 2)
    assert health.residual_sigma(p, w_in, t_in, w_out, t_out, pm) == pytest.approx(hand)


def _series(z):
    """Inputs whose standardised residual is exactly z: output torque chosen so that
    P_in - P_out - P_model = z * sigma (sigma evaluated at the same point, fixed here by a
    zero-uncertainty sensor and the model term alone)."""
    n = z.size
    p = health.HealthParams(torque_uncertainty_pct=0.0, torque_floor_nm=0.0,
                            speed_uncertainty_pct=0.0, model_uncertainty_pct=10.0)
    w_in, t_in, w_out = np.full(n, 200.0), np.full(n, 100.0), np.full(n, 100.0)
    pm = np.full(n, 400.0)  # sigma = 40 W
    t_out = (w_in * t_in - pm - z * 40.0) / w_out
    return p, (np.arange(n) * 0.01, w_in, t_in, w_out, t_out, pm)


def test_constant_shift_trips_after_the_closed_form_count():
    """S+ grows by (delta - k) per sample: WARN at sample ceil(h / (delta - k)) (1-based)."""
    delta = 0.6
    p, args = _series(np.full(2000, delta))
    hs = health.detect(*args, params=p)
    k, h = p.allowance, p.warn_threshold
    n_warn = math.ceil(h / (delta - k) - 1e-9)
    first = int(np.flatnonzero(hs.level >= health.WARN)[0]) + 1
    assert first == n_warn
    n_err = math.ceil(p.error_threshold / (delta - k) - 1e-9)
    assert int(np.flatnonzero(hs.level >= health.ERROR)[0]) + 1 == n_err
    assert hs.since_s[-1] == pytest.approx(args[0][n_err - 1])
    # a loss below the model trips the lower side the same way
    p2, args2 = _series(np.full(2000, -delta))
    hs2 = health.detect(*args2, params=p2)
    assert int(np.flatnonzero(hs2.level >= health.WARN)[0]) + 1 == n_warn
    assert np.all(hs2.cusum_high == 0)


def test_no_alarm_on_noise_at_the_stated_uncertainty():
    z = np.random.default_rng(3).standard_normal(200_000)  # 33 min at 100 Hz
    p, args = _series(z)
    hs = health.detect(*args, params=p)
    assert hs.alarms() == 0
    assert np.abs(hs.relative_residual[-1]) < 0.05


def test_samples_without_model_or_speed_hold_the_state():
    p, args = _series(np.full(100, 1.0))
    t, w_in, t_in, w_out, t_out, pm = (a.copy() for a in args)
    pm[50:] = np.nan
    w_out[40:50] = 0.0  # below the speed pick-up's threshold
    hs = health.detect(t, w_in, t_in, w_out, t_out, pm, params=p)
    assert np.all(hs.cusum_high[39:] == hs.cusum_high[39])
    assert np.isnan(hs.residual[45]) and np.isnan(hs.residual[60])


def test_incremental_equals_batch():
    z = np.random.default_rng(4).standard_normal(500) + 0.4
    p, args = _series(z)
    batch = health.detect(*args, params=p)
    det = health.HealthDetector(p)
    lv = [int(det.update(*(a[i] for a in args)).level[0]) for i in range(z.size)]
    assert lv == list(batch.level)
    assert det.s_high == pytest.approx(batch.cusum_high[-1])


def _plain_loop(p, t, w_in, t_in, w_out, t_out, pm):
    """The module notes' recursions written out one sample at a time (the reference for the
    detector's batch path): CUSUM S+/S-, the EWMA ratio, the level and when it was entered."""
    sig = health.residual_sigma(p, w_in, t_in, w_out, t_out, pm)
    res = w_in * t_in - w_out * t_out - pm
    n = t.size
    hi, lo, rel, since = (np.full(n, np.nan) for _ in range(4))
    level = np.zeros(n, np.uint8)
    s_hi = s_lo = er = em = 0.0
    lev, since_t, last_t, first = health.OK, math.nan, None, True
    r_rel = math.nan
    for i in range(n):
        slow = abs(w_in[i]) < p.min_speed or abs(w_out[i]) < p.min_speed
        r, s = float(res[i]), float(sig[i])
        if not slow and math.isfinite(r) and math.isfinite(s) and s > 0:
            z = r / s
            s_hi = max(0.0, s_hi + z - p.allowance)
            s_lo = max(0.0, s_lo - z - p.allowance)
            dt = 0.0 if last_t is None else max(float(t[i]) - last_t, 0.0)
            last_t = float(t[i])
            d = math.exp(-dt / p.smoothing_time_s)
            er, em = (r, abs(float(pm[i]))) if first else (d * er + (1 - d) * r,
                                                           d * em + (1 - d) * abs(float(pm[i])))
            first = False
            r_rel = er / em if em > 0 else math.nan
            m = max(s_hi, s_lo)
            new = (health.ERROR if m >= p.error_threshold else
                   health.WARN if m >= p.warn_threshold else health.OK)
            if new != lev or math.isnan(since_t):
                lev, since_t = new, float(t[i])
        hi[i], lo[i], rel[i], since[i], level[i] = s_hi, s_lo, r_rel, since_t, lev
    return hi, lo, rel, since, level


def test_batch_equals_a_plain_per_sample_loop():
    """The detector's batch path (numpy around the recursions) gives the same bits as the
    recursions written out sample by sample, with unusable samples (no model loss, slow) and
    alarms in the series; in one call and in uneven pieces (the node's incremental calls)."""
    rng = np.random.default_rng(5)
    n = 6000
    p, args = _series(rng.standard_normal(n) + np.where(np.arange(n) > 3000, 0.8, 0.0))
    t, w_in, t_in, w_out, t_out, pm = (a.copy() for a in args)
    pm[rng.random(n) < 0.2] = np.nan
    w_out[rng.random(n) < 0.05] = 0.0
    t = t + rng.uniform(0, 0.004, n)   # uneven sample times
    want = _plain_loop(p, t, w_in, t_in, w_out, t_out, pm)
    assert want[4].max() == health.ERROR     # the series trips
    one = health.detect(t, w_in, t_in, w_out, t_out, pm, params=p)
    det = health.HealthDetector(p)
    cuts = [0, 1, 1, 7, 500, 501, 2999, 4000, n]
    parts = [det.update(*(a[i:j] for a in (t, w_in, t_in, w_out, t_out, pm)))
             for i, j in zip(cuts[:-1], cuts[1:])]
    for got in (one, parts):
        if isinstance(got, list):
            got = health.HealthSeries(*(np.concatenate([getattr(q, f) for q in got]) for f in (
                "measured_loss", "residual", "sigma", "relative_residual", "cusum_high",
                "cusum_low", "level", "since_s")))
        for mine, ref in zip((got.cusum_high, got.cusum_low, got.relative_residual,
                              got.since_s, got.level), want):
            assert mine.dtype == ref.dtype
            np.testing.assert_array_equal(mine, ref)


@pytest.mark.parametrize("kw", [dict(warn_threshold=5, error_threshold=3),
                                dict(torque_uncertainty_pct=-1), dict(smoothing_time_s=0)])
def test_bad_parameters(kw):
    with pytest.raises(ValueError):
        health.HealthParams(**kw)


# ------------------------------------------------------------------ bundled bags (offline)
@pytest.fixture(scope="module")
def verdicts(tmp_path_factory):
    from gearloss_core.chain import TransmissionModel
    from gearloss_ros.analyze import analyze
    model = TransmissionModel()
    out = {}
    for name in ("urban", "highway", "wltc3b_xhigh_excerpt", "highway_degraded"):
        sm = analyze(BAGS / name, tmp_path_factory.mktemp(name) / "out", model=model,
                     plot=False)
        out[name] = sm["health"]
    return out


@pytest.mark.parametrize("name", ["urban", "highway", "wltc3b_xhigh_excerpt"])
def test_healthy_bags_never_alarm(verdicts, name):
    h = verdicts[name]
    assert h["verdict"] == "OK" and h["alarms"] == 0 and h["first_warn_s"] is None
    assert h["samples_used"] > 5000
    assert h["max_cusum_high"] < 0.5 * h["parameters"]["warn_threshold"]


def test_degraded_bag_trips_within_the_stated_time(verdicts):
    h = verdicts["highway_degraded"]
    assert h["verdict"] == "ERROR"
    # bag time 0 = cycle time 0 (the highway window starts at 0)
    assert CHANGE_S < h["first_warn_s"] <= CHANGE_S + MAX_WARN_DELAY_S
    assert CHANGE_S < h["first_error_s"] <= CHANGE_S + MAX_ERROR_DELAY_S
    # excess loss: the smoothed relative residual is positive, and the healthy twin's is not
    assert h["mean_residual_w"] > 3 * abs(verdicts["highway"]["mean_residual_w"])
