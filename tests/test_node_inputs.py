"""The node's input adapters and the gear QoS over real DDS (node in its own process).

* std_msgs inputs (Float64 speed and torque, Int8 gear, Float64 oil temperature) give the same
  losses as the core for the same values; a speed without a (fresh) torque is no sample;
* the gear is transient local: a gear published before the node starts is the node's gear;
* a gear publisher whose QoS cannot match (volatile) is reported on /diagnostics;
* a type a role does not accept is a one-line start-up error.
"""

from __future__ import annotations

import time

import pytest

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    DOMAIN_ID, kill_quietly, ros_context, ros_env, start_node, stop_process, wait_for_output,
)

MODULE = "gearloss_ros.monitor_node"


class Probe:
    """Publishers of arbitrary input types and a losses/diagnostics listener under ``ns``."""

    def __init__(self, ctx, ns):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from gearloss_msgs.msg import GearTrainLoss

        self.ns = ns
        self.node = rclpy.create_node(f"inputs_probe_{abs(hash(ns)) % 10**6}", context=ctx)
        self.losses: list = []
        self.diagnostics: list = []
        self.node.create_subscription(GearTrainLoss, f"{ns}/losses", self.losses.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 50)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)

    def pub(self, cls, topic, qos):
        return self.node.create_publisher(cls, f"{self.ns}/{topic}", qos)

    def spin(self, seconds=0.0, until=None, timeout=10.0):
        end = time.monotonic() + (seconds if until is None else timeout)
        while time.monotonic() < end:
            if until is not None and until():
                return True
            self.ex.spin_once(timeout_sec=0.02)
        return until() if until is not None else True

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def test_std_msgs_inputs_equal_core(ros_context):
    from std_msgs.msg import Float64, Int8

    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL
    from gearloss_ros.qos import GEAR_STATE_QOS

    ns = "/std_inputs"
    proc = start_node(MODULE, ros_args=[   # exact: compared with TransmissionModel.solve
        "-r", f"__ns:={ns}", "-p", "evaluator:=exact", "-p", "input_shaft_type:=std_msgs/msg/Float64",
        "-p", "gear_type:=std_msgs/msg/Int8", "-p", "oil_temperature_type:=std_msgs/msg/Float64",
        "-p", "gear_timeout_s:=5.0", "-p", "torque_timeout_s:=2.0"])
    p = Probe(ros_context, ns)
    try:
        wait_for_output(proc, "publishing", timeout=60)
        speed, torque, gear, oil = (p.pub(Float64, "input_speed", 10),
                                    p.pub(Float64, "input_torque", 10),
                                    p.pub(Int8, "gear", GEAR_STATE_QOS),
                                    p.pub(Float64, "oil_temperature", 10))
        assert p.spin(until=lambda: all(x.get_subscription_count() for x in
                                        (speed, torque, gear, oil)), timeout=30)
        p.spin(0.3)
        # speed before any torque: no sample can be formed
        speed.publish(Float64(data=200.0))
        assert p.spin(until=lambda: len(p.losses) == 1)
        assert not p.losses[0].valid and "no input_torque received" in p.losses[0].status
        core = TransmissionModel(None, DEFAULT_LOSS_MODEL)
        for g, w, t, temp in ((-1, 90.0, 180.0, 70.0), (5, 400.0, -60.0, 95.0)):
            gear.publish(Int8(data=g))
            oil.publish(Float64(data=temp))
            torque.publish(Float64(data=t))
            p.spin(0.3)
            n = len(p.losses)
            speed.publish(Float64(data=w))
            assert p.spin(until=lambda: len(p.losses) > n)
            out = p.losses[-1]
            assert out.valid, out.status
            r = core.solve(g, w, t, oil_temperature_c=temp)
            assert (out.gear, out.input_speed, out.input_torque) == (g, w, t)
            assert out.oil_temperature == pytest.approx(temp)
            assert out.total_loss == pytest.approx(float(r.total_loss[0]), rel=1e-9)
            assert out.output_torque == pytest.approx(float(r.output_torque[0]), rel=1e-9)
        out = stop_process(proc)
        assert "Traceback" not in out
    finally:
        p.close()
        kill_quietly(proc)


def test_gear_is_transient_local_and_bad_qos_is_reported(ros_context):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState, Temperature

    from gearloss_msgs.msg import GearState
    from gearloss_ros.qos import GEAR_STATE_QOS

    ns = "/late_joiner"
    p = Probe(ros_context, ns)
    gear = p.pub(GearState, "gear", GEAR_STATE_QOS)
    g = GearState(gear=4)
    g.header.stamp = p.node.get_clock().now().to_msg()
    gear.publish(g)               # before the node exists
    proc = start_node(MODULE, ros_args=["-r", f"__ns:={ns}", "-p", "gear_timeout_s:=60.0",
                                        "-p", "diagnostics_period_s:=0.25"])
    try:
        wait_for_output(proc, "publishing", timeout=60)
        shaft = p.pub(JointState, "input_shaft", 10)
        oil = p.pub(Temperature, "oil_temperature", 10)
        assert p.spin(until=lambda: shaft.get_subscription_count() and
                      oil.get_subscription_count(), timeout=30)
        p.spin(0.5)
        t = Temperature(temperature=80.0)
        t.header.stamp = p.node.get_clock().now().to_msg()
        oil.publish(t)
        p.spin(0.2)
        s = JointState(name=["input_shaft"], velocity=[250.0], effort=[120.0])
        s.header.stamp = p.node.get_clock().now().to_msg()
        shaft.publish(s)
        assert p.spin(until=lambda: p.losses)
        assert p.losses[-1].valid and p.losses[-1].gear == 4, p.losses[-1].status
        # a volatile gear publisher does not match the transient-local subscription: reported
        volatile = p.pub(GearState, "gear", QoSProfile(depth=10,
                                                       reliability=ReliabilityPolicy.RELIABLE))

        def reported():
            return any(s.name == "gearloss_monitor: inputs" and "incompatible QoS" in s.message
                       and s.level in (b"\x01", b"\x02") for arr in p.diagnostics for s in arr.status)
        assert p.spin(until=reported, timeout=15), [s.message for arr in p.diagnostics[-2:]
                                                    for s in arr.status]
        del volatile
        out = stop_process(proc)
        assert "cannot match" in out and "transient local" in out
    finally:
        p.close()
        kill_quietly(proc)


def test_unaccepted_type_is_a_start_up_error(ros_env):
    proc = start_node(MODULE, ros_args=["-p", "gear_type:=std_msgs/msg/Float64"])
    try:
        proc.wait(timeout=60)
    finally:
        out = stop_process(proc, check=False)
    assert proc.returncode == 1, out
    assert "gear: type std_msgs/msg/Float64 is not accepted" in out and "Traceback" not in out


def test_gear_qos_override_accepts_a_volatile_publisher(ros_context):
    """The documented way out for a volatile gear publisher: the standard QoS override."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState, Temperature

    from gearloss_msgs.msg import GearState

    ns = "/override"
    proc = start_node(MODULE, ros_args=[
        "-r", f"__ns:={ns}", "-p", f"qos_overrides.{ns}/gear.subscription.durability:=volatile",
        "-p", "gear_timeout_s:=5.0"])
    p = Probe(ros_context, ns)
    try:
        wait_for_output(proc, "publishing", timeout=60)
        gear = p.pub(GearState, "gear", QoSProfile(depth=10,
                                                   reliability=ReliabilityPolicy.RELIABLE))
        shaft, oil = p.pub(JointState, "input_shaft", 10), p.pub(Temperature, "oil_temperature", 10)
        assert p.spin(until=lambda: all(x.get_subscription_count() for x in (gear, shaft, oil)),
                      timeout=30)
        p.spin(0.3)
        now = p.node.get_clock().now().to_msg()
        g, t = GearState(gear=2), Temperature(temperature=85.0)
        g.header.stamp = t.header.stamp = now
        gear.publish(g)
        oil.publish(t)
        p.spin(0.3)
        s = JointState(name=["input_shaft"], velocity=[200.0], effort=[100.0])
        s.header.stamp = p.node.get_clock().now().to_msg()
        shaft.publish(s)
        assert p.spin(until=lambda: p.losses)
        assert p.losses[-1].valid and p.losses[-1].gear == 2, p.losses[-1].status
        stop_process(proc)
    finally:
        p.close()
        kill_quietly(proc)
