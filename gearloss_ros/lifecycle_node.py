"""Managed (lifecycle) variant of ``gearloss_monitor`` (REP 2002, ``rclpy.lifecycle``).

Executable ``gearloss_monitor_lifecycle`` (``gearloss-monitor-lifecycle`` from pip). Same
parameters, topics, service, QoS and diagnostics as :mod:`gearloss_ros.monitor_node`, whose pieces
it runs in the lifecycle transitions instead of at construction:

============  ==========================================================================
state         what exists
============  ==========================================================================
unconfigured  the read-only parameters (``transmission_file``, ``loss_model``, the input
              types, ...: set them at start) and the lifecycle services; no transmission
              loaded, nothing published or served
configure     loads the transmission and the loss table (parameter ``evaluator``; built and
              cached if missing), builds the evaluators (every gear's train), declares
              the run-time parameters (their ranges end at the transmission's limits),
              creates the ``losses`` and ``/diagnostics`` publishers (inactive). A bad transmission
              file or parameter fails the transition: the node stays unconfigured and
              logs why
inactive      nothing subscribed, published or served
activate      subscribes the inputs, serves ``compute_loss_map``, starts the diagnostics
              timer and activates the publishers
active        computes and publishes losses, as the plain node
deactivate    back to inactive: subscriptions, service and timer removed, publishers
              deactivated; the input state (latest gear, oil temperature) is forgotten
cleanup       back to unconfigured: publishers destroyed, transmission released
shutdown      from any state: everything released (finalized)
============  ==========================================================================

An exception inside a transition leads to ``on_error``, which releases everything and returns
SUCCESS (the node goes to unconfigured and can be configured again).
"""

from __future__ import annotations

import gc
import sys

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from gearloss_core.gearbox.transmission import TransmissionError

from . import monitor_node
from .monitor_node import NODE_NAME, GearLossMonitor

EXECUTABLE = "gearloss_monitor_lifecycle"


class ManagedGearLossMonitor(GearLossMonitor, LifecycleNode):
    """``gearloss_monitor`` as a lifecycle node: the monitor's steps run in the transitions."""

    def __init__(self, **kwargs):
        # Not GearLossMonitor.__init__: that would configure and activate at construction.
        LifecycleNode.__init__(self, NODE_NAME, **kwargs)
        self._declare_model_parameters()   # the rest needs the transmission's limits: configure
        self._create_map_server()   # the helper node exists from the start (main() spins it)
        self._configured = False
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._parameters_changed)
        self.get_logger().info("unconfigured (lifecycle node: configure, then activate)")

    # The monitor publishes through _publisher(): here lifecycle publishers, which publish only
    # while the node is active.
    def _publisher(self, msg_type, topic, qos):
        return self.create_lifecycle_publisher(msg_type, topic, qos)

    def _parameters_changed(self, params) -> None:
        if self._configured:   # before configure there is no configuration to refresh
            super()._parameters_changed(params)

    # ------------------------------------------------------------------ transitions
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._configure()
        except (ValueError, OSError, TransmissionError) as exc:
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._create_publishers()
        self._configured = True
        self._log_started()
        monitor_node.freeze_configured_objects()
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._create_inputs()
        return super().on_activate(state)   # activates the lifecycle publishers

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_inputs()
        self._gear = self._temperature = None
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"error in state {state.label}: releasing everything")
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        """Whatever configure and activate created, gone (safe in any state)."""
        self._destroy_inputs()
        for name in ("_losses_pub", "_health_pub", "_diag_pub"):
            pub = getattr(self, name, None)
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
                setattr(self, name, None)
        self._model = self._map_model = None
        self._evaluator = self._map_evaluator = None   # the loss table goes with them
        self._configured = False
        gc.unfreeze()   # the released configuration can be collected (see on_configure)

    def _destroy_inputs(self) -> None:
        if self._configured:
            super()._destroy_inputs()


def main(args=None) -> int:
    """Entry point of ``gearloss_monitor_lifecycle``; returns the exit code."""
    return monitor_node.main(args, node_class=ManagedGearLossMonitor)


if __name__ == "__main__":
    sys.exit(main())
