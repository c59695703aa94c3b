"""ROS 2 node ``gearloss_monitor``: live power-loss breakdown of the transmission.

Subscribes (types by parameter and QoS: gearloss_ros.node_inputs; measurements best effort,
matching reliable and best-effort publishers, the shaft samples queued up to 1000; the gear
reliable and transient local)
  ``input_shaft``      sensor_msgs/JointState  speed = velocity[i], torque = effort[i] of the joint
                       named by the parameter ``joint_name``
  ``gear``             gearloss_msgs/GearState
  ``oil_temperature``  sensor_msgs/Temperature
Publishes (reliable)
  ``losses``           gearloss_msgs/GearTrainLoss, one per input_shaft sample, stamped with the
                       sample's header; ``valid`` false and ``status`` the reason if no loss
  ``health_residual`` gearloss_msgs/HealthResidual, per sample whose JointState also carries
                       the measured output shaft (joint ``output_joint_name``)
  ``/diagnostics``     diagnostic_msgs/DiagnosticArray (absolute name, REP 107), one status per
                       concern: ``<node>: inputs``, ``<node>: solver``, ``<node>: rate``,
                       ``<node>: health`` (measured vs model loss: OK / WARN / ERROR and since
                       when, from :class:`gearloss_core.analysis.health.HealthDetector`, the analyzer's)
Serves
  ``compute_loss_map`` gearloss_msgs/srv/ComputeLossMap

All numbers come from the core's evaluators (parameter ``evaluator``: the cached loss table,
:class:`gearloss_core.evaluation.evaluators.TableEvaluator`, with the exact solver outside its domain; or
the exact solver, :class:`gearloss_core.evaluation.evaluators.ExactEvaluator`) of a
:class:`gearloss_core.chain.TransmissionModel` built at start-up (configure), and are mapped to
the message by :mod:`gearloss_ros.loss_message`; the node holds no physics. Each
``GearTrainLoss.evaluator`` says which evaluator answered.

Policies (see docs/guide_node.rst):

* Validity: every sample gets the verdict of the core's contract
  (:func:`gearloss_core.gearbox.validity.check_samples`: the same checks, order, status codes and texts as
  the offline analyzer), after the node's own checks of the header stamp (negative, unset, or more
  than ``gear_timeout_s`` ahead of the clock) and of the joint (name, velocity and effort present).
  The operating limits default to the transmission file's and the lubricant model's, which are
  also the ends of the parameter ranges: a parameter narrows the valid domain, never widens it.
  The efficiency follows the core's rule (NaN below 1 W or when the loss exceeds the power).
* Never ended by a message: every callback is guarded (an unexpected exception is counted on
  ``/diagnostics`` as a callback error and logged, throttled), stamps are integer arithmetic. Only
  a signal (exit 0) or a bad start-up configuration (one line on stderr, exit 1) ends the node.
* Staleness: the age of the latest gear and oil-temperature message is the node clock (sim time
  with ``use_sim_time``) minus its header stamp, judged when a shaft sample arrives. Older than the
  timeout, or never received: the sample's loss is invalid. A stamp more than the timeout *ahead*
  of the node clock is also refused (typically ``use_sim_time`` without ``/clock``).
* Oil temperature missing or stale: invalid by default. With ``use_default_oil_temperature`` the
  loss is computed at ``default_oil_temperature_c``; ``status`` then says so and the ``inputs``
  diagnostic is WARN. Never silent. A measured value that is not finite or outside the lubricant's
  domain is never replaced by the default.
* Negative input speeds are out of range by default (``min_input_speed`` = 0): the input (turbine)
  shaft of the transmission turns one way only; reverse is a gear, not a negative speed, and a
  negative reading is a sign-convention or sensor problem. Negative torques (coasting) are valid
  up to the same magnitude as drive torques.
* Batches: each callback also takes the samples waiting in the subscription's queue (up to
  ``DRAIN_MAX``), evaluates all of them in one vectorised call (validity verdict, then the
  evaluator) and answers them in order; their stamps show the source's period even when the
  node falls behind. Consecutive computed samples of one layout (status, evaluator, open shift
  elements) are published as CDR bytes from one serialization
  (:class:`gearloss_ros.publishing.LossSerializer`: the analyzer's serializer, used only if its
  bytes are rclpy's for the installed gearloss_msgs); a single sample, and every invalid one,
  is written into one reused message. If the vectorised call raises, each sample
  is evaluated alone, so that one bad sample gets the error and the others their losses. The
  ``rate`` diagnostic reports the input rate by arrivals and by stamps and the estimated share
  of dropped samples (:func:`estimate_drops`): WARN above 1 %, ERROR above 10 %.
* Map requests are served by a helper node ``<name>_maps`` of the same process, on its own
  executor threads and with its own TransmissionModel instance (and evaluator; the loss table is
  shared, read only), so a large map does not stop the live losses (it slows them: both share
  the interpreter). One map is computed at a time, at most
  ``max_pending_map_requests`` are accepted (ceiling ``MAP_QUEUE_CEILING``); any further request
  is answered at once with ``success`` false and a message starting with "busy". Requests are
  limited to ``max_map_points`` points (ceiling ``MAP_POINTS_CEILING``, fixed at build time) and
  solved in blocks of ``MAP_BLOCK_POINTS`` points, so their memory is bounded too.
"""

from __future__ import annotations

import argparse
import gc
import math
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np

from gearloss_core.analysis import health
from gearloss_core.evaluation import tablecache
from gearloss_core.gearbox import validity
from gearloss_core.chain import EVALUATORS, TransmissionModel
from gearloss_core.evaluation.evaluators import EXACT, TABLE, TableEvaluator
from gearloss_core.losses.registry import DEFAULT_LOSS_MODEL
from gearloss_core.evaluation.powerflow import DEFAULT_LOSS_ALLOCATION
from gearloss_core.losses.spinloss import DEFAULT_SCOPE
from gearloss_core.gearbox.transmission import TransmissionError, gear_label
from gearloss_core.gearbox.validity import OperatingLimits, Status, Timeouts

try:  # the ROS 2 wheels and the gearloss_msgs build are an install step of their own
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    SetParametersResult)
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                                 SingleThreadedExecutor)
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState, Temperature

    from gearloss_msgs.msg import (BearingLoss, GearState, GearTrainLoss, HealthResidual, LossMap,
                                   MeshLoss, StageLoss)
    from gearloss_msgs.srv import ComputeLossMap
except ModuleNotFoundError as _missing:
    if __name__ != "__main__" and not sys.argv[0].endswith("gearloss-monitor"):
        raise
    from gearloss_core.extras import missing_extra_message

    print(f"gearloss_monitor: error: {missing_extra_message(_missing, 'the live node')}",
          file=sys.stderr)
    raise SystemExit(1) from None

from . import loss_message
from .loss_message import STATUS_ERROR, STATUS_INVALID_INPUT
from .publishing import LossSerializer
from .node_inputs import DEFAULT_TORQUE_TIMEOUT_S, TYPE_PARAMETERS, NodeInputs

NODE_NAME = "gearloss_monitor"

#: Health detector parameters (gearloss_core.analysis.health.HealthParams): description, upper bound.
HEALTH_PARAMETERS = {
    "torque_uncertainty_pct": ("1-sigma uncertainty of each torque sensor, % of reading.", 50.0),
    "torque_floor_nm": ("Absolute part of the torque uncertainty, N*m.", 1000.0),
    "speed_uncertainty_pct": ("1-sigma uncertainty of each speed sensor, % of reading.", 50.0),
    "model_uncertainty_pct": ("1-sigma relative uncertainty of the predicted loss, %.", 100.0),
    "allowance": ("CUSUM allowance k, sigma per sample.", 10.0),
    "warn_threshold": ("CUSUM level of WARN, sigma.", 1e9),
    "error_threshold": ("CUSUM level of ERROR, sigma (above warn_threshold).", 1e9),
    "smoothing_time_s": ("Time constant of the smoothed relative residual, s.", 1e6),
    "min_speed": ("Samples with an input or output speed below this are not used, rad/s.", 1e4),
}

_MSG_CLASSES = {"GearTrainLoss": GearTrainLoss, "StageLoss": StageLoss, "MeshLoss": MeshLoss,
                "BearingLoss": BearingLoss}

#: reliable, volatile, keep last 1000: a 1 s burst at 1 kHz is not dropped by a slow subscriber
LOSSES_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: /diagnostics as the diagnostic_updater publishes it (reliable, depth 10)
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)

# Hard ceilings, fixed at build time: the ranges of the run-time parameters end here.
#: most grid points of one compute_loss_map request (all gears). The solver's working set is
#: ~11.5 KB per point, so maps are solved in blocks of MAP_BLOCK_POINTS; the response holds
#: 4 float64 per point.
MAP_POINTS_CEILING = 20_000
#: points per vectorised map solve: bounds the solver's working memory to ~3 MB per block
MAP_BLOCK_POINTS = 256
#: most compute_loss_map requests accepted at once (one computing, the others waiting); further
#: requests are answered at once with success=false ("busy")
MAP_QUEUE_CEILING = 8
#: request queue of the service: deep enough that a burst of requests is read and answered
#: (accepted or busy) instead of being overwritten in the DDS history
MAP_SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=256,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
BUSY = "busy"
#: shaft samples taken from the subscription per callback (those waiting in its queue), answered
#: with one vectorised evaluation; their stamps show the source's sample period even when the
#: node cannot keep up. Bounds the time of one callback (gear and temperature updates, the
#: diagnostics timer wait for it)
DRAIN_MAX = 64
#: a stamp gap of more than this many source periods (and more than PAUSE_MIN_S) is a pause of the
#: input, not dropped samples
PAUSE_PERIODS = 100
PAUSE_MIN_S = 1.0
#: estimated share of dropped input samples above which the ``rate`` diagnostic is WARN / ERROR
DROP_WARN, DROP_ERROR = 0.01, 0.10
#: stamps kept per diagnostics window for the rate estimate
MAX_WINDOW_STAMPS = 100_000

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def default_hardware_id(transmission_file: str | None) -> str:
    """The diagnostics' hardware_id when the parameter is empty: the transmission file's name
    without extension (``zf8hp70`` for the bundled 8-speed), an identifier as REP 107 means it."""
    from gearloss_core.gearbox.transmission import DEFAULT_TRANSMISSION

    return Path(transmission_file or DEFAULT_TRANSMISSION).stem


def _float_range(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


def _int_range(lo: int, hi: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]


_fmt = validity.fmt


def stamp_ns(stamp) -> int:
    """A header stamp as integer ns (any int32 sec / uint32 nanosec; never raises)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def estimate_drops(stamps_ns, previous_ns: int | None = None) -> dict:
    """Input rate and dropped samples estimated from the sample stamps of one window.

    The source period is the median of the positive differences of consecutive (sorted) stamps;
    the samples the source sent in the window are its span divided by that period (from the last
    stamp of the previous window, if any). Duplicated stamps count as received, not as sent;
    gaps longer than ``max(PAUSE_PERIODS periods, PAUSE_MIN_S)`` are input pauses, not drops.

    Returns dict with ``period_s`` (NaN if unknown), ``sent`` (estimate), ``received``,
    ``dropped`` (estimate, >= 0), ``pauses``.
    """
    t = np.sort(np.asarray(stamps_ns, dtype=np.int64))
    received = int(t.size)
    out = {"period_s": math.nan, "sent": float(received), "received": received,
           "dropped": 0.0, "pauses": 0}
    if previous_ns is not None and t.size:
        t = np.concatenate([[previous_ns], t[t > previous_ns]])
        counted = t.size - 1
    else:
        counted = t.size - 1  # the first stamp of the first window opens it
    d = np.diff(t)
    pos = d[d > 0]
    if pos.size == 0:
        return out
    period = float(np.median(pos))
    pause = max(PAUSE_PERIODS * period, PAUSE_MIN_S * 1e9)
    gaps = pos[pos > pause]
    span = float(pos[pos <= pause].sum())
    sent = span / period  # samples that should have arrived after the window's first stamp
    dropped = max(0.0, sent - counted)
    out.update(period_s=period * 1e-9, sent=sent + (received - counted), dropped=dropped,
               pauses=int(gaps.size))
    return out


class _Counters:
    """Events since the last diagnostics report."""

    def __init__(self):
        self.samples = 0            # input_shaft messages received
        self.published = 0          # losses published
        self.valid = 0              # ... of which valid
        self.nonfinite = 0          # NaN/inf speed, torque or temperature
        self.out_of_range = 0       # finite but outside the operating limits
        self.joint_missing = 0      # joint not in the JointState (or no velocity/effort)
        self.bad_stamp = 0          # input_shaft header stamp unusable (negative, unset, ahead)
        self.no_loss_gear = 0       # neutral/park or shift in progress (expected, not an error)
        self.stale = 0              # gear or temperature missing/stale/ahead
        self.default_temperature = 0
        self.unknown_gear = 0
        self.not_converged = 0
        self.solver_errors = 0
        self.callback_errors = 0    # exceptions caught in a callback (the node carries on)
        self.max_iterations = 0
        self.max_residual = 0.0
        self.solve_times: list[float] = []   # per-sample time of each vectorised evaluation, s
        self.process_times: list[float] = []   # per-sample time of each callback (take to publish)
        self.process_cpu_times: list[float] = []   # ... CPU time of this thread (load-independent)
        self.solved = 0             # samples evaluated (valid inputs)
        self.by_evaluator: dict[str, int] = {}   # losses published, by the evaluator that answered
        self.stamps: list[int] = []
        self.last_error = ""
        self.started = time.monotonic()


class _Computed:
    """A sample with a loss: row ``row`` of a series' :class:`SampleLosses` ``result`` and its
    :func:`~gearloss_ros.loss_message.sample_columns`, with its status (the validity verdict's:
    "ok", or e.g. computed at the default oil temperature)."""

    __slots__ = ("result", "columns", "row", "status", "code", "evaluator", "opened")

    def __init__(self, result, columns: dict, row: int, reason: str, code: int):
        self.result, self.columns, self.row = result, columns, row
        if code == Status.OK:
            fw = result.freewheeling is not None and bool(result.freewheeling[row])
            reason = loss_message.FREEWHEELING if fw else "ok"
        self.status, self.code = reason, int(code)
        self.evaluator = str(result.evaluator[row])
        # the open elements: slip not NaN (engaged); on the row's floats, a few elements
        self.opened = tuple(k for k, x in enumerate(result.element_slip[row].tolist())
                            if not math.isnan(x))

    def same_layout(self, other: _Computed, msg, other_msg) -> bool:
        """Whether this sample's message and ``other``'s are serialized together (one series,
        the same strings and open shift elements)."""
        return (self.columns is other.columns and self.status == other.status
                and self.code == other.code and self.evaluator == other.evaluator
                and self.opened == other.opened
                and msg.header.frame_id == other_msg.header.frame_id)

    def fields(self, scope: str) -> dict:
        """The sample's GearTrainLoss fields as :func:`~gearloss_ros.loss_message.batch_fields`
        gives them (the filled-message path)."""
        out = loss_message.batch_fields(
            loss_message.batch_columns(self.result, scope, self.columns), self.row)
        out["status"], out["status_code"] = self.status, self.code
        return out


class GearLossMonitor(Node):
    """Live transmission losses from input shaft, gear and oil temperature."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare_model_parameters()
        self._configure()
        self._create_publishers()
        self._create_map_server()
        self._create_inputs()
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._parameters_changed)
        self._log_started()

    # The steps of __init__, in this order; the managed node (lifecycle_node.py) runs them in its
    # transitions: configure = _configure + _create_publishers, activate = _create_inputs,
    # deactivate = _destroy_inputs.
    def _configure(self) -> None:
        """Load the transmission, build the evaluators, declare the parameters whose ranges
        depend on the transmission (once) and read the configuration."""
        transmission_file = self.get_parameter("transmission_file").value or None
        model_name = self.get_parameter("loss_model").value or DEFAULT_LOSS_MODEL
        max_it = self.get_parameter("max_iterations").value
        allocation = self.get_parameter("loss_allocation").value
        scope = self.get_parameter("scope").value
        model_params = {}
        calibration_file = self.get_parameter("calibration_file").value
        if calibration_file:  # the loss model and its parameters from `gearloss calibrate --out`
            from gearloss_core.analysis.calibration import model_parameters_from_calibration

            model_name, model_params = model_parameters_from_calibration(calibration_file)
        # One model for the live samples and one for the map service (own thread), both built now.
        self._model = TransmissionModel(transmission_file, model_name, max_iterations=max_it,
                                        loss_allocation=allocation, scope=scope, **model_params)
        self._map_model = TransmissionModel(self._model.transmission, model_name,
                                            max_iterations=max_it, loss_allocation=allocation,
                                            scope=scope, **model_params)
        self._load_evaluators(self.get_parameter("evaluator").value)
        self._health = health.HealthDetector(health.HealthParams(**{
            f: float(self.get_parameter(f"health_{f}").value) for f in HEALTH_PARAMETERS}))
        self._output_joint = self.get_parameter("output_joint_name").value
        self._health_samples = 0
        trans = self._model.transmission
        # Build every numbered gear's train up front (no lazy work in callbacks). GearState's
        # int8 gear addresses the numbered gears only; named ranges (M1, L) are library/CLI
        # gears. A gear whose state is invalid is logged and left out (it gets the unknown-gear
        # status), so that one bad gear does not stop the node.
        usable = []
        for g in trans.numbered_gears:
            try:
                self._model.train(g)
                self._map_model.train(g)
            except TransmissionError as exc:
                self.get_logger().error(f"gear {gear_label(g)} unusable: {exc}")
                continue
            usable.append(g)
        # The transmission's and lubricant's limits are the defaults and the outer bounds of the
        # range parameters: a parameter can narrow the validity domain, never widen it.
        self._base_limits = self._model.limits
        if not self.has_parameter("joint_name"):   # a managed node configures more than once
            self._declare_parameters()
        self._read_config()
        self._model_name = str(self._model.loss_model.name)
        self._stage_names = tuple(st.name for st in trans.stages)
        self._known_gears = tuple(sorted(usable))
        self._hardware_id = self.get_parameter("hardware_id").value or default_hardware_id(
            transmission_file)
        self._inputs = NodeInputs(self, **{key: self.get_parameter(name).value for key, name in (
            ("shaft_type", "input_shaft_type"), ("gear_type", "gear_type"),
            ("oil_type", "oil_temperature_type"))})

        self._gear: GearState | None = None
        self._temperature: Temperature | None = None
        self._last_shaft_stamp_ns: int | None = None
        self._previous_window_stamp: int | None = None
        self._counters = _Counters()
        self._last_iterations = 0
        self._last_status = ""
        self._map_lock = threading.Lock()          # one map computation at a time
        self._map_admission = threading.Lock()     # guards _map_pending
        self._map_pending = 0
        self._map_requests = 0
        self._map_busy_replies = 0
        # Diagnostics on the steady clock: they keep coming when /clock stops (paused replay),
        # which is when staleness reports matter. Their stamps are node (sim) time.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = None
        self._shaft_sub = None

    def _load_evaluators(self, name: str) -> None:
        """The evaluators of the live samples and of the map service (each with its own
        model: the map service runs on its own thread). ``table``: the cached loss table of this
        configuration (:func:`gearloss_core.evaluation.tablecache.get_table`; built now if it is missing and
        the configuration is the standard one), shared by both; outside its domain, and for
        every sample if there is no table, the exact solver answers
        (:class:`gearloss_core.evaluation.evaluators.TableEvaluator`)."""
        if name not in EVALUATORS:
            raise ValueError(f"unknown evaluator {name!r}; known: {', '.join(EVALUATORS)}")
        self._evaluator_name = name
        if name != TABLE:
            self._evaluator, self._map_evaluator = self._model.exact, self._map_model.exact
            return
        log = self.get_logger()
        domain = tablecache.default_domain(self._model)
        path = tablecache.table_path(self._model, domain)
        existed = path.is_file()
        t0 = time.perf_counter()
        failed = ""
        try:
            table = tablecache.get_table(self._model, domain=domain, log=log.info)
        except OSError as exc:   # e.g. a cache directory that cannot be written: still answer
            table, failed = None, str(exc)
        seconds = time.perf_counter() - t0
        if failed:
            log.error(f"loss table {path}: {failed}; the exact solver answers every sample")
        elif table is None:
            log.warning(f"no loss table for this configuration ({path} not built; built "
                        "automatically only for a transmission file as loaded with a registered "
                        "loss model and its stored parameters): the exact solver answers every "
                        "sample. `gearloss table build` with the same options builds one.")
        else:
            log.info(f"loss table {'loaded from' if existed else 'built:'} {path} "
                     f"({path.stat().st_size / 1e6:.1f} MB) in {seconds:.1f} s; outside its "
                     "domain the exact solver answers")
        self._evaluator = TableEvaluator(self._model.exact, table)
        self._map_evaluator = TableEvaluator(self._map_model.exact, table)

    def _create_publishers(self) -> None:
        self._losses_pub = self._publisher(GearTrainLoss, "losses", LOSSES_QOS)
        self._health_pub = self._publisher(HealthResidual, "health_residual", LOSSES_QOS)
        self._diag_pub = self._publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self._loss_msg = GearTrainLoss()   # reused for every sample (published = serialised)
        # computed samples are published as CDR bytes, a batch's in one serialization (the
        # analyzer's); messages filled one by one if that serializer is not rclpy's
        self._serializer, why = LossSerializer.create(GearTrainLoss, _MSG_CLASSES.__getitem__)
        if self._serializer is None:
            self.get_logger().info(f"losses published as filled messages ({why})")

    def _publisher(self, msg_type, topic: str, qos: QoSProfile):
        return self.create_publisher(msg_type, topic, qos)

    def _create_map_server(self) -> None:
        # compute_loss_map is served by a helper node of this process, spun by its own
        # multi-threaded executor (main()): one thread computes a map, the others answer further
        # requests at once (queued, or busy), and a map does not stop the live losses. The live
        # path keeps a SingleThreadedExecutor: in rclpy it sustains about twice the input rate of
        # a MultiThreadedExecutor. The service name is resolved by this node (namespace and
        # remapping apply); the helper ignores the global arguments (a __node remap would
        # otherwise rename it too).
        self.map_server = Node(f"{self.get_name()}_maps", context=self.context,
                               namespace=self.get_namespace(), use_global_arguments=False,
                               start_parameter_services=False)
        self._map_service = None

    def _create_inputs(self) -> None:
        """Subscriptions (gearloss_ros.node_inputs: types by parameter, deliberate QoS), the map
        service and the diagnostics timer: what makes the node work."""
        self._inputs.create(self._on_shaft, self._on_gear, self._on_temperature,
                            wrap=self._guarded)
        self._shaft_sub = self._inputs.shaft_subscription
        self._map_service = self.map_server.create_service(
            ComputeLossMap, self.resolve_service_name("compute_loss_map"), self._on_compute_map,
            qos_profile=MAP_SERVICE_QOS, callback_group=ReentrantCallbackGroup())
        self._diag_timer = self.create_timer(self._cfg["diagnostics_period_s"],
                                             self._guarded(self._publish_diagnostics),
                                             clock=self._steady)

    def _destroy_inputs(self) -> None:
        """Undo :meth:`_create_inputs`."""
        self._inputs.destroy()
        self._shaft_sub = None
        if self._map_service is not None:
            self.map_server.destroy_service(self._map_service)
            self._map_service = None
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = None

    def _log_started(self) -> None:
        trans = self._model.transmission
        self.get_logger().info(
            f"{trans.name}: gears {list(self._known_gears)}, loss model '{self._model_name}' "
            f"({self._model.loss_allocation} loss allocation, scope {self._model.scope}), "
            f"evaluator '{self._evaluator_name}', "
            f"joint '{self._cfg['joint_name']}'; publishing {self._losses_pub.topic_name}")

    # ------------------------------------------------------------------ safety net
    def _guarded(self, callback):
        """``callback`` that never raises: a message or timer event cannot end the node; the
        error is counted (``solver`` diagnostic) and logged, throttled."""
        def run(*args):
            try:
                callback(*args)
            except Exception as exc:  # noqa: BLE001  the node must outlive any message
                c = self._counters
                c.callback_errors += 1
                c.last_error = f"{type(exc).__name__}: {exc}"[:300]
                self.get_logger().error(f"{callback.__name__} failed: {c.last_error}",
                                        throttle_duration_sec=5.0)
        return run

    # ------------------------------------------------------------------ parameters
    def _declare(self, name, default, description, *, read_only=False, frange=None,
                 irange=None):
        desc = ParameterDescriptor(description=description, read_only=read_only)
        if frange is not None:
            desc.floating_point_range = _float_range(*frange)
        if irange is not None:
            desc.integer_range = _int_range(*irange)
        self.declare_parameter(name, default, desc)

    def _declare_model_parameters(self) -> None:
        d = self._declare
        d("transmission_file", "", "Transmission data file (TOML); empty = the bundled 8-speed. "
          "Restart to change.", read_only=True)
        d("loss_model", DEFAULT_LOSS_MODEL, "Loss model name (gearloss_core registry), e.g. "
          "'ehl' or 'none'. Restart to change.", read_only=True)
        d("loss_allocation", DEFAULT_LOSS_ALLOCATION, "Where mesh losses become loss torques: "
          "'carrier' (a couple in the stage's carrier frame) or 'paper' (Eq. 11a of "
          "Janakiraman et al. 2017 on central members). Live losses and compute_loss_map. "
          "Restart to change.", read_only=True)
        d("scope", DEFAULT_SCOPE, "Which losses are computed: 'total' (the load-dependent mesh "
          "and bearing losses plus the load-independent ones: open clutch and brake drag, "
          "bearing no-load torque, seals) or 'load-dependent' (the scope of Janakiraman et al. "
          "2017; the load-independent fields are then 0). GearTrainLoss.scope says which. Live "
          "losses and compute_loss_map. Restart to change.", read_only=True)
        d("max_iterations", 50, "Maximum power-flow iterations per solve. Restart to change.",
          read_only=True, irange=(1, 1000))
        d("evaluator", TABLE, "How losses are computed, live and for compute_loss_map: 'table' "
          "(the cached loss table of this configuration, interpolated; loaded at start, or "
          "built and cached if missing, in $GEARLOSS_CACHE_DIR, else "
          "$XDG_CACHE_HOME/gearloss; outside its domain the exact solver answers) or 'exact' "
          "(the converged power flow for every sample). GearTrainLoss.evaluator says which "
          "answered. Restart to change.", read_only=True)
        d("hardware_id", "", "hardware_id of the diagnostics (an identifier); empty = the "
          "transmission file's name without extension, e.g. zf8hp70.", read_only=True)
        for name, (_, default, description) in TYPE_PARAMETERS.items():
            d(name, default, description, read_only=True)
        d("calibration_file", "", "Calibration file (TOML, `gearloss calibrate --out`): its loss "
          "model and parameters replace loss_model; empty = none. Restart to change.",
          read_only=True)
        d("output_joint_name", "output_shaft", "Joint of the measured output shaft in the "
          "input_shaft JointState (speed, torque): health residual. Restart to change.",
          read_only=True)
        hp = health.HealthParams()
        for f, (desc, hi) in HEALTH_PARAMETERS.items():
            d(f"health_{f}", float(getattr(hp, f)), desc + " Restart to change.",
              read_only=True, frange=(0.0, hi))

    def _declare_parameters(self) -> None:
        d, lim, to = self._declare, self._base_limits, Timeouts()
        w_max, t_max = lim.max_input_speed, lim.max_input_torque
        lo_c, hi_c = lim.min_oil_temperature_c, lim.max_oil_temperature_c
        d("joint_name", "input_shaft", "Name of the input shaft joint in the JointState messages.")
        d("torque_timeout_s", DEFAULT_TORQUE_TIMEOUT_S, "With input_shaft_type "
          "std_msgs/msg/Float64: an input_torque older than this (relative to the speed sample "
          "it is paired with) is stale, s.", frange=(0.001, 3600.0))
        d("gear_timeout_s", to.gear_timeout_s, "A gear message older than this (node clock minus "
          "its stamp) is stale: losses invalid, s.", frange=(0.001, 3600.0))
        d("temperature_timeout_s", to.oil_temperature_timeout_s, "An oil temperature message "
          "older than this is stale, s.", frange=(0.001, 3600.0))
        d("default_oil_temperature_c", min(max(90.0, lo_c), hi_c), "Oil temperature for "
          "compute_loss_map requests with NaN temperature and no fresh measurement; for live "
          "losses only if use_default_oil_temperature, degC.", frange=(lo_c, hi_c))
        d("use_default_oil_temperature", False, "If true, live losses use "
          "default_oil_temperature_c while the measurement is missing or stale (status and "
          "diagnostics say so); if false such samples are invalid.")
        d("min_input_speed", lim.min_input_speed, "Lowest valid input shaft speed, rad/s "
          "(negative speeds are refused by default).", frange=(-w_max, w_max))
        d("max_input_speed", w_max, "Highest valid input shaft speed, rad/s (at most the "
          "transmission's limit).", frange=(0.0, w_max))
        d("max_input_torque", t_max, "Highest valid input torque magnitude (drive and coast), "
          "N*m (at most the transmission's limit).", frange=(0.0, t_max))
        d("min_oil_temperature_c", lo_c, "Lowest valid oil temperature, degC (at least the "
          "lubricant model's lower bound).", frange=(lo_c, hi_c))
        d("max_oil_temperature_c", hi_c, "Highest valid oil temperature, degC (at most the "
          "lubricant model's upper bound).", frange=(lo_c, hi_c))
        d("max_map_points", 2000, "Largest compute_loss_map request, grid points summed over all "
          f"gears (about 10-15 ms per point with the ehl model; ceiling {MAP_POINTS_CEILING}).",
          irange=(1, MAP_POINTS_CEILING))
        d("max_pending_map_requests", 2, "compute_loss_map requests accepted at once (one "
          "computing, the others waiting); more are answered at once with success=false "
          f"('{BUSY}'). Ceiling {MAP_QUEUE_CEILING}.", irange=(1, MAP_QUEUE_CEILING))
        d("diagnostics_period_s", 1.0, "Period of the /diagnostics report, s (steady clock).",
          frange=(0.05, 60.0))

    _CFG_NAMES = ("joint_name", "torque_timeout_s", "gear_timeout_s", "temperature_timeout_s",
                  "default_oil_temperature_c", "use_default_oil_temperature", "min_input_speed",
                  "max_input_speed", "max_input_torque", "min_oil_temperature_c",
                  "max_oil_temperature_c", "max_map_points", "max_pending_map_requests",
                  "diagnostics_period_s")

    def _config(self, cfg: dict) -> dict:
        """cfg with its OperatingLimits and Timeouts; ValueError if inconsistent."""
        cfg = dict(cfg)
        cfg["limits"] = OperatingLimits(
            max_input_speed=float(cfg["max_input_speed"]),
            max_input_torque=float(cfg["max_input_torque"]),
            min_oil_temperature_c=float(cfg["min_oil_temperature_c"]),
            max_oil_temperature_c=float(cfg["max_oil_temperature_c"]),
            min_input_speed=float(cfg["min_input_speed"]),
            min_power_for_efficiency=self._base_limits.min_power_for_efficiency)
        cfg["timeouts"] = Timeouts(gear_timeout_s=float(cfg["gear_timeout_s"]),
                                   oil_temperature_timeout_s=float(cfg["temperature_timeout_s"]))
        return cfg

    def _read_config(self) -> None:
        cfg = {n: self.get_parameter(n).value for n in self._CFG_NAMES}
        self._cfg = self._config(cfg)  # replaced as a whole: readers in other threads see old or new

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        if not all(self.has_parameter(n) for n in self._CFG_NAMES):
            return SetParametersResult(successful=True)   # being declared (managed: configure)
        new = {n: self.get_parameter(n).value for n in self._CFG_NAMES}
        new.update({p.name: p.value for p in params if p.name in new})
        try:
            self._config(new)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _parameters_changed(self, params: list[Parameter]) -> None:
        old_period = self._cfg["diagnostics_period_s"]
        self._read_config()
        if self._cfg["diagnostics_period_s"] != old_period and self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(self._cfg["diagnostics_period_s"],
                                                 self._guarded(self._publish_diagnostics),
                                                 clock=self._steady)

    # ------------------------------------------------------------------ inputs
    def _on_gear(self, msg: GearState) -> None:
        self._gear = msg

    def _on_temperature(self, msg: Temperature) -> None:
        self._temperature = msg

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _age(self, msg, now_ns: int | None = None) -> float:
        """Node clock (``now_ns``, or read now) minus the header stamp of ``msg``, s; NaN if no
        message."""
        if msg is None:
            return math.nan
        return ((self._now_ns() if now_ns is None else now_ns)
                - stamp_ns(msg.header.stamp)) * 1e-9

    def _freshness(self, msg, timeout: float, what: str) -> str:
        """'' if ``msg`` is fresh, else why not."""
        return validity.freshness(what, self._age(msg), timeout)

    def _extract(self, msg: JointState, joint: str):
        """(speed, torque, error) of the configured joint (:mod:`gearloss_ros.adapters`)."""
        return self._inputs.extract(msg, joint, self._cfg["torque_timeout_s"])

    def _on_shaft(self, msg) -> None:
        # Take the samples waiting behind this one too: they are answered in order with one
        # vectorised evaluation, and their stamps show the source's period (overload estimate)
        # even when the node falls behind.
        t0, cpu0 = time.perf_counter(), time.thread_time()
        batch = [msg]
        sub = self._shaft_sub
        while len(batch) < DRAIN_MAX:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                break
            batch.append(taken[0])
        self._answer(batch)
        # per-sample time of the node's own work on the batch (checks, evaluation, messages,
        # publishing; not the executor's wait): the ``rate`` diagnostic's processing time
        c = self._counters
        c.process_times.append((time.perf_counter() - t0) / len(batch))
        c.process_cpu_times.append((time.thread_time() - cpu0) / len(batch))

    def _answer(self, batch: list) -> None:
        """GearTrainLoss of every shaft sample of a batch, published in order: the node's own
        checks per sample (header stamp, joint), then :meth:`_evaluate` of all that passed at
        once. The safety net: an unexpected error in one sample is that sample's answer
        (STATUS_ERROR, counted on /diagnostics), the others are answered as usual."""
        c, cfg = self._counters, self._cfg
        gear_msg, temp_msg = self._gear, self._temperature  # one state for the whole batch
        # int8 by the message definition; clipped anyway so that the field always fits
        gear = max(-128, min(127, int(gear_msg.gear))) if gear_msg is not None else 0
        now_ns = self._now_ns()   # one clock reading for the batch's staleness checks
        samples: list = []   # (JointState, fields or None = to be evaluated)
        checked = []         # (index in samples, speed, torque)
        for raw in batch:
            try:
                msg = self._inputs.joint_state(raw, cfg["joint_name"])
            except Exception as exc:  # noqa: BLE001  no stamp to answer with: counted, skipped
                self._callback_error(exc)
                continue
            c.samples += 1
            st = stamp_ns(msg.header.stamp)
            if len(c.stamps) < MAX_WINDOW_STAMPS:
                c.stamps.append(st)
            self._last_shaft_stamp_ns = st
            try:
                fields = self._check_sample(msg, gear, checked, len(samples), now_ns)
            except Exception as exc:  # noqa: BLE001  safety net
                fields = self._internal_error(exc)
            samples.append((msg, fields))
        if checked:
            try:
                answers = self._evaluate(checked, gear, gear_msg, temp_msg,
                                         [m for m, _ in samples], now_ns)
            except Exception as exc:  # noqa: BLE001  safety net: the batch is still answered
                error = self._internal_error(exc)
                answers = {i: error for i, _, _ in checked}
            samples = [(m, f if f is not None else answers.get(i) or self._invalid(
                gear, "internal error: sample not evaluated", STATUS_ERROR))
                for i, (m, f) in enumerate(samples)]
        run: list = []   # consecutive computed samples of one series and byte layout
        for msg, fields in samples:
            if isinstance(fields, _Computed):
                if run and not fields.same_layout(run[-1][1], msg, run[-1][0]):
                    self._publish_computed(run)
                    run = []
                run.append((msg, fields))
                continue
            if run:
                self._publish_computed(run)
                run = []
            self._publish_loss(msg, fields)
        if run:
            self._publish_computed(run)

    def _check_sample(self, msg: JointState, gear: int, checked: list, index: int,
                      now_ns: int | None = None):
        """The node's own checks of one sample: invalid fields, or None after appending
        (index, speed, torque) to ``checked``."""
        c, cfg = self._counters, self._cfg
        why = loss_message.stamp_problem(msg.header.stamp.sec, msg.header.stamp.nanosec)
        if not why:
            lead = -self._age(msg, now_ns)
            if lead > cfg["gear_timeout_s"]:
                why = loss_message.stamp_ahead("input_shaft", lead)
        if why:
            c.bad_stamp += 1
            return self._invalid(gear, why, STATUS_INVALID_INPUT)
        speed, torque, err = self._extract(msg, cfg["joint_name"])
        if err:
            c.joint_missing += 1
            return self._invalid(gear, err, STATUS_INVALID_INPUT)
        checked.append((index, float(speed), float(torque)))
        return None

    def _publish_loss(self, msg: JointState, fields: dict) -> None:
        """Publish one sample's GearTrainLoss, written into the node's one reusable message
        (rclpy serialises on publish)."""
        c = self._counters
        try:
            out = loss_message.assign(self._loss_msg, fields, _MSG_CLASSES.__getitem__,
                                      header=msg.header)
        except Exception as exc:  # noqa: BLE001  safety net: a bad sample must not stop the node
            fields = self._internal_error(exc)
            out = loss_message.fill(_MSG_CLASSES.__getitem__, fields, header=msg.header)
        self._last_status = fields["status"]
        self._losses_pub.publish(out)
        c.published += 1
        if fields["valid"]:
            c.valid += 1

    def _publish_computed(self, run: list) -> None:
        """Publish the GearTrainLoss of computed samples ``[(JointState, _Computed)]`` that share
        one series and byte layout: serialized together (:class:`LossSerializer`), published as
        CDR bytes in order, from a byte layout laid out once per group key. If the
        serialization raises, each is published as a filled message."""
        c = self._counters
        first = run[0][1]
        frame = run[0][0].header.frame_id
        try:
            cols = loss_message.take_columns(first.columns, np.array([f.row for _, f in run]),
                                             len(first.result), first.opened)
            cols.update(status=first.status, status_code=first.code, evaluator=first.evaluator)
            cols["header"] = {"stamp": {
                "sec": np.array([m.header.stamp.sec for m, _ in run], dtype=np.int32),
                "nanosec": np.array([m.header.stamp.nanosec for m, _ in run], dtype=np.uint32)},
                "frame_id": frame}
            # the strings and sequence lengths of the group: its byte layout is laid out once
            key = (first.result.layout.stages, cols["scope"], cols["loss_model"], first.status,
                   first.evaluator, tuple(cols["open_elements"]), frame)
            datas = self._serializer.serialize(cols, len(run), key)
        except Exception as exc:  # noqa: BLE001  safety net: the samples are still answered
            self._callback_error(exc, "serialization failed")
            for msg, f in run:
                self._publish_loss(msg, f.fields(self._model.scope))
            return
        for data in datas:
            self._losses_pub.publish(data)
        self._last_status = first.status
        c.published += len(run)
        c.valid += len(run)

    def _callback_error(self, exc: BaseException, what: str = "sample skipped") -> None:
        c = self._counters
        c.callback_errors += 1
        c.last_error = f"{type(exc).__name__}: {exc}"[:300]
        self.get_logger().error(f"{what}: {c.last_error}", throttle_duration_sec=5.0)

    def _internal_error(self, exc: BaseException) -> dict:
        """Fields of a sample whose computation raised unexpectedly (counted, logged)."""
        c = self._counters
        c.solver_errors += 1
        c.last_error = f"{type(exc).__name__}: {exc}"[:300]
        self.get_logger().error(f"sample failed: {c.last_error}", throttle_duration_sec=5.0)
        return self._invalid(0, f"internal error: {c.last_error}", STATUS_ERROR)

    def _invalid(self, gear: int, status: str, code: int, speed=math.nan, torque=math.nan,
                 temp=math.nan):
        return loss_message.invalid_fields(
            gear, status, code, input_speed=speed, input_torque=torque, oil_temperature=temp,
            loss_model=self._model_name, stage_names=self._stage_names)

    def _count(self, code: int, reason: str) -> None:
        c = self._counters
        if code == Status.INVALID_INPUT:
            if "not finite" in reason:
                c.nonfinite += 1
            else:
                c.out_of_range += 1
        elif code in (Status.NO_GEAR, Status.NO_OIL_TEMPERATURE):
            c.stale += 1
        elif code in (Status.NEUTRAL, Status.SHIFT_IN_PROGRESS):
            c.no_loss_gear += 1
        elif code == Status.UNKNOWN_GEAR:
            c.unknown_gear += 1
        elif code == Status.OK_DEFAULT_OIL_TEMPERATURE:
            c.default_temperature += 1

    def _evaluate(self, checked: list, gear: int, gear_msg, temp_msg, msgs: list,
                  now_ns: int | None = None) -> dict:
        """GearTrainLoss fields of the checked samples ``(index, speed, torque)`` of a batch, by
        index: the core's validity verdict over the arrays
        (:func:`gearloss_core.gearbox.validity.check_samples`), one evaluation of all valid samples
        (:meth:`_solve`) and the fields of each from the result's arrays
        (:func:`gearloss_ros.loss_message.batch_fields`, O(1) per sample); no physics here."""
        cfg, c = self._cfg, self._counters
        index = [i for i, _, _ in checked]
        speeds = np.array([w for _, w, _ in checked])
        torques = np.array([t for _, _, t in checked])
        k = speeds.size
        temp = float(temp_msg.temperature) if temp_msg is not None else math.nan
        verdict = validity.check_samples(
            cfg["limits"], np.full(k, gear), speeds, torques, np.full(k, temp),
            self._known_gears,
            np.full(k, bool(gear_msg.shift_in_progress) if gear_msg is not None else False),
            gear_age_s=np.full(k, self._age(gear_msg, now_ns)),
            oil_temperature_age_s=np.full(k, self._age(temp_msg, now_ns)),
            timeouts=cfg["timeouts"],
            default_oil_temperature_c=(cfg["default_oil_temperature_c"]
                                       if cfg["use_default_oil_temperature"] else None))
        codes = verdict.status.tolist()
        reasons = [str(r) for r in verdict.reason]
        answers = {}
        for j, i in enumerate(index):
            self._count(codes[j], reasons[j])
            if not verdict.valid[j]:
                # as before: the measured speed and torque are kept, the temperature was not used
                answers[i] = self._invalid(gear, reasons[j], codes[j], speeds[j], torques[j])
        ok = np.flatnonzero(verdict.valid)
        if not ok.size:
            return answers
        temps = verdict.oil_temperature_c[ok]
        health = []   # (sample, speed, torque, model loss) of the computed samples
        for part, out, error in self._solve(gear, speeds[ok], torques[ok], temps):
            if error is not None:
                for q in part:
                    j = ok[q]
                    answers[index[j]] = self._solver_error(error, gear, speeds[j], torques[j],
                                                           temps[q])
                continue
            res, cols = out
            converged = res.valid & res.converged
            for q_res, q in enumerate(part):
                j = ok[q]
                i = index[j]
                if not res.valid[q_res]:   # the validity verdict passed it: the evaluator's error
                    answers[i] = self._solver_error(
                        ValueError(f"the {self._evaluator_name} evaluator computed no loss for "
                                   f"gear {gear_label(gear)}"), gear, speeds[j], torques[j],
                        temps[q])
                    continue
                if not converged[q_res]:
                    answers[i] = self._not_converged(res, q_res, gear)
                    continue
                if self._serializer is not None:
                    fields = _Computed(res, cols, q_res, reasons[j], codes[j])
                    evaluator, total = fields.evaluator, float(cols["total_loss"][q_res])
                else:
                    fields = loss_message.batch_fields(cols, q_res)
                    if codes[j] != Status.OK:   # e.g. computed at the default oil temperature
                        fields["status"], fields["status_code"] = reasons[j], codes[j]
                    evaluator, total = fields["evaluator"], fields["total_loss"]
                answers[i] = fields
                c.by_evaluator[evaluator] = c.by_evaluator.get(evaluator, 0) + 1
                health.append((msgs[i], speeds[j], torques[j], total))
            if converged.any():
                its = res.iterations[converged]
                self._last_iterations = int(its[-1])
                c.max_iterations = max(c.max_iterations, int(its.max()))
                c.max_residual = max(c.max_residual, float(np.nanmax(res.residual[converged])))
        if health:
            self._update_health(health)
        return answers

    def _solve(self, gear: int, speeds, torques, temps) -> list:
        """One vectorised evaluation of valid samples of one gear with the node's evaluator:
        ``[(positions, (SampleLosses, columns), None)]`` (columns:
        :func:`~gearloss_ros.loss_message.sample_columns` if the losses are published serialized,
        else :func:`~gearloss_ros.loss_message.batch_columns`). If it raises, each sample is
        evaluated alone, so that one bad sample does not take the others; a failing one is
        ``(positions, None, exception)``."""
        c = self._counters
        t0 = time.perf_counter()
        try:
            parts = [(range(speeds.size), self._evaluate_series(gear, speeds, torques, temps),
                      None)]
        except Exception as exc:  # noqa: BLE001  isolate the bad sample(s)
            parts = [([0], None, exc)] if speeds.size == 1 else []
            for q in range(speeds.size if speeds.size > 1 else 0):
                one = slice(q, q + 1)
                try:
                    parts.append(([q], self._evaluate_series(gear, speeds[one], torques[one],
                                                             temps[one]), None))
                except Exception as single:  # noqa: BLE001
                    parts.append(([q], None, single))
        # per-sample time of the vectorised evaluation (the ``rate`` diagnostic's load estimate)
        c.solve_times.append((time.perf_counter() - t0) / speeds.size)
        c.solved += speeds.size
        return parts

    def _evaluate_series(self, gear: int, speeds, torques, temps):
        res = self._evaluator.evaluate(np.full(speeds.size, gear), speeds, torques, temps)
        res.min_power_for_efficiency = self._base_limits.min_power_for_efficiency
        if self._serializer is not None:   # columns (arrays) for the batch's serialization
            return res, loss_message.sample_columns(res, scope=self._model.scope)
        return res, loss_message.batch_columns(res, self._model.scope)

    def _not_converged(self, res, q: int, gear: int) -> dict:
        c = self._counters
        c.not_converged += 1
        why = (f"gear {gear_label(gear)}: power flow did not converge in "
               f"{int(res.iterations[q])} iterations (residual {res.residual[q]:.3g} N·m)")
        c.last_error = why
        return self._invalid(gear, f"{loss_message.NOT_CONVERGED}: {why}", Status.NOT_CONVERGED,
                             res.input_speed[q], res.input_torque[q], res.oil_temperature_c[q])

    def _solver_error(self, exc: BaseException, gear: int, speed, torque, temp) -> dict:
        c = self._counters
        c.solver_errors += 1
        c.last_error = f"{type(exc).__name__}: {exc}"[:300]
        self.get_logger().error(f"solver error: {c.last_error}", throttle_duration_sec=5.0)
        known = isinstance(exc, (ValueError, TransmissionError, ArithmeticError))
        text = f"solver error: {exc}" if known else f"internal error: {c.last_error}"
        return self._invalid(gear, text, STATUS_ERROR, speed, torque, temp)

    def _update_health(self, computed: list) -> None:
        """Health residuals of the computed samples ``(JointState, speed, torque, model loss)``
        whose message has the output joint: one detector update over them, in order, and one
        HealthResidual each."""
        rows = []
        for msg, speed, torque, model_loss in computed:
            w_out, t_out, err = self._extract(msg, self._output_joint)
            if not err:
                rows.append((msg, stamp_ns(msg.header.stamp) * 1e-9, speed, torque, w_out,
                             t_out, model_loss))
        if not rows:
            return
        hs = self._health.update(*(np.array([r[k] for r in rows]) for k in range(1, 7)))
        self._health_samples += len(rows)
        for k, row in enumerate(rows):
            out = HealthResidual(header=row[0].header)
            out.measured_loss = float(hs.measured_loss[k])
            out.model_loss = float(row[6])
            out.residual = float(hs.residual[k])
            out.sigma = float(hs.sigma[k])
            out.relative_residual = float(hs.relative_residual[k])
            out.cusum_high, out.cusum_low = float(hs.cusum_high[k]), float(hs.cusum_low[k])
            out.level = int(hs.level[k])
            out.since = float(hs.since_s[k])
            self._health_pub.publish(out)

    def _measured_temperature(self):
        """(value, '') of a fresh, finite, in-range measurement, else (None, why)."""
        cfg = self._cfg
        msg = self._temperature
        why = self._freshness(msg, cfg["temperature_timeout_s"], "oil_temperature")
        if why:
            return None, why
        t = float(msg.temperature)
        why = cfg["limits"].oil_temperature_reason(t)
        return (None, why) if why else (t, "")

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        c, self._counters = self._counters, _Counters()
        elapsed = max(time.monotonic() - c.started, 1e-9)
        cfg = self._cfg
        name = self.get_name()

        def status(concern, level, message, values):
            return DiagnosticStatus(level=level, name=f"{name}: {concern}", message=message,
                                    hardware_id=self._hardware_id,
                                    values=[KeyValue(key=k, value=str(v)) for k, v in values])

        # inputs
        states = {}
        values = []
        for what, msg, timeout in (("gear", self._gear, cfg["gear_timeout_s"]),
                                   ("oil_temperature", self._temperature,
                                    cfg["temperature_timeout_s"])):
            why = self._freshness(msg, timeout, what)
            states[what] = why
            values.append((f"{what} state", why or "fresh"))
            values.append((f"{what} age s", _fmt(self._age(msg)) if msg else "n/a"))
        if self._gear is not None:
            values.append(("gear", f"{self._gear.gear}"
                           f"{' (shift in progress)' if self._gear.shift_in_progress else ''}"))
        if self._temperature is not None:
            values.append(("oil temperature degC", _fmt(self._temperature.temperature)))
        shaft_age = (_fmt((self._now_ns() - self._last_shaft_stamp_ns) * 1e-9)
                     if self._last_shaft_stamp_ns is not None else "n/a")
        values += [("input_shaft samples", c.samples), ("input_shaft age s", shaft_age),
                   ("joint name", cfg["joint_name"]),
                   ("non-finite values", c.nonfinite), ("out-of-range values", c.out_of_range),
                   ("joint not found", c.joint_missing),
                   ("invalid header stamps", c.bad_stamp),
                   ("samples with stale/missing gear or temperature", c.stale),
                   ("samples at default oil temperature", c.default_temperature),
                   ("samples in neutral/park or shifting", c.no_loss_gear)]
        problems = []
        level = OK
        if c.samples and c.stale:
            level = ERROR
            problems.append(f"{c.stale} samples without fresh gear/temperature")
        for what, why in states.items():
            if why and not (c.samples and c.stale):
                level = max(level, WARN)
                problems.append(why)
        bad = c.nonfinite + c.out_of_range + c.joint_missing + c.bad_stamp
        if bad:
            level = max(level, WARN)
            problems.append(f"{bad} bad input values")
        if c.default_temperature:
            level = max(level, WARN)
            problems.append(f"{c.default_temperature} samples at the default oil temperature")
        if not c.samples:
            level = max(level, WARN)
            problems.append("no input_shaft samples")
        for topic, n in sorted(self._inputs.incompatible_qos.items()):
            level = max(level, WARN)
            problems.append(f"{n} {topic} publisher(s) with incompatible QoS")
        values.append(("input types", ", ".join(f"{r} {t}" for r, t in
                                                 sorted(self._inputs.types.items()))))
        values.append(("incompatible QoS publishers", ", ".join(
            f"{t} {n}" for t, n in sorted(self._inputs.incompatible_qos.items())) or "none"))
        inputs = status("inputs", level, "; ".join(problems) or "ok", values)

        # solver
        failures = c.not_converged + c.solver_errors + c.callback_errors
        solved = c.solved
        level = ERROR if failures else (WARN if c.unknown_gear else OK)
        msg = ("; ".join(s for s in (
            f"{c.not_converged} not converged" if c.not_converged else "",
            f"{c.solver_errors} solver errors" if c.solver_errors else "",
            f"{c.callback_errors} callback errors" if c.callback_errors else "",
            f"{c.unknown_gear} samples with unknown gear" if c.unknown_gear else "")
            if s) or ("ok" if solved else "no solves"))
        solver = status("solver", level, msg, [
            ("loss model", self._model_name), ("evaluator", self._evaluator_name),
            ("solves", solved),
            ("answered by the table", c.by_evaluator.get(TABLE, 0)),
            ("answered by the exact solver", c.by_evaluator.get(EXACT, 0)),
            ("not converged", c.not_converged), ("solver errors", c.solver_errors),
            ("callback errors", c.callback_errors),
            ("unknown gear samples", c.unknown_gear),
            ("last iterations", self._last_iterations), ("max iterations", c.max_iterations),
            ("max residual N*m", _fmt(c.max_residual)), ("last error", c.last_error or "none"),
            ("last status", self._last_status or "n/a"),
            ("map requests received", self._map_requests),
            ("map requests pending", self._map_pending),
            ("map requests refused busy", self._map_busy_replies)])

        # rate: arrivals, and what the sample stamps say the source sent
        in_rate, out_rate = c.samples / elapsed, c.published / elapsed
        med = statistics.median(c.solve_times) if c.solve_times else math.nan
        worst = max(c.solve_times) if c.solve_times else math.nan
        proc = statistics.median(c.process_times) if c.process_times else math.nan
        proc_worst = max(c.process_times) if c.process_times else math.nan
        proc_cpu = statistics.median(c.process_cpu_times) if c.process_cpu_times else math.nan
        load = in_rate * med if c.solve_times else 0.0
        est = estimate_drops(c.stamps, self._previous_window_stamp)
        if c.stamps:
            self._previous_window_stamp = max(c.stamps)
        share = est["dropped"] / (est["dropped"] + est["received"]) if est["received"] else 0.0
        stamp_rate = 1.0 / est["period_s"] if est["period_s"] > 0 else math.nan
        level = OK
        problems = []
        if share > DROP_ERROR:
            level = ERROR
        elif share > DROP_WARN:
            level = WARN
        if share > DROP_WARN:
            problems.append(f"~{share:.0%} of the input samples dropped (source ~{stamp_rate:.0f} "
                            f"Hz by its stamps, {in_rate:.0f} Hz received)")
        if c.samples and load > 0.8:
            level = max(level, WARN)
            problems.append(f"solver busy {load:.0%} of the time (sustainable ~{1.0 / med:.0f} "
                            "Hz)")
        message = "; ".join(problems) or ("ok" if c.samples else "no input")
        rate = status("rate", level, message, [
            ("input rate Hz", f"{in_rate:.2f}"), ("output rate Hz", f"{out_rate:.2f}"),
            ("valid output rate Hz", f"{c.valid / elapsed:.2f}"),
            ("input rate by stamps Hz", f"{stamp_rate:.2f}"),
            ("dropped samples estimate", f"{est['dropped']:.0f}"),
            ("dropped share", f"{share:.4f}"),
            ("input pauses", est["pauses"]),
            ("solve time median ms", f"{med * 1e3:.3f}"),
            ("solve time max ms", f"{worst * 1e3:.3f}"),
            ("processing time median ms", f"{proc * 1e3:.3f}"),
            ("processing time max ms", f"{proc_worst * 1e3:.3f}"),
            ("processing cpu time median ms", f"{proc_cpu * 1e3:.3f}"),
            ("solver load", f"{load:.3f}"), ("window s", f"{elapsed:.3f}")])

        det = self._health
        if self._health_samples:
            hl = {health.OK: OK, health.WARN: WARN, health.ERROR: ERROR}[det.level]
            side = "excess loss" if det.s_high >= det.s_low else "loss below the model"
            hmsg = ("ok" if det.level == health.OK else
                    f"{side}: smoothed residual {det.relative_residual:+.1%} of the model loss "
                    f"since stamp {det.since_s:.3f} s")
        else:
            hl, hmsg = OK, f"output shaft not measured (joint '{self._output_joint}')"
        health_status = status("health", hl, hmsg, [
            ("level", health.LEVEL_NAMES[det.level]),
            ("since stamp s", _fmt(det.since_s) if det.since_s is not None else "n/a"),
            ("last residual W", _fmt(det.last_residual)),
            ("relative residual", _fmt(det.relative_residual)),
            ("cusum high sigma", _fmt(det.s_high)), ("cusum low sigma", _fmt(det.s_low)),
            ("samples with output shaft", self._health_samples),
            ("output joint", self._output_joint),
            ("torque uncertainty pct", _fmt(det.params.torque_uncertainty_pct))])
        arr = DiagnosticArray(status=[inputs, solver, rate, health_status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    # ------------------------------------------------------------------ service
    def _on_compute_map(self, request, response):
        """Admission (immediate 'busy' beyond max_pending_map_requests), then one map at a time;
        every request gets a response."""
        response.success, response.maps = False, []
        response.oil_temperature, response.loss_model = math.nan, self._model_name
        limit = int(self._cfg["max_pending_map_requests"])
        with self._map_admission:
            self._map_requests += 1
            if self._map_pending >= limit:
                self._map_busy_replies += 1
                response.message = (f"{BUSY}: {self._map_pending} map request(s) pending "
                                    f"(max_pending_map_requests {limit}); retry later")
                return response
            self._map_pending += 1
        try:
            with self._map_lock:
                return self._compute_map(request, response)
        except Exception as exc:  # noqa: BLE001  always answer
            response.success, response.maps = False, []
            response.message = f"internal error: {type(exc).__name__}: {exc}"[:500]
            self.get_logger().error(f"compute_loss_map failed: {response.message}")
            return response
        finally:
            with self._map_admission:
                self._map_pending -= 1

    def _compute_map(self, request, response):
        try:
            gears, speeds, torques, temp, note = self._check_map_request(request)
        except ValueError as exc:
            response.message = str(exc)
            self.get_logger().warning(f"compute_loss_map rejected: {exc}")
            return response
        W, T = np.meshgrid(speeds, torques, indexing="ij")
        W, T = W.ravel(), T.ravel()
        maps = []
        answered: dict[str, int] = {}   # grid points by the evaluator that answered
        g = None
        try:
            for g in gears:
                parts = {k: np.empty(W.size) for k in ("total", "mesh", "bearing", "eff")}
                for a in range(0, W.size, MAP_BLOCK_POINTS):  # bounded working memory
                    w, t = W[a:a + MAP_BLOCK_POINTS], T[a:a + MAP_BLOCK_POINTS]
                    res = self._map_evaluator.evaluate(np.full(w.size, g), w, t,
                                                       np.full(w.size, temp))
                    res.min_power_for_efficiency = self._base_limits.min_power_for_efficiency
                    failed = np.count_nonzero(~(res.valid & res.converged))
                    if failed:
                        raise ArithmeticError(f"{loss_message.NOT_CONVERGED} at {failed} of "
                                              f"{w.size} grid points")
                    b = a + w.size
                    parts["total"][a:b] = res.total_loss
                    parts["mesh"][a:b] = res.mesh_loss
                    parts["bearing"][a:b] = res.bearing_loss
                    parts["eff"][a:b] = res.efficiency  # the core's efficiency rule
                    for name, count in zip(*np.unique(res.evaluator, return_counts=True)):
                        answered[str(name)] = answered.get(str(name), 0) + int(count)
                maps.append(LossMap(
                    gear=g, input_speeds=speeds.tolist(), input_torques=torques.tolist(),
                    total_loss=parts["total"].tolist(), mesh_loss=parts["mesh"].tolist(),
                    bearing_loss=parts["bearing"].tolist(), efficiency=parts["eff"].tolist(),
                    rows=int(speeds.size), cols=int(torques.size)))
        except (ValueError, TransmissionError, ArithmeticError) as exc:
            response.message = f"gear {g}: {exc}"
            self.get_logger().error(f"compute_loss_map failed: {response.message}")
            return response
        response.success, response.maps = True, maps
        response.oil_temperature = float(temp)
        response.message = "ok" + note + "; evaluator " + ", ".join(
            f"{name} {count} points" for name, count in sorted(answered.items()))
        return response

    def _check_map_request(self, request):
        cfg = self._cfg
        limits = cfg["limits"]
        trans = self._map_model.transmission
        n_g, n_w, n_t = len(request.gears), len(request.input_speeds), len(request.input_torques)
        if not n_w or not n_t:
            raise ValueError("empty speed or torque grid")
        gears = [int(g) for g in request.gears] or list(trans.forward_gears)
        points = len(gears) * n_w * n_t  # checked before any array is built from the request
        if points > cfg["max_map_points"]:
            raise ValueError(f"too many points: {len(gears)} gears x {n_w} speeds x "
                             f"{n_t} torques = {points} > max_map_points "
                             f"{cfg['max_map_points']} (ceiling {MAP_POINTS_CEILING})")
        speeds = np.asarray(request.input_speeds, dtype=float)
        torques = np.asarray(request.input_torques, dtype=float)
        if not (np.all(np.isfinite(speeds)) and np.all(np.isfinite(torques))):
            raise ValueError("speed and torque grids must be finite (no NaN/inf)")
        lo, hi = limits.min_input_speed, limits.max_input_speed
        if speeds.min() < lo or speeds.max() > hi:
            raise ValueError(f"input speeds must be within [{lo:g}, {hi:g}] rad/s "
                             "(parameters min_input_speed/max_input_speed)")
        if np.abs(torques).max() > limits.max_input_torque:
            raise ValueError(f"input torques must be within [{-limits.max_input_torque:g}, "
                             f"{limits.max_input_torque:g}] N*m (parameter max_input_torque)")
        unknown = [g for g in gears if g not in self._known_gears]
        if unknown or n_g > 256:
            raise ValueError(f"unknown gear(s) {unknown} (known: {list(self._known_gears)}; "
                             "0 = neutral has no map)")
        temp, note = float(request.oil_temperature), ""
        if math.isnan(temp):
            measured, why = self._measured_temperature()
            if measured is not None:
                temp, note = measured, f" (measured oil temperature {measured:g} degC)"
            else:
                temp = cfg["default_oil_temperature_c"]
                note = f" (default oil temperature {temp:g} degC: {why})"
        elif not math.isfinite(temp):
            raise ValueError("oil temperature must be finite, or NaN for the latest measurement")
        why = limits.oil_temperature_reason(temp)
        if why:
            raise ValueError(why)
        return gears, speeds, torques, temp, note


def freeze_configured_objects() -> None:
    """Take everything allocated so far out of the cyclic garbage collector's passes
    (:func:`gc.freeze`, after one collection): the transmission model, its loss table and
    rclpy's objects of a configured node live as long as its configuration. Otherwise every
    full (generation 2) collection walks them all from inside a callback: measured in-process
    with the bundled 8-speed and the table evaluator (about 65 000 tracked objects), one full
    collection per ~20 000 callbacks paused the node for 48 ms, while every callback of that run
    took at most 1.8 ms with the objects frozen. Objects created later are collected as usual;
    a managed node's cleanup unfreezes them (:func:`gc.unfreeze`) so that a released
    configuration is collected."""
    gc.collect()
    gc.freeze()


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    text = lines[0] if lines else ""
    return text if isinstance(exc, (ValueError, TransmissionError, OSError)) and text \
        else f"{type(exc).__name__}: {text}".rstrip(": ")


def _check_params_files(argv) -> None:
    """A missing or unreadable ``--params-file`` as one line (rcl's own message is several)."""
    args = list(argv or [])
    for i, a in enumerate(args[:-1]):
        if a == "--params-file":
            path = args[i + 1]
            try:
                with open(path, "rb"):
                    pass
            except OSError as exc:
                raise ValueError(f"--params-file {path}: {exc.strerror or exc}") from None


def _spin(executor, logger=None) -> bool:
    """Spin until shutdown; an exception out of the executor is logged and spinning resumes
    (callbacks are guarded; this is the last net). True if a signal (SIGINT: KeyboardInterrupt)
    ended it."""
    while True:
        try:
            executor.spin()
            return False
        except KeyboardInterrupt:
            return True
        except ExternalShutdownException:
            return False
        except Exception as exc:  # noqa: BLE001
            if not executor.context.ok():
                return False
            if logger is not None:
                logger.error(f"executor: {_one_line(exc)}", throttle_duration_sec=5.0)


#: longest wait, after a signal, for rclpy's signal thread to have shut the context down, s
SIGNAL_SHUTDOWN_WAIT_S = 2.0


def _wait_for_signal_shutdown(context, timeout_s: float = SIGNAL_SHUTDOWN_WAIT_S) -> None:
    """After SIGINT, wait until rclpy's own signal handling has finished before anything is
    torn down.

    rclpy's C signal handler first chains to Python's (the KeyboardInterrupt in this thread),
    then wakes its signal thread, which triggers the executors' SIGINT guard conditions (a
    lock-free walk of a global list) and then shuts the contexts down. Destroying an executor
    unregisters and destroys its guard condition (freeing that list) and destroying a node
    finalizes rcl entities: done while the signal thread is still walking the list or shutting
    the context down, this crashed the process (SIGSEGV at exit after SIGINT, seen on a loaded
    machine, where that thread runs late). The context being shut down is its last step."""
    deadline = time.monotonic() + timeout_s
    while context.ok() and time.monotonic() < deadline:
        time.sleep(0.01)


PARAMETERS_FILE = Path(__file__).resolve().parent / "config" / "monitor.yaml"


def build_parser(prog: str = "gearloss-monitor") -> argparse.ArgumentParser:
    """The command line of the node: only ``--help``; everything else is ROS arguments. The help
    lists the parameters with their defaults from ``config/monitor.yaml`` (the installed copy)."""
    lines = []
    for line in PARAMETERS_FILE.read_text().splitlines():
        stripped = line.strip()
        if ":" in stripped and not stripped.startswith(("#", "/", "ros__parameters")):
            lines.append("  " + stripped)
    return argparse.ArgumentParser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Live mechanical power-loss breakdown of the transmission (ROS 2 node "
                    f"{NODE_NAME}): subscribes input_shaft, gear, oil_temperature; publishes "
                    "losses and /diagnostics; serves compute_loss_map.",
        epilog="ROS arguments follow --ros-args, e.g.\n"
               f"  {prog} --ros-args -r __ns:=/tcu -p use_sim_time:=true "
               "--params-file monitor.yaml\n\n"
               "parameters (-p NAME:=VALUE) and their defaults:\n" + "\n".join(lines))


def main(args=None, node_class=None) -> int:
    """Entry point of ``gearloss-monitor`` (accepts ``--ros-args``); returns the exit code:
    0 after a signal, 1 for a bad start-up configuration (one line on stderr).
    ``node_class`` (default :class:`GearLossMonitor`) is what the managed variant passes."""
    argv = list(args if args is not None else sys.argv)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    prog = Path(argv[0]).name if argv and not argv[0].endswith(".py") else "gearloss-monitor"
    build_parser(prog).parse_args(own)   # --help exits here, before ROS is initialised
    node = None
    executor = map_executor = map_thread = None
    code = 0
    interrupted = False
    try:
        try:
            _check_params_files(argv)
            rclpy.init(args=argv)
            node = (node_class or GearLossMonitor)()
            freeze_configured_objects()
        except KeyboardInterrupt:
            interrupted = True
            return 0
        except ExternalShutdownException:
            return 0
        except RecursionError:
            print(f"{NODE_NAME}: error: configuration nested too deeply (transmission_file "
                  "or parameters)", file=sys.stderr)
            return 1
        except Exception as exc:  # noqa: BLE001  bad configuration: say so, no traceback
            print(f"{NODE_NAME}: error: {_one_line(exc)}", file=sys.stderr)
            return 1
        map_executor = MultiThreadedExecutor(num_threads=MAP_QUEUE_CEILING + 1)
        map_executor.add_node(node.map_server)
        map_thread = threading.Thread(target=_spin, args=(map_executor, node.get_logger()),
                                      name="compute_loss_map", daemon=True)
        map_thread.start()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        interrupted = _spin(executor, node.get_logger())
    except KeyboardInterrupt:
        interrupted = True
    except ExternalShutdownException:
        pass
    finally:
        if interrupted:
            _wait_for_signal_shutdown(rclpy.get_default_context())
        for ex in (executor, map_executor):
            if ex is not None:
                ex.shutdown(timeout_sec=5.0)
        if map_thread is not None:
            # the map thread must have left rcl before its node is destroyed (destroying under a
            # waiting executor can crash on a loaded machine); a map in progress is waited for
            map_thread.join(timeout=30.0)
        if node is not None and not (map_thread is not None and map_thread.is_alive()):
            node.map_server.destroy_node()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
