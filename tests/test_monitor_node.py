"""The ``gearloss_monitor`` node over real DDS: the node runs in its own process (the module's
``python -m`` entry, like the console script), inputs are published from this process.

Expected values are computed here with :class:`TransmissionModel` and
:func:`gearloss_ros.loss_message.loss_fields`; received messages are decoded and compared field by
field (rel 1e-9), never as bytes. One DDS domain per test session (tests/ros_helpers.py).
"""

from __future__ import annotations

import math
import time

import pytest

from gearloss_ros import loss_message as codes  # GearTrainLoss.STATUS_* (checked in test_ros_env)

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    REPO_ROOT,
    assert_fields_equal,
    kill_quietly,
    ros_context,
    ros_env,
    start_node,
    stop_process,
)

MODULE = "gearloss_ros.monitor_node"
NODE = "gearloss_monitor"
REL = 1e-9
#: node arguments of the tests that compare with TransmissionModel.solve (rel 1e-9): the exact
#: evaluator. The default, the loss table, is compared with the core's TableEvaluator in
#: tests/test_node_evaluator.py.
EXACT = ["-p", "evaluator:=exact"]


# ---------------------------------------------------------------------------------------------
# helpers


def msg_to_dict(msg):
    """Decoded fields of an rclpy message (nested messages and sequences as dicts/lists)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {k: msg_to_dict(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [msg_to_dict(x) for x in msg]
    return msg


@pytest.fixture(scope="module")
def core():
    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL

    return TransmissionModel(None, DEFAULT_LOSS_MODEL)


def expected_fields(core, gear, speed, torque, temp):
    from gearloss_ros.loss_message import loss_fields

    return loss_fields(core.solve(gear, speed, torque, oil_temperature_c=temp), 0)


class Client:
    """Test-side node: publishers of the three inputs (reliable or best effort), subscriptions to
    ``losses`` and ``/diagnostics``, a client of ``compute_loss_map``, all under ``ns``."""

    def __init__(self, context, ns="", reliable=True, sim_time=False):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from gearloss_msgs.msg import GearState, GearTrainLoss
        from gearloss_msgs.srv import ComputeLossMap
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState, Temperature

        self.ns = ns
        self.node = rclpy.create_node(f"monitor_test_{abs(hash((ns, reliable))) % 10**8}",
                                      context=context)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        self.shaft = self.node.create_publisher(JointState, f"{ns}/input_shaft", qos)
        # the gear is a state: reliable and transient local (what the node subscribes)
        from gearloss_ros.qos import GEAR_STATE_QOS

        self.gear = self.node.create_publisher(GearState, f"{ns}/gear", GEAR_STATE_QOS)
        self.temp = self.node.create_publisher(Temperature, f"{ns}/oil_temperature", qos)
        self.clock = None
        if sim_time:
            from rosgraph_msgs.msg import Clock
            self.clock = self.node.create_publisher(Clock, "/clock", 10)
        self.losses = {}
        self.diagnostics = []
        self.node.create_subscription(GearTrainLoss, f"{ns}/losses", self._on_loss, 200)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 50)
        self.map_client = self.node.create_client(ComputeLossMap, f"{ns}/compute_loss_map")
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._JointState, self._GearState, self._Temperature = JointState, GearState, Temperature
        self._ComputeLossMap = ComputeLossMap
        self.sim_now_ns = None
        self._last_ns = 0

    def _on_loss(self, msg):
        self.losses[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()

    def spin_until(self, pred, timeout=10.0):
        deadline = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > deadline:
                return bool(pred())
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_connected(self, timeout=15.0, handshake=True):
        ok = self.spin_until(lambda: self.shaft.get_subscription_count() > 0
                             and self.gear.get_subscription_count() > 0
                             and self.temp.get_subscription_count() > 0
                             and self.node.count_publishers(f"{self.ns}/losses") > 0
                             and self.map_client.service_is_ready(), timeout)
        assert ok, "monitor node not discovered"
        self.spin_for(0.2)
        if handshake:
            self.handshake(timeout)

    def handshake(self, timeout=15.0):
        """Wait until the node has *received* a gear and an oil temperature from this client.

        Discovery is matched separately on each side: this client's publishers may see the node's
        subscriptions before the node has matched them, so a JointState can overtake the first
        (transient local) gear. The node then answers "no gear received", which is right, but
        not what a test of the values means to check. Probe samples are sent until a reply no
        longer says so; they are dropped from ``losses``."""
        deadline = time.monotonic() + timeout
        status = "no reply"
        while True:
            self.set_state(gear=3, temp=80.0, settle=0.05)
            try:   # a best-effort probe may be lost: send another
                status = self.sample(200.0, 150.0, timeout=1.0).status
            except AssertionError:
                status = "no reply"
            if status != "no reply" and "received" not in status:
                break
            assert time.monotonic() < deadline, f"node never received the state: {status}"
        self.losses.clear()

    # time: wall clock, or the sim time this client publishes on /clock
    def now_ns(self):
        return self.sim_now_ns if self.sim_now_ns is not None else time.time_ns()

    def set_sim_time(self, seconds):
        from builtin_interfaces.msg import Time as TimeMsg
        from rosgraph_msgs.msg import Clock

        self.sim_now_ns = int(seconds * 1e9)
        sec, nsec = divmod(self.sim_now_ns, 10**9)
        for _ in range(3):
            self.clock.publish(Clock(clock=TimeMsg(sec=sec, nanosec=nsec)))
            self.spin_for(0.03)

    @staticmethod
    def _stamp(msg, ns):
        sec, nsec = divmod(int(ns), 10**9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec

    def set_state(self, gear=3, temp=80.0, shift=False, gear_age=0.0, temp_age=0.0, settle=0.15):
        g = self._GearState(gear=gear, shift_in_progress=shift)
        self._stamp(g, self.now_ns() - gear_age * 1e9)
        t = self._Temperature(temperature=float(temp), variance=0.0)
        self._stamp(t, self.now_ns() - temp_age * 1e9)
        t.header.frame_id = "sump"
        self.gear.publish(g)
        self.temp.publish(t)
        self.spin_for(settle)

    def sample(self, speed, torque, joint="input_shaft", timeout=5.0, extra_joint=True):
        """Publish one JointState; return the GearTrainLoss stamped with it."""
        ns = max(self.now_ns(), self._last_ns + 1000)   # unique stamp: the key of the reply
        self._last_ns = ns
        m = self._JointState()
        self._stamp(m, ns)
        m.header.frame_id = "tcu"
        names, vel, eff = [joint], [float(speed)], [float(torque)]
        if extra_joint:  # the joint is looked up by name, not by position
            names, vel, eff = ["output_shaft", *names], [1.0, *vel], [2.0, *eff]
        m.name, m.velocity, m.effort = names, vel, eff
        key = (m.header.stamp.sec, m.header.stamp.nanosec)
        self.shaft.publish(m)
        assert self.spin_until(lambda: key in self.losses, timeout), \
            f"no losses for sample {speed}, {torque}"
        out = self.losses[key]
        assert out.header.frame_id == "tcu"
        return out

    def call_map(self, gears, speeds, torques, temp=math.nan, timeout=60.0):
        req = self._ComputeLossMap.Request(gears=list(gears), input_speeds=[float(x) for x in speeds],
                                           input_torques=[float(x) for x in torques],
                                           oil_temperature=float(temp))
        fut = self.map_client.call_async(req)
        assert self.spin_until(fut.done, timeout), "compute_loss_map timed out"
        return fut.result()

    def statuses(self, concern, since=0):
        name = f"{NODE}: {concern}"
        return [(arr, s) for arr in self.diagnostics[since:] for s in arr.status if s.name == name]


def values(status):
    return {kv.key: kv.value for kv in status.values}


#: GearTrainLoss.status_code expected for each kind of status text
STATUS_CODES = {"neutral": codes.STATUS_NEUTRAL,
                "shift in progress": codes.STATUS_SHIFT_IN_PROGRESS,
                "unknown gear": codes.STATUS_UNKNOWN_GEAR,
                "not finite": codes.STATUS_INVALID_INPUT,
                "input torque": codes.STATUS_INVALID_INPUT,
                "input speed": codes.STATUS_INVALID_INPUT,
                "joint": codes.STATUS_INVALID_INPUT,
                "oil temperature 400": codes.STATUS_INVALID_INPUT,
                "oil temperature not finite": codes.STATUS_INVALID_INPUT,
                "stale gear": codes.STATUS_NO_GEAR,
                "stale oil_temperature": codes.STATUS_NO_OIL_TEMPERATURE,
                "did not converge": codes.STATUS_NOT_CONVERGED}


def assert_invalid(msg, status_part, n_stages):
    assert msg.valid is False, f"expected invalid, got status {msg.status!r}"
    assert status_part in msg.status, f"{status_part!r} not in {msg.status!r}"
    expected = next(c for k, c in STATUS_CODES.items() if status_part.startswith(k))
    assert msg.status_code == expected, (msg.status, msg.status_code)
    for f in ("output_speed", "output_torque", "input_power", "output_power", "total_loss",
              "efficiency", "residual"):
        assert math.isnan(getattr(msg, f)), f
    assert len(msg.stages) == n_stages
    assert all(math.isnan(s.total_w) for s in msg.stages)


# ---------------------------------------------------------------------------------------------
# fixtures: one monitor process for most tests, one rclpy context in this process


@pytest.fixture(scope="module")
def monitor(ros_env):
    proc = start_node(MODULE, ros_args=[*EXACT, "-p", "diagnostics_period_s:=0.25",
                                        "-p", "gear_timeout_s:=2.0"])
    yield proc
    kill_quietly(proc)


@pytest.fixture(scope="module")
def client(ros_context, monitor):
    c = Client(ros_context)
    c.wait_connected()
    yield c
    c.close()


@pytest.fixture(scope="module")
def best_effort_client(ros_context, monitor):
    c = Client(ros_context, reliable=False)
    c.wait_connected()
    yield c
    c.close()


# ---------------------------------------------------------------------------------------------
# tests

CASES = [  # gear, speed rad/s, torque N*m, oil degC
    (3, 200.0, 150.0, 80.0),
    (1, 100.0, 300.0, 60.0),
    (8, 600.0, 100.0, 95.0),
    (-1, 80.0, 200.0, 70.0),
    (4, 300.0, -80.0, 85.0),   # coasting: negative torque follows the physics
    (2, 0.0, 50.0, 90.0),      # standstill: no power, efficiency NaN
]


@pytest.mark.parametrize("which", ["reliable", "best_effort"])
def test_losses_equal_core(which, request, core):
    c = request.getfixturevalue("client" if which == "reliable" else "best_effort_client")
    cases = CASES if which == "reliable" else CASES[:3]
    for gear, w, t, temp in cases:
        c.set_state(gear=gear, temp=temp)
        out = c.sample(w, t)
        assert out.valid and out.status == "ok", out.status
        assert_fields_equal(msg_to_dict(out), expected_fields(core, gear, w, t, temp),
                            f"gear {gear} {w} rad/s {t} N*m")
    coast = [o for o in c.losses.values() if o.valid and o.input_torque < 0]
    if which == "reliable":
        assert coast and coast[0].input_power < 0 and coast[0].total_loss > 0


def test_invalid_inputs_then_valid_again(client, core):
    c = client
    n = len(core.transmission.stages)
    since = len(c.diagnostics)
    c.set_state(gear=0, temp=80.0)
    assert_invalid(c.sample(200, 100), "neutral", n)
    c.set_state(gear=3, temp=80.0, shift=True)
    assert_invalid(c.sample(200, 100), "shift in progress", n)
    c.set_state(gear=9, temp=80.0)
    out = c.sample(200, 100)
    assert_invalid(out, "unknown gear 9", n)
    assert out.gear == 9 and out.input_speed == 200.0 and out.input_torque == 100.0
    c.set_state(gear=3, temp=80.0)
    assert_invalid(c.sample(math.nan, 100), "not finite", n)
    assert_invalid(c.sample(200, math.inf), "not finite", n)
    assert_invalid(c.sample(200, 5000.0), "input torque", n)
    assert_invalid(c.sample(-10.0, 100), "input speed", n)   # negative speed refused
    assert_invalid(c.sample(200, 100, joint="turbine"), "joint 'input_shaft' not in", n)
    c.set_state(gear=3, temp=80.0, gear_age=30.0)
    assert_invalid(c.sample(200, 100), "stale gear", n)
    c.set_state(gear=3, temp=80.0, temp_age=60.0)
    assert_invalid(c.sample(200, 100), "stale oil_temperature", n)
    c.set_state(gear=3, temp=math.nan)
    assert_invalid(c.sample(200, 100), "oil temperature not finite", n)
    c.set_state(gear=3, temp=400.0)
    assert_invalid(c.sample(200, 100), "oil temperature 400", n)
    # the node is still alive and computes valid losses for good inputs
    c.set_state(gear=3, temp=80.0)
    out = c.sample(250.0, 120.0)
    assert out.valid
    assert_fields_equal(msg_to_dict(out), expected_fields(core, 3, 250.0, 120.0, 80.0))

    # ... and /diagnostics reported the problems (counts are per report period)
    def reported():
        ins = [values(s) for _, s in c.statuses("inputs", since)]
        sol = [values(s) for _, s in c.statuses("solver", since)]
        return (sum(int(v["non-finite values"]) for v in ins) >= 3
                and sum(int(v["out-of-range values"]) for v in ins) >= 3
                and sum(int(v["joint not found"]) for v in ins) >= 1
                and sum(int(v["samples with stale/missing gear or temperature"]) for v in ins) >= 2
                and sum(int(v["unknown gear samples"]) for v in sol) >= 1)
    assert c.spin_until(reported, 5.0), [values(s) for _, s in c.statuses("inputs", since)]
    levels = {s.level for _, s in c.statuses("inputs", since)}
    assert levels & {b"\x01", b"\x02"}  # WARN / ERROR
    solver_levels = [s.level for _, s in c.statuses("solver", since)
                     if int(values(s)["unknown gear samples"])]
    assert solver_levels and all(lv == b"\x01" for lv in solver_levels)
    assert all(s.hardware_id for _, s in c.statuses("inputs", since))


def test_default_temperature_parameter(client, core):
    """use_default_oil_temperature (runtime parameter): computed at the default, flagged."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    c = client
    srv = c.node.create_client(SetParameters, f"/{NODE}/set_parameters")
    assert srv.wait_for_service(timeout_sec=5.0)

    def set_param(name, value):
        fut = srv.call_async(SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]))
        assert c.spin_until(fut.done, 5.0)
        return fut.result().results[0]

    assert set_param("use_default_oil_temperature", True).successful
    try:
        assert not set_param("min_input_speed", 5000.0).successful   # outside the declared range
        c.set_state(gear=5, temp=80.0, temp_age=60.0)
        out = c.sample(400.0, 200.0)
        assert out.valid and out.status.startswith("ok: default oil temperature 90"), out.status
        exp = expected_fields(core, 5, 400.0, 200.0, 90.0)
        exp.pop("status")
        exp.pop("status_code")
        assert out.status_code == codes.STATUS_OK_DEFAULT_OIL_TEMPERATURE
        assert_fields_equal(msg_to_dict(out), exp)
        assert c.spin_until(lambda: any(
            s.level == b"\x01" and int(values(s)["samples at default oil temperature"])
            for _, s in c.statuses("inputs")), 3.0)
    finally:
        assert set_param("use_default_oil_temperature", False).successful
    c.set_state(gear=5, temp=80.0, temp_age=60.0)
    assert_invalid(c.sample(400.0, 200.0), "stale oil_temperature", len(core.transmission.stages))


def test_diagnostics_ok_while_streaming(client):
    c = client
    c.set_state(gear=4, temp=85.0, settle=0.05)
    since = len(c.diagnostics)
    end = time.monotonic() + 1.5
    k = 0
    while time.monotonic() < end:
        if k % 5 == 0:
            c.set_state(gear=4, temp=85.0, settle=0.0)
        c.sample(300.0 + k, 150.0)
        c.spin_for(0.03)
        k += 1
    c.spin_for(0.3)
    inputs = [s for _, s in c.statuses("inputs", since)]
    assert any(s.level == b"\x00" for s in inputs), [(s.level, s.message) for s in inputs]
    rates = [values(s) for _, s in c.statuses("rate", since)]
    assert any(float(v["input rate Hz"]) > 5 and float(v["output rate Hz"]) > 5 for v in rates)
    assert any(float(v["solve time median ms"]) > 0 for v in rates)
    solver = [s for _, s in c.statuses("solver", since)]
    assert any(s.level == b"\x00" and int(values(s)["solves"]) > 0 for s in solver)
    arr = c.diagnostics[-1]
    assert abs(arr.header.stamp.sec - time.time()) < 30  # node (wall) time


def test_map_service_equals_core(client, core):
    c = client
    speeds, torques = [100.0, 300.0, 500.0], [-50.0, 100.0, 250.0]
    res = c.call_map([3, -1], speeds, torques, 70.0)
    assert res.success, res.message
    assert (res.oil_temperature, res.loss_model) == (70.0, core.loss_model.name)
    assert [m.gear for m in res.maps] == [3, -1]
    for m in res.maps:
        exp = core.loss_map(m.gear, speeds, torques, oil_temperature_c=70.0)
        assert (m.rows, m.cols) == (3, 3)
        assert list(m.input_speeds) == speeds and list(m.input_torques) == torques
        for f in ("total_loss", "mesh_loss", "bearing_loss", "efficiency"):
            assert_fields_equal(list(getattr(m, f)), [float(x) for x in getattr(exp, f).ravel()], f)
    # empty gears: all forward; NaN temperature: the latest measurement if fresh
    c.set_state(gear=3, temp=75.0)
    res = c.call_map([], [200.0], [100.0])
    assert res.success and "measured oil temperature 75" in res.message, res.message
    assert res.oil_temperature == 75.0
    assert [m.gear for m in res.maps] == list(core.transmission.forward_gears)
    exp = core.loss_map(1, [200.0], [100.0], oil_temperature_c=75.0)
    assert res.maps[0].total_loss[0] == pytest.approx(float(exp.total_loss[0, 0]), rel=REL)


@pytest.mark.parametrize("gears, speeds, torques, temp, why", [
    ([], [float(x) for x in range(20)], [float(x) for x in range(20)], 80.0, "too many points"),
    ([3], [], [100.0], 80.0, "empty"),
    ([3], [100.0], [], 80.0, "empty"),
    ([3], [100.0, math.nan], [100.0], 80.0, "finite"),
    ([3], [100.0], [math.inf], 80.0, "finite"),
    ([3], [-5.0, 100.0], [100.0], 80.0, "input speeds"),
    ([9], [100.0], [100.0], 80.0, "unknown gear"),
    ([0], [100.0], [100.0], 80.0, "unknown gear"),
    ([3], [100.0], [100.0], 500.0, "oil temperature"),
    ([3], [100.0], [100.0], math.inf, "oil temperature"),
])
def test_map_rejections(client, core, gears, speeds, torques, temp, why):
    res = client.call_map(gears, speeds, torques, temp)
    assert res.success is False and why in res.message and len(res.maps) == 0, res.message
    assert math.isnan(res.oil_temperature) and res.loss_model == core.loss_model.name
    client.set_state(gear=2, temp=80.0, settle=0.05)
    out = client.sample(150.0, 90.0)
    assert out.valid
    assert_fields_equal(msg_to_dict(out), expected_fields(core, 2, 150.0, 90.0, 80.0))


def test_map_does_not_stop_live_losses(client, core):
    """A map request is computed on the helper node's thread: live samples are answered
    while it runs."""
    from gearloss_msgs.srv import ComputeLossMap

    c = client
    c.set_state(gear=3, temp=80.0, settle=0.05)
    req = ComputeLossMap.Request(gears=[3, 4], input_speeds=[100.0 + 20 * i for i in range(10)],
                                 input_torques=[20.0 + 30 * i for i in range(8)],
                                 oil_temperature=80.0)
    fut = c.map_client.call_async(req)
    out = c.sample(220.0, 110.0)
    assert out.valid and not fut.done(), "map finished before the live sample was answered"
    assert_fields_equal(msg_to_dict(out), expected_fields(core, 3, 220.0, 110.0, 80.0))
    assert c.spin_until(fut.done, 60.0)
    assert fut.result().success and len(fut.result().maps) == 2


def test_sigint_clean_exit(monitor, client):
    out = stop_process(monitor, timeout=10.0)
    assert "Traceback" not in out, out


def test_nonconvergence_reported(ros_context, ros_env, core):
    proc = start_node(MODULE, ros_args=[*EXACT, "-r", "__ns:=/nc", "-r", f"__node:={NODE}",
                                        "-p", "max_iterations:=1",
                                        "-p", "diagnostics_period_s:=0.2"])
    c = None
    try:
        c = Client(ros_context, ns="/nc")
        c.wait_connected()
        since = len(c.diagnostics)
        c.set_state(gear=3, temp=80.0)
        out = c.sample(200.0, 150.0)
        assert_invalid(out, "did not converge", len(core.transmission.stages))
        assert c.spin_until(lambda: any(
            s.level == b"\x02" and int(values(s)["not converged"]) >= 1
            for _, s in c.statuses("solver", since)), 3.0)
        assert "Traceback" not in stop_process(proc)
    finally:
        if c is not None:
            c.close()
        kill_quietly(proc)


def test_namespace_and_sim_time(ros_context, ros_env, core):
    params = REPO_ROOT / "gearloss_ros" / "config" / "monitor.yaml"
    proc = start_node(MODULE, ros_args=["-r", "__ns:=/tcu", "--params-file", str(params),
                                        "-p", "use_sim_time:=true", "-p", "gear_timeout_s:=1.0",
                                        *EXACT])
    c = None
    try:
        c = Client(ros_context, ns="/tcu", sim_time=True)
        c.wait_connected(handshake=False)   # after /clock: the probes are stamped in sim time
        node = c.node
        # the by-node queries need the node names in the graph, which discovery may list a
        # moment after the topics and the service
        assert c.spin_until(lambda: {(NODE, "/tcu"), (f"{NODE}_maps", "/tcu")}
                            <= set(node.get_node_names_and_namespaces()), 10.0), \
            node.get_node_names_and_namespaces()
        pubs = dict(node.get_publisher_names_and_types_by_node(NODE, "/tcu"))
        subs = dict(node.get_subscriber_names_and_types_by_node(NODE, "/tcu"))
        srvs = dict(node.get_service_names_and_types_by_node(f"{NODE}_maps", "/tcu"))
        assert pubs["/tcu/losses"] == ["gearloss_msgs/msg/GearTrainLoss"]
        assert pubs["/diagnostics"] == ["diagnostic_msgs/msg/DiagnosticArray"]  # absolute
        assert {"/tcu/input_shaft", "/tcu/gear", "/tcu/oil_temperature", "/clock"} <= set(subs)
        assert "/tcu/compute_loss_map" in srvs
        # sim time: stamps near t = 1000 s are fresh only once /clock says so
        c.set_sim_time(1000.0)
        c.handshake()
        c.set_state(gear=6, temp=88.0)
        out = c.sample(500.0, 180.0)
        assert out.valid, out.status
        assert out.header.stamp.sec == 1000
        assert_fields_equal(msg_to_dict(out), expected_fields(core, 6, 500.0, 180.0, 88.0))
        c.set_sim_time(1005.0)   # gear now 5 s old on the sim clock (timeout 1 s)
        assert_invalid(c.sample(500.0, 180.0), "stale gear", len(core.transmission.stages))
        c.set_state(gear=6, temp=88.0)
        assert c.sample(500.0, 180.0).valid
        # diagnostics stamped with sim time; hardware_id from the parameters file
        assert c.spin_until(lambda: any(1000 <= arr.header.stamp.sec <= 1006
                                        and s.hardware_id == "zf8hp70"
                                        for arr, s in c.statuses("inputs")), 3.0)
        out = stop_process(proc)
        assert "Traceback" not in out, out
    finally:
        if c is not None:
            c.close()
        kill_quietly(proc)


#: the point of the model-option tests: gear 2, rad/s, N*m, °C
OPTION_POINT = (2, 235.6, 150.0, 90.0)


def _answers_with_option(ros_context, ns: str, option: str, value: str):
    """Start the node (exact evaluator) with ``-p option:=value``; its answer to one live sample
    at :data:`OPTION_POINT` and its compute_loss_map response for the same point."""
    gear, w, t, temp = OPTION_POINT
    proc = start_node(MODULE, ros_args=[*EXACT, "-r", f"__ns:={ns}", "-p", f"{option}:={value}"])
    c = None
    try:
        c = Client(ros_context, ns=ns)
        c.wait_connected()
        c.set_state(gear=gear, temp=temp)
        out = c.sample(w, t)
        res = c.call_map([gear], [w], [t], temp)
    finally:
        if c is not None:
            c.close()
        kill_quietly(proc)
    assert out.valid, out.status
    assert res.success, res.message
    # the map service uses the same option
    assert res.maps[0].total_loss[0] == pytest.approx(out.total_loss, rel=REL)
    return out


def _refused_option(ns: str, option: str, value: str) -> str:
    """Start the node with a bad ``-p option:=value``: it exits with code 1 without a traceback;
    its output."""
    bad = start_node(MODULE, ros_args=["-r", f"__ns:={ns}", "-p", f"{option}:={value}"])
    try:
        bad.wait(timeout=60)
    finally:
        text = stop_process(bad, check=False)
    assert bad.returncode == 1, text
    assert "Traceback" not in text, text
    return text


def test_scope_parameter(ros_context, ros_env):
    """-p scope:=load-dependent: live losses and the map service leave out the load-independent
    losses (they equal a core model of that scope, field by field, and are below the default
    scope's total by that model's load-independent loss); a bad value is a clear error."""
    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL

    paper_scope = TransmissionModel(None, DEFAULT_LOSS_MODEL, scope="load-dependent")
    total = TransmissionModel(paper_scope.transmission, DEFAULT_LOSS_MODEL, scope="total")
    out = _answers_with_option(ros_context, "/scope", "scope", "load-dependent")
    assert out.scope == "load-dependent"
    assert_fields_equal(msg_to_dict(out), expected_fields(paper_scope, *OPTION_POINT))
    assert out.load_independent_loss == 0.0 and out.clutch_drag_loss == 0.0
    assert len(out.open_element_loss) == 0
    # the default scope at the same point: more loss by about its load-independent part
    # (not exactly: the drag torques shift the mesh loads a little, ~1 % of that part here)
    gear, w, t, temp = OPTION_POINT
    full = total.solve(gear, w, t, oil_temperature_c=temp)
    spin = float(full.load_independent_loss[0])
    assert spin > 0.0
    assert float(full.total_loss[0]) - out.total_loss == pytest.approx(spin, rel=0.05)
    text = _refused_option("/scope_bad", "scope", "gearbox")
    assert "scope must be one of" in text and "'gearbox'" in text, text


def test_loss_allocation_parameter(ros_context, ros_env):
    """-p loss_allocation:=paper: live losses and the map service use Eq. 11a (they equal a core
    model with that allocation and differ from the default's); a bad value is a clear error."""
    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL

    paper = TransmissionModel(None, DEFAULT_LOSS_MODEL, loss_allocation="paper")
    carrier = TransmissionModel(paper.transmission, DEFAULT_LOSS_MODEL, loss_allocation="carrier")
    out = _answers_with_option(ros_context, "/alloc", "loss_allocation", "paper")
    assert_fields_equal(msg_to_dict(out), expected_fields(paper, *OPTION_POINT))
    gear, w, t, temp = OPTION_POINT
    other = carrier.solve(gear, w, t, oil_temperature_c=temp).total_loss[0]
    assert abs(out.total_loss - other) > 1e-4 * other
    text = _refused_option("/alloc_bad", "loss_allocation", "ground")
    assert "unknown loss allocation 'ground'" in text, text
