"""``gearloss analyze`` with other topic names and types (--topic, --type, --joint-name): the same
adapters as the node, one dispatch by role. Synthetic bags with known inputs; the losses must
equal the core's for those inputs."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rosbags  # noqa: F401,E402  (extra installed by make setup: missing is a failure)

EPOCH = 1_767_225_600_000_000_000   # 2026-01-01, ns
N = 60


def _write_bag(path: Path, topics: dict[str, str], rows) -> None:
    """rows: (topic, time ns, rosbags message) in time order."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from gearloss_ros import bagio

    ts = bagio.typestore()
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    with w:
        conns = {t: w.add_connection(t, mt, typestore=ts) for t, mt in topics.items()}
        for topic, t, msg in rows:
            w.write(conns[topic], t, ts.serialize_cdr(msg, topics[topic]))


def _types():
    from gearloss_ros import bagio

    return bagio.typestore().types


def _header(t_ns):
    T = _types()
    sec, nsec = divmod(t_ns, 10**9)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                    frame_id="")


def _speeds_torques():
    k = np.arange(N)
    return 150.0 + 2.0 * k, 60.0 + 1.5 * k   # rad/s, N*m


def _analyze(bag, out, *options):
    # the exact evaluator: the losses are compared with the exact solver to 1e-7 below
    proc = subprocess.run([sys.executable, "-m", "gearloss_core.cli", "analyze", str(bag),
                           "--out", str(out), "--no-plot", "--quiet", "--evaluator", "exact",
                           "--csv", *options],
                          capture_output=True, text=True, timeout=600)
    return proc


def _rows(out):
    with open(out / "losses.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _check_against_core(rows, gear, oil):
    from gearloss_core.chain import TransmissionModel

    valid = [r for r in rows if r["valid"] in ("1", "True", "true")]
    assert len(valid) >= N - 2, [r["status"] for r in rows if r not in valid][:3]
    w = np.array([float(r["input_speed_rad_s"]) for r in valid])
    t = np.array([float(r["input_torque_nm"]) for r in valid])
    res = TransmissionModel(None).solve(gear, w, t, oil_temperature_c=oil)
    # the CSV carries 6 decimals
    np.testing.assert_allclose([float(r["total_loss"]) for r in valid], res.total_loss,
                               rtol=1e-7, atol=1e-6)
    speeds, torques = _speeds_torques()
    assert set(np.round(w, 9)) <= set(np.round(speeds, 9))
    assert set(np.round(t, 9)) <= set(np.round(torques, 9))


def test_other_names_int8_gear_float64_oil(tmp_path):
    T = _types()
    topics = {"/rig/turbine": "sensor_msgs/msg/JointState", "/tcu/gear": "std_msgs/msg/Int8",
              "/tcu/sump": "std_msgs/msg/Float64"}
    rows = [("/tcu/gear", EPOCH, T["std_msgs/msg/Int8"](data=3)),
            ("/tcu/sump", EPOCH, T["std_msgs/msg/Float64"](data=80.0))]
    speeds, torques = _speeds_torques()
    for k in range(N):
        t = EPOCH + (k + 1) * 10_000_000
        if k % 10 == 0:
            rows.append(("/tcu/gear", t - 1000, T["std_msgs/msg/Int8"](data=3)))
        rows.append(("/rig/turbine", t, T["sensor_msgs/msg/JointState"](
            header=_header(t), name=["pump", "turbine"], position=np.zeros(0),
            velocity=np.array([1.0, speeds[k]]), effort=np.array([2.0, torques[k]]))))
    bag = tmp_path / "rig"
    _write_bag(bag, topics, rows)
    out = tmp_path / "out"
    proc = _analyze(bag, out, "--topic", "input_shaft=/rig/turbine", "--joint-name", "turbine",
                    "--topic", "gear=/tcu/gear", "--type", "gear=std_msgs/msg/Int8",
                    "--topic", "oil_temperature=/tcu/sump",
                    "--type", "oil_temperature=std_msgs/msg/Float64")
    assert proc.returncode == 0, proc.stderr
    _check_against_core(_rows(out), 3, 80.0)


def test_float64_speed_and_torque(tmp_path):
    T = _types()
    topics = {"/speed": "std_msgs/msg/Float64", "/torque": "std_msgs/msg/Float64",
              "/gear": "gearloss_msgs/msg/GearState", "/oil_temperature": "sensor_msgs/msg/Temperature"}
    rows = [("/gear", EPOCH, T["gearloss_msgs/msg/GearState"](header=_header(EPOCH), gear=5,
                                                             shift_in_progress=False)),
            ("/oil_temperature", EPOCH, T["sensor_msgs/msg/Temperature"](
                header=_header(EPOCH), temperature=95.0, variance=0.0))]
    speeds, torques = _speeds_torques()
    for k in range(N):
        t = EPOCH + (k + 1) * 10_000_000
        if k % 10 == 0:
            rows.append(("/gear", t - 2000, T["gearloss_msgs/msg/GearState"](
                header=_header(t - 2000), gear=5, shift_in_progress=False)))
        rows.append(("/torque", t - 1000, T["std_msgs/msg/Float64"](data=torques[k])))
        rows.append(("/speed", t, T["std_msgs/msg/Float64"](data=speeds[k])))
    bag = tmp_path / "f64"
    _write_bag(bag, topics, rows)
    out = tmp_path / "out"
    proc = _analyze(bag, out, "--type", "input_shaft=std_msgs/msg/Float64",
                    "--topic", "input_speed=/speed", "--topic", "input_torque=/torque")
    assert proc.returncode == 0, proc.stderr
    _check_against_core(_rows(out), 5, 95.0)


@pytest.mark.parametrize("options,why", [
    (["--type", "gear=std_msgs/msg/Float64"], "gear: type std_msgs/msg/Float64 is not accepted"),
    (["--topic", "speed=/x"], "unknown input role 'speed'"),
    (["--topic", "gear"], "ROLE=VALUE"),
    (["--type", "gear=std_msgs/msg/Int8"], "topic /gear has type gearloss_msgs/msg/GearState, "
                                            "expected std_msgs/msg/Int8"),
])
def test_bad_input_options_are_one_line_errors(tmp_path, options, why):
    bag = Path(__file__).resolve().parents[1] / "bags" / "urban"
    proc = _analyze(bag, tmp_path / "out", "--duration", "1", *options)
    assert proc.returncode != 0
    assert why in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2, proc.stderr
