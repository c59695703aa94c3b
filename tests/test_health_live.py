"""Health residual live vs offline: the node fed by the replayer publishes, per shaft sample, the
same health residual and level as `gearloss analyze` of the same slice (both run
gearloss_core.analysis.health.HealthDetector); on the degraded bag both trip, on its healthy twin neither.

Slices: cycle time 60-72 s of bags/highway_degraded (RS2 +200 % from 60 s; offline the detector
reaches WARN at 68.0 s) and of bags/highway; replayed at rate 0.25 (the node answers every sample,
checked), real DDS between processes on the session's isolated domain."""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import pytest

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    kill_quietly,
    rclpy_node,
    ros_env,
    spin_until,
    start_node,
    start_python,
    stop_process,
)

REPO = Path(__file__).resolve().parents[1]
START, DURATION = 60.0, 12.0
RATE = float(os.environ.get("GEARLOSS_HEALTH_RATE", "0.25"))


def _offline(tmp_path, bag):
    from gearloss_core.chain import TransmissionModel
    from gearloss_ros.analyze import analyze

    out = tmp_path / f"off_{bag}"
    sm = analyze(REPO / "bags" / bag, out, model=TransmissionModel(), sync="receive",
                 start_s=START, duration_s=DURATION, plot=False, write_csv=True)
    with open(out / "losses.csv") as fh:
        rows = {int(r["stamp_ns"]): r for r in csv.DictReader(fh)}
    return sm["health"], rows


@pytest.mark.parametrize("bag, tripped", [("highway_degraded", True), ("highway", False)])
def test_live_health_equals_offline(rclpy_node, ros_env, tmp_path, bag, tripped):
    from gearloss_msgs.msg import HealthResidual
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node = rclpy_node
    live = []
    node.create_subscription(HealthResidual, "health_residual", live.append,
                             QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    verdict, offline = _offline(tmp_path, bag)
    assert (verdict["verdict"] != "OK") == tripped, verdict
    with_output = {st for st, r in offline.items() if r["total_loss"] != ""}
    # the offline side is TransmissionModel() (exact): so is the node
    mon = start_node("gearloss_ros.monitor_node",
                     ros_args=["-p", "use_sim_time:=true", "-p", "evaluator:=exact"], env=ros_env)
    rep = None
    try:
        assert spin_until(node, lambda: node.count_publishers("health_residual") >= 1, 30.0), \
            f"node did not come up:\n{mon.output()}"
        spin_until(node, lambda: False, 1.0)
        rep = start_python(["-m", "gearloss_ros.replay", str(REPO / "bags" / bag), "--start",
                            str(START), "--duration", str(DURATION), "--rate", str(RATE),
                            "--wait-for", "input_shaft", "--wait-for", "gear",
                            "--wait-for", "oil_temperature", "--wait-for", "clock"], env=ros_env)
        spin_until(node, lambda: len(live) >= len(with_output), DURATION / RATE + 40.0)
        spin_until(node, lambda: rep.poll() is not None, 15.0)
        spin_until(node, lambda: False, 1.0)
        rep_out = rep.output()
        assert rep.wait(timeout=10) == 0, rep_out
        stop_process(mon, timeout=15.0)
    finally:
        if rep is not None:
            kill_quietly(rep)
        kill_quietly(mon)
    got = {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec: m for m in live}
    # The node publishes a residual for every sample it computed. A gear/temperature message
    # published in the same instant as a shaft sample can reach the node before or after it
    # (tests/test_replay_vs_analyze.py): such a sample may be computed offline and not live. At
    # most 1 % may differ (not computed live, or computed with the other gear/temperature); up to
    # the first such sample the detector states are identical, and the verdict must be.
    assert not set(got) - with_output
    missing = with_output - set(got)
    assert len(missing) <= 0.01 * len(with_output), sorted(missing)
    def same_residual(m, r):
        if r["loss_residual_w"] == "":
            return math.isnan(m.residual)
        return math.isclose(m.residual, float(r["loss_residual_w"]), rel_tol=1e-6, abs_tol=1e-6)

    raced = {st for st in got if not same_residual(got[st], offline[st])}
    assert len(missing) + len(raced) <= 0.01 * len(with_output), (sorted(missing), sorted(raced))
    diverged = min(missing | raced) if missing | raced else math.inf
    first_live = None
    for st in sorted(set(got)):
        m, r = got[st], offline[st]
        if st < diverged:  # identical inputs so far: identical detector state
            assert m.level == int(float(r["health_level"])), st
            assert m.cusum_high == pytest.approx(float(r["health_cusum_high"]), rel=1e-6,
                                                 abs=1e-9)
        if first_live is None and m.level >= 1:
            first_live = st
    levels = {"OK": 0, "WARN": 1, "ERROR": 2}
    assert max(m.level for m in got.values()) == levels[verdict["verdict"]]
    if tripped:  # the same sample raises WARN live and offline (if none was missed before)
        first_off = min(st for st, r in offline.items() if r["health_level"] not in ("", "0"))
        if first_off < diverged:
            assert first_live == first_off
