"""The CAN bridge: the sample DBC and mapping decode to SI values (checked against hand
conversions), bad mappings are refused with the reason, and the chain CAN bus -> bridge ->
gearloss_monitor -> ``losses`` works end to end over DDS, from python-can's virtual bus (bridge in
this process) and from a recorded CAN log (bridge in its own process, the CLI)."""

from __future__ import annotations

import math
import threading
import time

import pytest

import can  # extra "can" (make setup installs it: missing is a failure, not a skip)
import cantools

from gearloss_ros.can_bridge import DEFAULT_MAPPING, CanBridge, MappingError, SignalMap, bus_frames

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    DOMAIN_ID, kill_quietly, ros_context, ros_env, start_node, wait_for_output,
)

DBC = DEFAULT_MAPPING.parent / "gearloss_tcu.dbc"


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(DBC))


def frame(db, name, values, timestamp=0.0):
    m = db.get_message_by_name(name)
    return can.Message(arbitration_id=m.frame_id, data=m.encode(values), is_extended_id=False,
                       timestamp=timestamp)


def test_sample_mapping_decodes_to_si(db):
    sm = SignalMap.load(DEFAULT_MAPPING)
    f = frame(db, "TCU_Shaft", {"TurbineSpeed": 2100.0, "TurbineTorque": -75.3, "ShaftCounter": 1})
    role, v = sm.decode(f.arbitration_id, f.data)
    assert role == "input_shaft"
    assert v["speed"] == pytest.approx(2100.0 * 2 * math.pi / 60, rel=1e-12)   # rpm -> rad/s
    assert v["torque"] == pytest.approx(-75.3, abs=0.05 + 1e-9)                  # 0.1 N*m steps
    for raw, gear in ((3, 3), (13, -1), (14, 0), (0, 0)):
        f = frame(db, "TCU_Gear", {"GearActual": raw, "ShiftActive": 1})
        assert sm.decode(f.arbitration_id, f.data) == ("gear", {"gear": gear,
                                                                "shift_in_progress": True})
    f = frame(db, "TCU_Gear", {"GearActual": 15, "ShiftActive": 0})   # "Invalid": not mapped
    assert sm.decode(f.arbitration_id, f.data) is None
    f = frame(db, "TCU_Oil", {"OilTemp": 85})
    assert sm.decode(f.arbitration_id, f.data) == ("oil_temperature", {"temperature": 85.0})
    assert sm.decode(0x7FF, b"\0" * 8) is None


@pytest.mark.parametrize("edit,why", [
    (("TurbineSpeed", "EngineSpeed"), "signal 'EngineSpeed' not in message TCU_Shaft"),
    (("unit: rpm", "unit: rev/min"), "speed unit 'rev/min'"),
    (("message: TCU_Oil", "message: TCU_Coolant"), "message 'TCU_Coolant' not in the DBC"),
    (("unit: degC", "unit: degF"), "temperature unit 'degF'"),
    (("13: -1", "13: -200"), "outside int8"),
    (("dbc: gearloss_tcu.dbc", "dbc: missing.dbc"), "cannot load DBC"),
])
def test_bad_mappings_are_refused(tmp_path, edit, why):
    text = DEFAULT_MAPPING.read_text()
    assert edit[0] in text
    (tmp_path / "gearloss_tcu.dbc").write_text(DBC.read_text())
    path = tmp_path / "signals.yaml"
    path.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(MappingError, match=why.replace("(", r"\(")):
        SignalMap.load(path)


def test_help_without_ros():
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "gearloss_ros.can_bridge", "--help"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "usage: gearloss-can" in proc.stdout
    assert "(default: socketcan)" in proc.stdout


def test_missing_extra_is_one_line_naming_it():
    import subprocess
    import sys

    code = ("import sys; sys.modules['cantools'] = None\n"
            "from gearloss_ros import can_bridge; can_bridge.main([])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert proc.stderr.strip() == ("gearloss-can: error: cantools is missing; "
                                   "pip install 'gearloss[can]'")


# ---------------------------------------------------------------------------------------------
# end to end


def losses_listener(ctx, ns):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gearloss_msgs.msg import GearTrainLoss

    node = rclpy.create_node(f"can_test_{abs(hash(ns)) % 10**6}", context=ctx)
    got: list = []
    node.create_subscription(GearTrainLoss, f"{ns}/losses", got.append, 500)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return node, ex, got


def spin_until(ex, pred, timeout):
    end = time.monotonic() + timeout
    while not pred() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    return pred()


def check_against_core(valid, speed_rpm, torque, gear, temp):
    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL

    r = TransmissionModel(None, DEFAULT_LOSS_MODEL).solve(gear, speed_rpm * 2 * math.pi / 60,
                                                          torque, oil_temperature_c=temp)
    for msg in valid:
        assert msg.gear == gear and msg.oil_temperature == pytest.approx(temp)
        assert msg.input_speed == pytest.approx(speed_rpm * 2 * math.pi / 60, rel=1e-12)
        assert msg.input_torque == pytest.approx(torque, abs=1e-9)
        assert msg.total_loss == pytest.approx(float(r.total_loss[0]), rel=1e-9)
        assert msg.output_torque == pytest.approx(float(r.output_torque[0]), rel=1e-9)


def test_virtual_bus_to_losses(ros_context, db):
    ns = "/can_virtual"
    node_proc = start_node("gearloss_ros.monitor_node",   # exact: check_against_core
                           ros_args=["-r", f"__ns:={ns}", "-p", "evaluator:=exact"])
    listener, ex, got = losses_listener(ros_context, ns)
    import rclpy

    bridge_node = rclpy.create_node("gearloss_can", namespace=ns, context=ros_context)
    bridge = CanBridge(bridge_node, SignalMap.load(DEFAULT_MAPPING))
    ex.add_node(bridge_node)
    channel = f"gearloss_test_{DOMAIN_ID}"
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel)
    worker = threading.Thread(target=bridge.run, args=(bus_frames(rx, bridge._stop),), daemon=True)
    worker.start()
    try:
        wait_for_output(node_proc, "publishing", timeout=60)
        assert spin_until(ex, lambda: all(p.get_subscription_count() > 0
                                          for p in bridge._pubs.values())
                          and listener.count_publishers(f"{ns}/losses") > 0, 30)
        speed_rpm, torque = 2100.0, 150.0
        def state():   # gear and oil as a controller sends them: periodically
            tx.send(frame(db, "TCU_Gear", {"GearActual": 3, "ShiftActive": 0}))
            tx.send(frame(db, "TCU_Oil", {"OilTemp": 85}))
            spin_until(ex, lambda: False, 0.1)

        for _ in range(5):   # a subscriber may see a publisher a little after the reverse
            state()
        for k in range(20):
            if k % 5 == 0:
                state()
            tx.send(frame(db, "TCU_Shaft", {"TurbineSpeed": speed_rpm, "TurbineTorque": torque,
                                            "ShaftCounter": k % 16}))
            spin_until(ex, lambda: False, 0.02)
        assert spin_until(ex, lambda: len(got) >= 20, 20), f"{len(got)} losses of 20"
        valid = [m for m in got if m.valid]
        assert len(valid) == 20, [m.status for m in got if not m.valid][:3]
        check_against_core(valid, speed_rpm, torque, 3, 85.0)
        assert bridge.published == 38 and bridge.errors == 0
    finally:
        bridge.stop()
        worker.join(timeout=2)
        rx.shutdown()
        tx.shutdown()
        ex.shutdown()
        bridge_node.destroy_node()
        listener.destroy_node()
        kill_quietly(node_proc)


def test_can_log_through_the_cli_to_losses(ros_context, db, tmp_path):
    """gearloss-can --log in its own process: a candump log at its recorded pace (100 Hz shaft,
    10 Hz gear and oil as a controller sends them) -> node process -> losses."""
    ns = "/can_log"
    log = tmp_path / "drive.log"
    speed_rpm, torque = 1800.0, -60.0      # coasting in 5th
    t0 = time.time()
    with can.Logger(str(log)) as writer:
        for k in range(400):                # 4 s
            t = t0 + 0.01 * k
            if k % 10 == 0:
                writer(frame(db, "TCU_Gear", {"GearActual": 5, "ShiftActive": 0}, t))
                writer(frame(db, "TCU_Oil", {"OilTemp": 70}, t))
            writer(frame(db, "TCU_Shaft", {"TurbineSpeed": speed_rpm, "TurbineTorque": torque,
                                           "ShaftCounter": k % 16}, t + 0.001))
    node_proc = start_node("gearloss_ros.monitor_node",   # exact: check_against_core
                           ros_args=["-r", f"__ns:={ns}", "-p", "evaluator:=exact"])
    listener, ex, got = losses_listener(ros_context, ns)
    bridge_proc = None
    try:
        wait_for_output(node_proc, "publishing", timeout=60)
        bridge_proc = start_node("gearloss_ros.can_bridge",
                                 args=["--log", str(log), "--rate", "0.5",
                                       "--wait-for", "input_shaft",
                                       "--wait-for", "gear", "--wait-for", "oil_temperature"],
                                 ros_args=["-r", f"__ns:={ns}"])
        assert spin_until(ex, lambda: bridge_proc.poll() is not None, 60), "bridge still running"
        out = bridge_proc.output()
        assert bridge_proc.returncode == 0, out
        assert "480 frames, 480 published, 0 ignored, 0 errors" in out, out
        spin_until(ex, lambda: False, 1.0)
        valid = [m for m in got if m.valid]
        # at half the recorded pace (100 Hz -> 50 Hz) the node keeps up on a loaded 2-core
        # machine; best-effort input may still drop some samples (the node's rate diagnostic
        # counts them), and the subscriber may see the bridge a moment after the reverse
        assert len(valid) > 200, (len(got), [m.status for m in got if not m.valid][:3])
        check_against_core(valid, speed_rpm, torque, 5, 70.0)
    finally:
        if bridge_proc is not None:
            kill_quietly(bridge_proc)
        ex.shutdown()
        listener.destroy_node()
        kill_quietly(node_proc)
