"""The managed node ``gearloss_monitor_lifecycle`` driven through the ``lifecycle_msgs`` services
from this process (REP 2002): the node runs in its own process, over real DDS.

Each state is checked from outside by what exists on the graph (publishers of ``losses``,
subscriptions of the inputs, the ``compute_loss_map`` service) and by what the node does (losses
for a sample, equal to the core's, only while active).
"""

from __future__ import annotations

import time

import pytest

from ros_helpers import (  # noqa: F401  (fixtures are used by name)
    DOMAIN_ID, kill_quietly, ros_context, ros_env, start_node, stop_process, wait_for_output,
)

MODULE = "gearloss_ros.lifecycle_node"
NODE = "gearloss_monitor"


class Lifecycle:
    """Client of the node's lifecycle services and its transition events."""

    def __init__(self, client, ns: str):
        from lifecycle_msgs.msg import TransitionEvent
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

        node = client.node
        self.client = client
        self.change = node.create_client(ChangeState, f"{ns}/{NODE}/change_state")
        self.get = node.create_client(GetState, f"{ns}/{NODE}/get_state")
        self.available = node.create_client(GetAvailableTransitions,
                                            f"{ns}/{NODE}/get_available_transitions")
        self.events: list = []
        node.create_subscription(TransitionEvent, f"{ns}/{NODE}/transition_event",
                                 self.events.append, 20)
        self._ChangeState, self._GetState = ChangeState, GetState
        self._GetAvailableTransitions = GetAvailableTransitions
        assert client.spin_until(lambda: self.change.service_is_ready()
                                 and self.get.service_is_ready(), 30), "lifecycle services missing"

    def _call(self, cli, req, timeout=30.0):
        fut = cli.call_async(req)
        assert self.client.spin_until(fut.done, timeout), "lifecycle service timed out"
        return fut.result()

    def state(self) -> str:
        return self._call(self.get, self._GetState.Request()).current_state.label

    def transition(self, label: str) -> bool:
        from lifecycle_msgs.msg import Transition

        ids = {"configure": Transition.TRANSITION_CONFIGURE,
               "cleanup": Transition.TRANSITION_CLEANUP,
               "activate": Transition.TRANSITION_ACTIVATE,
               "deactivate": Transition.TRANSITION_DEACTIVATE}
        req = self._ChangeState.Request()
        if label.startswith("shutdown"):
            # the shutdown transition's id depends on the state it starts from
            options = self._call(self.available, self._GetAvailableTransitions.Request())
            req.transition.id = next(t.transition.id for t in options.available_transitions
                                     if t.transition.label == "shutdown")
        else:
            req.transition.id = ids[label]
        return bool(self._call(self.change, req).success)


def graph(client, ns):
    node = client.node
    return {"losses publishers": node.count_publishers(f"{ns}/losses"),
            "input_shaft subscriptions": node.count_subscribers(f"{ns}/input_shaft"),
            "gear subscriptions": node.count_subscribers(f"{ns}/gear"),
            "map service": client.map_client.service_is_ready()}


def wait_graph(client, ns, expected, timeout=15.0):
    ok = client.spin_until(lambda: all(graph(client, ns)[k] == v for k, v in expected.items()),
                           timeout)
    assert ok, f"graph {graph(client, ns)} != expected {expected}"


def no_loss_for_sample(client, speed, torque, wait=1.0) -> bool:
    before = len(client.losses)
    m = client._JointState(name=["input_shaft"], velocity=[float(speed)], effort=[float(torque)])
    client._stamp(m, time.time_ns())
    client.shaft.publish(m)
    client.spin_for(wait)
    return len(client.losses) == before


def test_lifecycle_transitions_from_another_process(ros_context):
    from test_monitor_node import EXACT, Client, assert_fields_equal, expected_fields, msg_to_dict

    from gearloss_core.chain import TransmissionModel
    from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL

    ns = "/managed"
    proc = start_node(MODULE, ros_args=[*EXACT, "-r", f"__ns:={ns}", "-p", "gear_timeout_s:=5.0",
                                        "-p", "diagnostics_period_s:=0.25"])
    client = None
    try:
        wait_for_output(proc, "unconfigured", timeout=60)
        client = Client(ros_context, ns=ns)
        lc = Lifecycle(client, ns)
        assert lc.state() == "unconfigured"
        wait_graph(client, ns, {"losses publishers": 0, "input_shaft subscriptions": 0,
                                "map service": False}, timeout=2.0)

        assert lc.transition("configure")
        assert lc.state() == "inactive"
        # publishers exist (inactive), nothing subscribed or served, nothing answered
        wait_graph(client, ns, {"losses publishers": 1, "input_shaft subscriptions": 0,
                                "map service": False})
        assert no_loss_for_sample(client, 200.0, 100.0)

        assert lc.transition("activate")
        assert lc.state() == "active"
        client.wait_connected()
        # positive control: the probe that saw no loss while inactive sees one now
        assert not no_loss_for_sample(client, 200.0, 100.0)
        core = TransmissionModel(None, DEFAULT_LOSS_MODEL)
        client.set_state(gear=3, temp=80.0)
        out = client.sample(210.0, 130.0)
        assert out.valid, out.status
        assert_fields_equal(msg_to_dict(out), expected_fields(core, 3, 210.0, 130.0, 80.0))
        reply = client.call_map([5], [200.0], [100.0, 150.0])
        assert reply.success, reply.message
        assert client.spin_until(lambda: client.statuses("inputs"), 5), "no diagnostics"

        assert lc.transition("deactivate")
        assert lc.state() == "inactive"
        wait_graph(client, ns, {"losses publishers": 1, "input_shaft subscriptions": 0,
                                "gear subscriptions": 0, "map service": False})
        assert no_loss_for_sample(client, 200.0, 100.0)
        n_diag = len(client.diagnostics)
        client.spin_for(1.0)   # the diagnostics timer is stopped as well
        assert len(client.diagnostics) == n_diag

        # active again: the latest inputs were forgotten, so a sample before new inputs is
        # invalid; after them it is valid again
        assert lc.transition("activate")
        client.wait_connected(handshake=False)   # no state sent: the node must have none
        assert client.sample(200.0, 100.0).valid is False
        client.set_state(gear=2, temp=70.0)
        out = client.sample(180.0, 90.0)
        assert out.valid, out.status
        assert_fields_equal(msg_to_dict(out), expected_fields(core, 2, 180.0, 90.0, 70.0))

        assert lc.transition("deactivate") and lc.transition("cleanup")
        assert lc.state() == "unconfigured"
        wait_graph(client, ns, {"losses publishers": 0, "input_shaft subscriptions": 0,
                                "map service": False})
        # configure again after cleanup
        assert lc.transition("configure") and lc.state() == "inactive"
        assert lc.transition("shutdown")
        assert lc.state() == "finalized"
        wait_graph(client, ns, {"losses publishers": 0, "input_shaft subscriptions": 0})

        client.spin_for(0.3)
        labels = [(e.start_state.label, e.goal_state.label) for e in lc.events]
        for step in [("configuring", "inactive"), ("activating", "active"),
                     ("deactivating", "inactive"), ("cleaningup", "unconfigured"),
                     ("shuttingdown", "finalized")]:
            assert step in labels, (step, labels)
        client.close()
        client = None
        stop_process(proc)
    finally:
        if client is not None:
            client.close()
        kill_quietly(proc)


def test_configure_fails_on_a_bad_transmission_file(ros_context, tmp_path):
    from test_monitor_node import Client

    ns = "/managed_bad"
    bad = tmp_path / "bad.toml"
    bad.write_text("[transmission]\nname = 'x'\n")
    proc = start_node(MODULE, ros_args=["-r", f"__ns:={ns}", "-p", f"transmission_file:={bad}"])
    client = None
    try:
        wait_for_output(proc, "unconfigured", timeout=60)
        client = Client(ros_context, ns=ns)
        lc = Lifecycle(client, ns)
        assert lc.transition("configure") is False
        assert lc.state() == "unconfigured"      # REP 2002: a failed configure goes back
        out = wait_for_output(proc, "configure failed", timeout=10)
        assert str(bad) in out or "bad.toml" in out
        wait_graph(client, ns, {"losses publishers": 0, "map service": False}, timeout=2.0)
        client.close()
        client = None
        stop_process(proc)
    finally:
        if client is not None:
            client.close()
        kill_quietly(proc)
