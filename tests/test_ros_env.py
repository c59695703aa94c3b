"""The ROS 2 environment of the venv: generated gearloss_msgs types, real DDS across processes.

No mocks, no skips: `make test` installs ROS 2 Jazzy and builds gearloss_msgs
(scripts/setup_ros.sh), so a missing rclpy or gearloss_msgs is a failure here.
"""

from __future__ import annotations

import math
import os
import re
import textwrap

import pytest

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    BOOTSTRAP_GUARD,
    DOMAIN_ID,
    call_service,
    kill_quietly,
    rclpy_node,
    ros_child_env,
    ros_env,
    spin_until,
    start_python,
    stop_process,
)

# ---------------------------------------------------------------------------------------------
# (a) generated types

MSG_FIELDS = {
    "GearState": [
        ("header", "std_msgs/Header"),
        ("gear", "int8"),
        ("shift_in_progress", "boolean"),
    ],
    "MeshLoss": [
        ("sliding_w", "double"),
        ("rolling_w", "double"),
        ("total_w", "double"),
        ("min_film_parameter", "double"),
        ("mean_friction_coefficient", "double"),
    ],
    "BearingLoss": [
        ("total_w", "double"),
        ("radial_load_n", "double"),
        ("min_film_parameter", "double"),
    ],
    "HealthResidual": [
        ("header", "std_msgs/Header"),
        ("measured_loss", "double"),
        ("model_loss", "double"),
        ("residual", "double"),
        ("sigma", "double"),
        ("relative_residual", "double"),
        ("cusum_high", "double"),
        ("cusum_low", "double"),
        ("level", "uint8"),
        ("since", "double"),
    ],
    "StageLoss": [
        ("name", "string"),
        ("loaded", "boolean"),
        ("sun_planet", "gearloss_msgs/MeshLoss"),
        ("ring_planet", "gearloss_msgs/MeshLoss"),
        ("planet_bearings", "gearloss_msgs/BearingLoss"),
        ("total_w", "double"),
        ("carrier_speed", "double"),
        ("planet_speed", "double"),
    ],
    "GearTrainLoss": [
        ("header", "std_msgs/Header"),
        ("gear", "int8"),
        ("input_speed", "double"),
        ("input_torque", "double"),
        ("output_speed", "double"),
        ("output_torque", "double"),
        ("input_power", "double"),
        ("output_power", "double"),
        ("total_loss", "double"),
        ("efficiency", "double"),
        ("oil_temperature", "double"),
        ("stages", "sequence<gearloss_msgs/StageLoss>"),
        ("scope", "string"),
        ("load_dependent_loss", "double"),
        ("load_independent_loss", "double"),
        ("clutch_drag_loss", "double"),
        ("bearing_no_load_loss", "double"),
        ("seal_loss", "double"),
        ("open_elements", "sequence<string>"),
        ("open_element_slip", "sequence<double>"),
        ("open_element_drag", "sequence<double>"),
        ("open_element_loss", "sequence<double>"),
        ("iterations", "uint32"),
        ("converged", "boolean"),
        ("residual", "double"),
        ("loss_model", "string"),
        ("evaluator", "string"),
        ("valid", "boolean"),
        ("status", "string"),
        ("status_code", "uint8"),
    ],
    "LossMap": [
        ("gear", "int8"),
        ("input_speeds", "sequence<double>"),
        ("input_torques", "sequence<double>"),
        ("total_loss", "sequence<double>"),
        ("mesh_loss", "sequence<double>"),
        ("bearing_loss", "sequence<double>"),
        ("efficiency", "sequence<double>"),
        ("rows", "uint32"),
        ("cols", "uint32"),
    ],
}

SRV_REQUEST_FIELDS = [
    ("gears", "sequence<int8>"),
    ("input_speeds", "sequence<double>"),
    ("input_torques", "sequence<double>"),
    ("oil_temperature", "double"),
]
SRV_RESPONSE_FIELDS = [
    ("success", "boolean"),
    ("message", "string"),
    ("maps", "sequence<gearloss_msgs/LossMap>"),
    ("oil_temperature", "double"),
    ("loss_model", "string"),
]


def _msg_class(name: str):
    import gearloss_msgs.msg

    return getattr(gearloss_msgs.msg, name)


@pytest.mark.parametrize("name", sorted(MSG_FIELDS))
def test_message_fields_and_types(name):
    cls = _msg_class(name)
    assert list(cls.get_fields_and_field_types().items()) == MSG_FIELDS[name]
    cls()  # default-constructible


def test_service_fields_and_types():
    from gearloss_msgs.srv import ComputeLossMap

    assert list(ComputeLossMap.Request.get_fields_and_field_types().items()) == SRV_REQUEST_FIELDS
    assert list(ComputeLossMap.Response.get_fields_and_field_types().items()) == SRV_RESPONSE_FIELDS


def test_messages_plot_friendly():
    """Arrays unbounded, no fixed-size arrays, never an array of messages that contain arrays."""
    msg_dir = os.path.join(os.path.dirname(__file__), os.pardir, "msg_defs", "msg")
    defined = sorted(f[:-4] for f in os.listdir(msg_dir) if f.endswith(".msg"))
    assert defined == sorted(MSG_FIELDS), "every .msg in msg_defs/ is covered by MSG_FIELDS"

    def has_array(type_name: str) -> bool:
        return any(t.startswith("sequence<") or t.endswith("]")
                   for t in _msg_class(type_name).get_fields_and_field_types().values())

    for name in defined:
        for field, type_ in _msg_class(name).get_fields_and_field_types().items():
            assert not re.search(r"\[\d*\]$|<=|, *\d+>", type_), f"{name}.{field}: bounded/fixed array {type_}"
            m = re.fullmatch(r"sequence<gearloss_msgs/(\w+)>", type_)
            if m:
                assert not has_array(m.group(1)), f"{name}.{field}: array of {m.group(1)}, which has arrays"


# ---------------------------------------------------------------------------------------------
# the wheels' bootstrap guard (documented in ros_helpers)

_IMPORT_RCLPY = "import rclpy, os; print('LD', os.environ.get('LD_LIBRARY_PATH', ''))"


def test_bootstrap_guard_alone_breaks_rclpy():
    env = ros_child_env()
    env[BOOTSTRAP_GUARD] = "1"
    env.pop("LD_LIBRARY_PATH", None)
    proc = start_python(["-c", _IMPORT_RCLPY], env=env)
    proc.wait(timeout=30)
    out = proc.output()
    kill_quietly(proc)
    assert proc.returncode != 0 and "cannot open shared object file" in out, out


def test_child_env_lets_child_bootstrap():
    env = ros_child_env()
    assert BOOTSTRAP_GUARD not in env
    assert env["ROS_DOMAIN_ID"] == str(DOMAIN_ID) and 1 <= DOMAIN_ID <= 101
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    proc = start_python(["-c", _IMPORT_RCLPY], env=env)
    proc.wait(timeout=30)
    out = proc.output()
    kill_quietly(proc)
    assert proc.returncode == 0, out
    ld = out.split("LD ", 1)[1].strip().split(os.pathsep)
    assert any(p.endswith("ros_rclpy.libs") for p in ld), ld


# ---------------------------------------------------------------------------------------------
# (b) cross-process publish/subscribe of GearTrainLoss with nested StageLoss

TOPIC = "gearloss_env_test/losses"

PUBLISHER_CODE = textwrap.dedent(
    """
    import math, sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from gearloss_msgs.msg import GearTrainLoss, StageLoss, MeshLoss, BearingLoss

    def mesh(sl, ro, film):
        return MeshLoss(sliding_w=sl, rolling_w=ro, total_w=sl + ro, min_film_parameter=film,
                        mean_friction_coefficient=0.045)

    def main():
        rclpy.init()
        node = rclpy.create_node("gearloss_env_test_publisher")
        pub = node.create_publisher(GearTrainLoss, sys.argv[1], 10)
        msg = GearTrainLoss()
        msg.header.frame_id = "transmission"
        msg.header.stamp.sec = 1234
        msg.header.stamp.nanosec = 567
        msg.gear = -1
        msg.input_speed = 235.6
        msg.input_torque = 150.0
        msg.output_speed = -70.25
        msg.output_torque = -480.5
        msg.input_power = 35340.0
        msg.output_power = 34875.0
        msg.total_loss = 465.0
        msg.efficiency = 34875.0 / 35340.0
        msg.oil_temperature = 90.0
        msg.stages = [
            StageLoss(name="PG1", loaded=True, sun_planet=mesh(120.5, 30.25, 0.15),
                      ring_planet=mesh(60.0, 20.0, 0.3),
                      planet_bearings=BearingLoss(total_w=99.5, radial_load_n=4321.0, min_film_parameter=1.7),
                      total_w=330.25, carrier_speed=-70.25, planet_speed=310.0),
            StageLoss(name="PG2", loaded=False, sun_planet=mesh(0.0, 0.0, math.nan),
                      ring_planet=mesh(0.0, 0.0, math.nan),
                      planet_bearings=BearingLoss(total_w=0.0, radial_load_n=12.5, min_film_parameter=math.nan),
                      total_w=0.0, carrier_speed=0.0, planet_speed=0.0),
        ]
        msg.iterations = 7
        msg.converged = True
        msg.residual = 1.5e-6
        msg.loss_model = "published-physics"
        msg.valid = True
        msg.status = "ok"
        node.create_timer(0.05, lambda: pub.publish(msg))
        try:
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            rclpy.try_shutdown()

    main()
    """
)


def test_cross_process_pubsub_nested(rclpy_node, ros_env):
    from gearloss_msgs.msg import GearTrainLoss

    received = []
    rclpy_node.create_subscription(GearTrainLoss, TOPIC, received.append, 10)
    proc = start_python(["-c", PUBLISHER_CODE, TOPIC], env=ros_env)
    try:
        got = spin_until(rclpy_node, lambda: bool(received) or proc.poll() is not None, timeout=15)
        assert got and received, f"no GearTrainLoss received; publisher output:\n{proc.output()}"
    finally:
        out = stop_process(proc, check=False)
        kill_quietly(proc)
    assert proc.returncode == 0, f"publisher did not exit cleanly on SIGINT ({proc.returncode}):\n{out}"

    m = received[0]
    assert m.header.frame_id == "transmission"
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1234, 567)
    assert m.gear == -1
    assert (m.input_speed, m.input_torque, m.output_speed, m.output_torque) == (235.6, 150.0, -70.25, -480.5)
    assert (m.input_power, m.output_power, m.total_loss) == (35340.0, 34875.0, 465.0)
    assert m.efficiency == 34875.0 / 35340.0
    assert m.oil_temperature == 90.0
    assert (m.iterations, m.converged, m.residual) == (7, True, 1.5e-6)
    assert (m.loss_model, m.valid, m.status) == ("published-physics", True, "ok")

    assert [s.name for s in m.stages] == ["PG1", "PG2"]
    s1, s2 = m.stages
    assert s1.loaded is True and s2.loaded is False
    assert (s1.sun_planet.sliding_w, s1.sun_planet.rolling_w, s1.sun_planet.total_w) == (120.5, 30.25, 150.75)
    assert (s1.sun_planet.min_film_parameter, s1.sun_planet.mean_friction_coefficient) == (0.15, 0.045)
    assert (s1.ring_planet.total_w, s1.ring_planet.min_film_parameter) == (80.0, 0.3)
    assert (s1.planet_bearings.total_w, s1.planet_bearings.radial_load_n,
            s1.planet_bearings.min_film_parameter) == (99.5, 4321.0, 1.7)
    assert (s1.total_w, s1.carrier_speed, s1.planet_speed) == (330.25, -70.25, 310.0)
    assert math.isnan(s2.sun_planet.min_film_parameter)
    assert math.isnan(s2.ring_planet.min_film_parameter)
    assert math.isnan(s2.planet_bearings.min_film_parameter)
    assert s2.planet_bearings.radial_load_n == 12.5


# ---------------------------------------------------------------------------------------------
# (c) cross-process service call of ComputeLossMap

SERVICE = "gearloss_env_test/compute_loss_map"

SERVER_CODE = textwrap.dedent(
    """
    import math, sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from gearloss_msgs.msg import LossMap
    from gearloss_msgs.srv import ComputeLossMap

    def handle(request, response):
        speeds, torques = list(request.input_speeds), list(request.input_torques)
        if not speeds or not torques:
            response.success = False
            response.message = "empty speed or torque grid"
            return response
        temp = 90.0 if math.isnan(request.oil_temperature) else request.oil_temperature
        for gear in (list(request.gears) or [1, 2, 3, 4, 5, 6, 7, 8]):
            m = LossMap(gear=gear, input_speeds=speeds, input_torques=torques,
                        rows=len(speeds), cols=len(torques))
            total = [gear + w * t / 1000.0 + temp / 100.0 for w in speeds for t in torques]
            m.total_loss = total
            m.mesh_loss = [0.75 * x for x in total]
            m.bearing_loss = [0.25 * x for x in total]
            m.efficiency = [1.0 - x / (w * t) for x, (w, t) in zip(total, [(w, t) for w in speeds for t in torques])]
            response.maps.append(m)
        response.success = True
        response.message = "ok"
        return response

    def main():
        rclpy.init()
        node = rclpy.create_node("gearloss_env_test_server")
        node.create_service(ComputeLossMap, sys.argv[1], handle)
        try:
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            rclpy.try_shutdown()

    main()
    """
)


def test_cross_process_service(rclpy_node, ros_env):
    from gearloss_msgs.srv import ComputeLossMap

    proc = start_python(["-c", SERVER_CODE, SERVICE], env=ros_env)
    try:
        client = rclpy_node.create_client(ComputeLossMap, SERVICE)
        assert spin_until(rclpy_node, lambda: client.service_is_ready() or proc.poll() is not None, timeout=15) \
            and client.service_is_ready(), f"service not available; server output:\n{proc.output()}"

        speeds, torques = [100.0, 200.0], [10.0, 20.0, 30.0]
        req = ComputeLossMap.Request(gears=[2, -1], input_speeds=speeds, input_torques=torques,
                                     oil_temperature=40.0)
        resp = call_service(rclpy_node, client, req)

        bad = call_service(rclpy_node, client, ComputeLossMap.Request(
            input_speeds=[], input_torques=[1.0], oil_temperature=math.nan))
        default = call_service(rclpy_node, client, ComputeLossMap.Request(
            input_speeds=[100.0], input_torques=[10.0], oil_temperature=math.nan))
    finally:
        out = stop_process(proc, check=False)
        kill_quietly(proc)
    assert proc.returncode == 0, f"server did not exit cleanly on SIGINT ({proc.returncode}):\n{out}"

    assert resp.success is True and resp.message == "ok"
    assert [m.gear for m in resp.maps] == [2, -1]
    for m in resp.maps:
        assert (m.rows, m.cols) == (2, 3)
        assert list(m.input_speeds) == speeds and list(m.input_torques) == torques
        assert len(m.total_loss) == len(m.mesh_loss) == len(m.bearing_loss) == len(m.efficiency) == 6
        for i, w in enumerate(speeds):
            for j, t in enumerate(torques):
                k = i * m.cols + j  # row-major speed x torque
                expected = m.gear + w * t / 1000.0 + 0.4
                assert m.total_loss[k] == pytest.approx(expected, rel=1e-15)
                assert m.mesh_loss[k] + m.bearing_loss[k] == pytest.approx(expected, rel=1e-12)
                assert m.efficiency[k] == pytest.approx(1.0 - expected / (w * t), rel=1e-12)

    assert bad.success is False and "empty" in bad.message and len(bad.maps) == 0
    assert default.success is True
    assert [m.gear for m in default.maps] == list(range(1, 9))  # empty gears: all forward
    assert default.maps[0].total_loss[0] == pytest.approx(1 + 1.0 + 0.9)  # NaN temperature: server default


def test_status_code_constants_match_the_message():
    """gearloss_ros.loss_message mirrors GearTrainLoss.STATUS_* (used where rclpy is absent)."""
    from gearloss_msgs.msg import GearTrainLoss

    from gearloss_ros import loss_message

    names = [n for n in dir(loss_message) if n.startswith("STATUS_")]
    assert len(names) == 10
    for n in names:
        assert getattr(GearTrainLoss, n) == getattr(loss_message, n), n
