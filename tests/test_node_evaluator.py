"""The node's ``evaluator`` parameter over real DDS (node in its own process, inputs and the
reference values in this one).

* ``table`` (default): every field of a GearTrainLoss equals the core's
  :class:`~gearloss_core.evaluation.evaluators.TableEvaluator` for the same sample, evaluated here from
  the session's cached table (``table_model``, tests/conftest.py; the node loads the same file,
  it never builds one); ``evaluator`` says "table".
* outside the table's domain (oil colder than its 20 °C, torque above its 500 N·m, both inside
  the transmission's limits) the exact solver answers, equal to ``TransmissionModel.solve``,
  and the message says "exact".
* ``exact``: equal to ``TransmissionModel.solve`` (:func:`gearloss_ros.loss_message.loss_fields`)
  field by field.
* a burst of several hundred samples published at once: every one answered, in order, valid,
  with the values of one vectorised TableEvaluator call here, and one health residual each.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ros_helpers import kill_quietly, ros_context, ros_env, start_node, stop_process  # noqa: F401
from ros_helpers import wait_for_output
from test_monitor_node import (EXACT, MODULE, Client, assert_fields_equal, expected_fields,
                               msg_to_dict, values)

REL = 1e-9

#: gear, input speed rad/s, input torque N*m, oil °C: drive, coast, reverse, low and high gears,
#: all inside the table's domain
TABLE_CASES = [(3, 200.0, 150.0, 80.0), (1, 100.0, 300.0, 60.0), (8, 600.0, 100.0, 95.0),
               (-1, 80.0, 200.0, 70.0), (4, 300.0, -80.0, 85.0), (6, 450.0, 20.0, 40.0)]


@pytest.fixture(scope="module")
def core():
    from gearloss_core.chain import TransmissionModel

    return TransmissionModel(None, "ehl")


def _start(ns, *args):
    proc = start_node(MODULE, ros_args=["-r", f"__ns:={ns}", "-p", "gear_timeout_s:=5.0",
                                        "-p", "diagnostics_period_s:=0.25", *args])
    return proc


@pytest.fixture(scope="module")
def table_node(ros_env, ros_context, table_model):
    proc = _start("/tab")
    c = None
    try:
        out = wait_for_output(proc, "publishing", timeout=120)
        c = Client(ros_context, ns="/tab")
        c.wait_connected()
        yield proc, c, out
    finally:
        if c is not None:
            c.close()
        kill_quietly(proc)


def expected_table_fields(table_model, gear, w, t, temp):
    """The GearTrainLoss fields of one sample from the core's TableEvaluator (by component name;
    the bundled 8-speed has one sun-planet and one ring-planet mesh per stage)."""
    out = table_model.evaluator.evaluate([gear], [w], [t], [temp])
    return fields_of(out, 0, table_model)


def fields_of(out, i, model):
    lay = out.layout
    assert all(k == ("sun_planet", "ring_planet") for k in lay.mesh_kinds)

    def comp(name):
        return float(out.component(name)[i])

    stages = []
    for s, st in enumerate(lay.stages):
        mesh = {kind: {"sliding_w": comp(f"{st}.{kind}.sliding"),
                       "rolling_w": comp(f"{st}.{kind}.rolling"),
                       "total_w": comp(f"{st}.{kind}.sliding") + comp(f"{st}.{kind}.rolling"),
                       "min_film_parameter": comp(f"{st}.{kind}.min_film_parameter"),
                       "mean_friction_coefficient": comp(f"{st}.{kind}.mean_friction_coefficient")}
                for kind in ("sun_planet", "ring_planet")}
        stages.append({
            "name": st, "loaded": bool(out.loaded[i, s]), **mesh,
            "planet_bearings": {"total_w": comp(f"{st}.bearings"),
                                "radial_load_n": comp(f"{st}.bearings.radial_load_n"),
                                "min_film_parameter": comp(f"{st}.bearings.min_film_parameter")},
            "total_w": sum(mesh[k]["total_w"] for k in mesh) + comp(f"{st}.bearings"),
            "carrier_speed": float(out.carrier_speed[i, s]),
            "planet_speed": float(out.planet_speed[i, s])})
    opened = out.open_elements(i)
    cols = [lay.open_elements.index(e) for e in opened]
    out.min_power_for_efficiency = model.limits.min_power_for_efficiency
    return {
        "gear": int(out.gear[i]), "scope": model.scope,
        "input_speed": float(out.input_speed[i]), "input_torque": float(out.input_torque[i]),
        "output_speed": float(out.output_speed[i]), "output_torque": float(out.output_torque[i]),
        "input_power": float(out.input_power[i]), "output_power": float(out.output_power[i]),
        "total_loss": float(out.total_loss[i]), "efficiency": float(out.efficiency[i]),
        "oil_temperature": float(out.oil_temperature_c[i]), "stages": stages,
        "load_dependent_loss": float(out.load_dependent_loss[i]),
        "load_independent_loss": float(out.load_independent_loss[i]),
        "clutch_drag_loss": float(out.clutch_drag_loss[i]),
        "bearing_no_load_loss": float(out.bearing_no_load_loss[i]),
        "seal_loss": float(out.seal_loss[i]),
        "open_elements": opened,
        "open_element_slip": [float(out.element_slip[i, k]) for k in cols],
        "open_element_drag": [float(out.element_drag[i, k]) for k in cols],
        "open_element_loss": [float(out.element_loss[i, k]) for k in cols],
        "iterations": int(out.iterations[i]), "converged": bool(out.converged[i]),
        "residual": float(out.residual[i]), "loss_model": out.loss_model,
        "evaluator": str(out.evaluator[i]), "valid": True, "status": "ok", "status_code": 0,
    }


def test_node_loads_the_session_table(table_node, table_model):
    """The node found the session's table (GEARLOSS_CACHE_DIR) and says where; it built none."""
    proc, c, out = table_node
    from gearloss_core.evaluation import tablecache

    path = tablecache.table_path(table_model, tablecache.default_domain(table_model))
    assert path.is_file()
    assert f"loss table loaded from {path}" in out, out
    assert "building the loss table" not in out, out


def test_table_answers_equal_the_core_table_evaluator(table_node, table_model, core):
    proc, c, _ = table_node
    for gear, w, t, temp in TABLE_CASES:
        c.set_state(gear=gear, temp=temp)
        out = c.sample(w, t)
        assert out.valid and out.status == "ok", out.status
        exp = expected_table_fields(table_model, gear, w, t, temp)
        assert exp["evaluator"] == "table"
        assert_fields_equal(msg_to_dict(out), exp, f"gear {gear} {w} rad/s {t} N*m")
        # a real loss: energy balance, and within the table's accuracy of the exact solver
        assert out.input_power - out.output_power == pytest.approx(out.total_loss, rel=1e-9)
        ref = float(core.solve(gear, w, t, oil_temperature_c=temp).total_loss[0])
        assert out.total_loss == pytest.approx(ref, rel=0.015)
    c.spin_for(0.6)
    solver = [values(s) for _, s in c.statuses("solver")]
    assert any(v["evaluator"] == "table" and int(v["answered by the table"]) > 0
               for v in solver), solver


@pytest.mark.parametrize("gear, w, t, temp", [(3, 2000 * math.pi / 30, 150.0, 10.0),
                                              (2, 150.0, 600.0, 80.0)])
def test_outside_the_table_domain_the_exact_solver_answers(table_node, table_model, core,
                                                           gear, w, t, temp):
    proc, c, _ = table_node
    assert not table_model.evaluator.table.covers(gear, [w], [t], [temp])[0]
    c.set_state(gear=gear, temp=temp)
    out = c.sample(w, t)
    assert out.valid and out.evaluator == "exact", (out.status, out.evaluator)
    assert_fields_equal(msg_to_dict(out), expected_fields(core, gear, w, t, temp))


def test_compute_loss_map_uses_the_table(table_node, table_model):
    proc, c, _ = table_node
    speeds, torques = [100.0, 300.0], [-50.0, 120.0, 600.0]   # 600 N*m: outside the table
    res = c.call_map([3], speeds, torques, 70.0)
    assert res.success, res.message
    exp = table_model.loss_map(3, speeds, torques, oil_temperature_c=70.0)
    assert exp.evaluators == {"table", "exact"}
    for f in ("total_loss", "mesh_loss", "bearing_loss", "efficiency"):
        assert_fields_equal(list(getattr(res.maps[0], f)),
                            [float(x) for x in getattr(exp, f).ravel()], f)
    assert "evaluator exact 2 points, table 4 points" in res.message, res.message


def test_exact_evaluator_equals_solve(ros_env, ros_context, core):
    proc = _start("/ex", *EXACT)
    c = None
    try:
        c = Client(ros_context, ns="/ex")
        c.wait_connected()
        for gear, w, t, temp in TABLE_CASES[:5]:
            c.set_state(gear=gear, temp=temp)
            out = c.sample(w, t)
            exp = expected_fields(core, gear, w, t, temp)
            assert exp["evaluator"] == "exact"
            assert_fields_equal(msg_to_dict(out), exp, f"gear {gear} {w} rad/s {t} N*m")
        text = stop_process(proc)
        assert "evaluator 'exact'" in text and "loss table" not in text, text
    finally:
        if c is not None:
            c.close()
        kill_quietly(proc)


def test_bad_evaluator_is_a_clear_error(ros_env):
    proc = _start("/bad_ev", "-p", "evaluator:=spline")
    try:
        proc.wait(timeout=60)
    finally:
        text = stop_process(proc, check=False)
    assert proc.returncode == 1, text
    assert "unknown evaluator 'spline'" in text and "Traceback" not in text, text


def test_burst_all_answered_in_order(table_node, table_model):
    """Several hundred samples published at once (queued in the node's subscription): every
    one answered, in order, valid, equal to one vectorised TableEvaluator call here; and one
    health residual per computed sample (the JointStates carry the output shaft). Bad samples
    in the batch (NaN torque, joint missing) are answered invalid without touching the others."""
    from gearloss_msgs.msg import GearTrainLoss, HealthResidual
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    proc, c, _ = table_node
    n = 400
    deep = QoSProfile(depth=2 * n, reliability=ReliabilityPolicy.RELIABLE)
    pub = c.node.create_publisher(JointState, "/tab/input_shaft", deep)
    got, health = [], []
    c.node.create_subscription(GearTrainLoss, "/tab/losses", got.append, deep)
    c.node.create_subscription(HealthResidual, "/tab/health_residual", health.append, deep)
    assert c.spin_until(lambda: pub.get_subscription_count() > 0
                        and c.node.count_publishers("/tab/health_residual") > 0, 10.0)
    c.spin_for(0.5)
    c.set_state(gear=5, temp=75.0)
    k = np.arange(n)
    w = 200.0 + 0.5 * k
    t = 50.0 + 200.0 * np.sin(0.05 * k)       # drive and coast
    w_out, t_out = w / 1.0, t * 0.9           # any measured output shaft: health inputs
    t0 = c.now_ns()
    stamps = [t0 + 1000 * int(i) for i in k]
    bad_torque = set(range(17, n, 50))       # NaN torque: invalid input, the rest unaffected
    no_joint = set(range(40, n, 77)) - bad_torque   # the joint missing
    msgs = []
    for i in range(n):
        m = JointState(name=["turbine" if i in no_joint else "input_shaft", "output_shaft"],
                       velocity=[w[i], w_out[i]],
                       effort=[math.nan if i in bad_torque else t[i], t_out[i]])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamps[i], 10**9)
        msgs.append(m)
    got.clear()
    health.clear()
    for m in msgs:   # at once: faster than the node answers, so they queue
        pub.publish(m)
    good = np.array([i not in bad_torque | no_joint for i in range(n)])
    assert c.spin_until(lambda: len(got) >= n and len(health) >= good.sum(), 60.0), \
        (len(got), len(health))
    c.spin_for(0.3)
    assert len(got) == n and len(health) == good.sum()
    key = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert key == stamps, "answered out of order"
    assert [h.header.stamp.sec * 10**9 + h.header.stamp.nanosec
            for h in health] == [s for s, ok in zip(stamps, good) if ok]
    for i, m in enumerate(got):
        if i in bad_torque:
            assert not m.valid and "not finite" in m.status and m.evaluator == "", m.status
        elif i in no_joint:
            assert not m.valid and "joint 'input_shaft' not in" in m.status, m.status
        else:
            assert m.valid and m.evaluator == "table", (i, m.status)
    ref = table_model.evaluator.evaluate(np.full(n, 5), w, t, np.full(n, 75.0))
    for i in (0, 1, n // 3, n // 2, n - 1):
        assert good[i]
        assert_fields_equal(msg_to_dict(got[i]), fields_of(ref, i, table_model), f"sample {i}")
    np.testing.assert_allclose([m.total_loss for m, ok in zip(got, good) if ok],
                               ref.total_loss[good], rtol=REL)
    np.testing.assert_allclose([m.output_torque for m, ok in zip(got, good) if ok],
                               ref.output_torque[good], rtol=REL)
    np.testing.assert_allclose([h.model_loss for h in health], ref.total_loss[good], rtol=REL)
    measured = (w * t - w_out * t_out)[good]
    np.testing.assert_allclose([h.measured_loss for h in health], measured, rtol=REL)


@pytest.mark.parametrize("name", ["zf8hp70", "zf6hp26", "ford_aod", "ford_6f35", "thm440t4",
                                  "torqueflite", "ford_10r80"])
def test_sample_fields_equal_loss_fields_for_the_exact_evaluator(name):
    """The node's mapping of an evaluator result (loss_message.batch_columns/batch_fields)
    gives, for the exact evaluator, the fields of loss_fields(TransmissionModel.solve) (the
    other code path): every bundled transmission (compound stages, one-way clutches that
    freewheel in coast, open clutches), every numbered gear, drive, coast and standstill."""
    from gearloss_core.chain import TransmissionModel
    from gearloss_ros.loss_message import loss_fields, batch_columns, batch_fields

    model = TransmissionModel(name, "ehl")
    w = np.array([150.0, 300.0, 0.0, 420.0])
    t = np.array([120.0, -60.0, 80.0, 5.0])
    temp = np.array([70.0, 90.0, 60.0, 110.0])
    freewheeling = 0
    for gear in model.transmission.numbered_gears:
        out = model.exact.evaluate(np.full(w.size, gear), w, t, temp)
        out.min_power_for_efficiency = model.limits.min_power_for_efficiency
        cols = batch_columns(out, model.scope)
        res = model.solve(gear, w, t, oil_temperature_c=temp)
        for i in range(w.size):
            exp = loss_fields(res, i)
            freewheeling += exp["status"] != "ok"
            assert_fields_equal(batch_fields(cols, i), exp, f"{name} gear {gear} point {i}")
    if any(model.train(g).one_way_all for g in model.transmission.numbered_gears):
        assert freewheeling, "no freewheeling sample checked"


def test_a_raising_sample_does_not_take_its_batch(ros_env, table_model, monkeypatch):
    """The safety net of the vectorised path (in this process, real rclpy, no DDS): when the
    evaluation of a batch raises because of one sample, each sample is evaluated alone; that
    one is answered "solver error", the others get their losses, in order, and the solver
    diagnostic counts the error."""
    import rclpy
    from gearloss_msgs.msg import GearState
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState, Temperature

    from gearloss_ros.monitor_node import GearLossMonitor
    from ros_helpers import DOMAIN_ID

    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    node = GearLossMonitor(context=ctx, namespace="/net",
                           parameter_overrides=[Parameter("diagnostics_period_s", value=60.0)])
    try:
        from gearloss_msgs.msg import GearTrainLoss
        from rclpy.serialization import deserialize_message

        published = []
        # computed samples go out as serialized bytes, the others as filled messages
        monkeypatch.setattr(node._losses_pub, "publish", lambda m: published.append(msg_to_dict(
            deserialize_message(m, GearTrainLoss) if isinstance(m, bytes) else m)))
        evaluate = node._evaluator.evaluate

        def fragile(gears, speeds, torques, temps, valid=None):
            if np.any(np.asarray(speeds) == 123.0):
                raise ArithmeticError("bad sample 123 rad/s")
            return evaluate(gears, speeds, torques, temps, valid)

        monkeypatch.setattr(node._evaluator, "evaluate", fragile)
        now = node.get_clock().now().nanoseconds

        def stamped(m, ns):
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(ns), 10**9)
            return m

        node._gear = stamped(GearState(gear=3), now)
        node._temperature = stamped(Temperature(temperature=80.0), now)
        speeds = [200.0, 123.0, 250.0, 300.0]
        node._answer([stamped(JointState(name=["input_shaft"], velocity=[w], effort=[100.0]),
                              now + k) for k, w in enumerate(speeds)])
        assert [p["header"]["stamp"]["nanosec"] for p in published] == \
            [(now + k) % 10**9 for k in range(4)]
        assert [p["valid"] for p in published] == [True, False, True, True]
        assert published[1]["status"] == "solver error: bad sample 123 rad/s"
        assert published[1]["status_code"] == 9
        ref = table_model.evaluator.evaluate([3, 3, 3], [200.0, 250.0, 300.0], [100.0] * 3,
                                             [80.0] * 3)
        for p, i in zip((published[0], published[2], published[3]), range(3)):
            assert_fields_equal(p, fields_of(ref, i, table_model))
        assert node._counters.solver_errors == 1
    finally:
        node.map_server.destroy_node()
        node.destroy_node()
        ctx.try_shutdown()


def test_serialized_batch_equals_filled_messages(table_model):
    """The node publishes a batch's computed samples as CDR bytes from one serialization
    (publishing.LossSerializer); decoded by rclpy they are the messages the filled path
    (loss_message.batch_fields, one message per sample) gives — exactly, every field — and the
    core's result by component name (fields_of, rel 1e-9). A serializer whose bytes are not
    rclpy's for the installed type is refused."""
    from gearloss_msgs.msg import GearTrainLoss
    from rclpy.serialization import deserialize_message

    from gearloss_ros import loss_message as lm
    from gearloss_ros.monitor_node import _MSG_CLASSES
    from gearloss_ros.publishing import LossSerializer

    ser, why = LossSerializer.create(GearTrainLoss, _MSG_CLASSES.__getitem__)
    assert ser is not None, why
    n = 25
    k = np.arange(n)
    w, t = 150.0 + 8.0 * k, -120.0 + 18.0 * k
    res = table_model.evaluator.evaluate(np.full(n, 3), w, t, np.full(n, 80.0))
    assert res.valid.all() and (res.evaluator == "table").all()
    opened = np.flatnonzero(~np.isnan(res.element_slip[0])).tolist()
    assert opened and (~np.isnan(res.element_slip) == ~np.isnan(res.element_slip[0])).all()
    cols = lm.take_columns(lm.sample_columns(res, scope=table_model.scope), k, n, opened)
    cols.update(status="ok", status_code=lm.STATUS_OK, evaluator="table")
    stamps = 1_700_000_000 * 10**9 + 1_000_000 * k
    cols["header"] = {"stamp": {"sec": (stamps // 10**9).astype(np.int32),
                                "nanosec": (stamps % 10**9).astype(np.uint32)},
                      "frame_id": "turbine"}
    datas = ser.serialize(cols, n)
    filled = lm.batch_columns(res, table_model.scope)
    for i, data in enumerate(datas):
        got = msg_to_dict(deserialize_message(data, GearTrainLoss))
        assert got["header"] == {"stamp": {"sec": int(stamps[i] // 10**9),
                                           "nanosec": int(stamps[i] % 10**9)},
                                 "frame_id": "turbine"}
        assert_fields_equal(got, lm.batch_fields(filled, i), f"sample {i}", rel=0.0,
                            abs_tol=0.0)
        assert_fields_equal(got, fields_of(res, i, table_model), f"sample {i}", rel=REL)

    from gearloss_msgs.msg import HealthResidual

    refused, reason = LossSerializer.create(HealthResidual, _MSG_CLASSES.__getitem__)
    assert refused is None and reason


def test_template_bytes_equal_the_serializer_of_each_group(table_model):
    """The node's batches are serialized from a byte layout laid out once per group key
    (cdr_columns.Template): for a group laid out from other samples (other numbers, another
    batch size), the bytes equal those cdr_columns.serialize lays out for the group itself —
    for a batch, a single sample, and a column message with numbers shared by the group.
    A column of the wrong length is refused with the field's name."""
    from gearloss_ros import bagio
    from gearloss_ros import loss_message as lm
    from gearloss_ros.cdr_columns import Template, serialize

    ts = bagio.typestore()
    n = 12
    k = np.arange(n)
    res = table_model.evaluator.evaluate(np.full(n, 5), 120.0 + 15.0 * k, 40.0 + 25.0 * k,
                                         np.full(n, 70.0))
    assert res.valid.all()
    opened = np.flatnonzero(~np.isnan(res.element_slip[0])).tolist()
    columns = lm.sample_columns(res, scope=table_model.scope)

    def group(rows):
        cols = lm.take_columns(columns, rows, n, opened)
        cols.update(status="ok", status_code=lm.STATUS_OK, evaluator="table")
        cols["header"] = {"stamp": {"sec": (1000 + rows).astype(np.int32),
                                    "nanosec": (7 * rows).astype(np.uint32)}, "frame_id": "in"}
        return cols

    template = Template(ts, bagio.LOSS_TYPE, group(np.array([3, 1, 4])))
    for rows in (np.arange(n), np.array([7]), np.array([11, 0])):
        cols = group(rows)
        expected = serialize(ts, bagio.LOSS_TYPE, cols, rows.size)
        got = template.write(cols, rows.size)
        assert got.shape == expected.shape
        assert got.tobytes() == expected.tobytes(), rows
    # a number shared by the group (a scalar in the column message) is written, not frozen
    cols = group(np.arange(n))
    cols["residual"] = 0.125
    cols["stages"][0]["total_w"] = 3.5
    assert (template.write(cols, n).tobytes()
            == serialize(ts, bagio.LOSS_TYPE, cols, n).tobytes())
    cols["total_loss"] = np.zeros(n + 1)
    with pytest.raises(ValueError, match="total_loss"):
        template.write(cols, n)


def test_interrupt_during_a_table_build(ros_env, tmp_path):
    """SIGINT while the node builds its loss table (an empty cache directory): the node leaves
    the build and exits cleanly and at once, its worker processes with it (they are forked
    from a process where rclpy handles SIGTERM: a worker that kept that handler outlived the
    pool's terminate, and the node waited for it forever), and no table file is left."""
    from ros_helpers import ros_child_env

    env = ros_child_env()
    env["GEARLOSS_CACHE_DIR"] = str(tmp_path)
    proc = start_node(MODULE, ros_args=["-r", "__ns:=/build_int"], env=env)
    try:
        wait_for_output(proc, "loss table [", timeout=60)   # the workers have started
        out = stop_process(proc, timeout=15)
    finally:
        kill_quietly(proc)
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    assert not any(tmp_path.iterdir()), sorted(p.name for p in tmp_path.iterdir())
