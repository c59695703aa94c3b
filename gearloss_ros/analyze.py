"""``gearloss analyze BAG --out DIR``: offline loss analysis of a recorded drive-cycle bag.

Reads a rosbag2 bag (MCAP) with ``rosbags`` (pure Python — this module never imports rclpy), pairs
every ``/input_shaft`` sample with the latest ``/gear`` and ``/oil_temperature`` message, computes
the losses with the core's evaluators (``--evaluator table``, the default: the cached loss table,
the exact solver outside its domain or when the model's parameters differ from the table's;
``--evaluator exact``: the converged power flow for every sample; samples grouped by gear, one
vectorised evaluation per block of ``--chunk`` points), and writes into DIR:

* ``losses/``     rosbag2 MCAP bag, topic ``/losses`` (``gearloss_msgs/msg/GearTrainLoss``), one
  message per sample, header stamp = the sample's stamp, bag time = its sync time; written with
  chunk and data CRCs (:func:`gearloss_ros.bagio.write_topic`);
  fields built by :mod:`gearloss_ros.loss_message` (the same mapping as the live node), the
  ``evaluator`` field naming what produced them; serialized in bulk
  (:mod:`gearloss_ros.cdr_columns`);
* ``summary.json`` energies, times, samples per evaluator (``evaluator_counts``) and the time
  breakdown (``timings_s``, printed with --timings);
* ``cycle.png``   speed, torque, gear, oil temperature and losses over time (unless --no-plot);
* ``losses.csv``  the time series as text, with an ``evaluator`` column — only with ``--csv``:
  the bag holds the same values, and for a long cycle the CSV is the costliest output (the
  1800 s WLTC: 78 MB, about as long as everything else together).

cycle.png and losses.csv are written by a forked worker process (:class:`OutputWorker`) while
this one serializes and writes the bag, when a core is free for it; an error there fails the
run like any other.

Validity — the node's rules, with the same parameters and defaults
(:mod:`gearloss_core.gearbox.validity`): the same checks in the same order, the same status codes and
texts; the gear and oil-temperature timeouts (``--gear-timeout-s``, ``--oil-temperature-timeout-s``,
defaults :class:`~gearloss_core.gearbox.validity.Timeouts`), the operating limits of the transmission file
and the lubricant (options narrow them), ``--default-oil-temp-c`` as the node's
``use_default_oil_temperature``. Pairing ("latest value", as the node): for a shaft sample at
time t, the gear state and oil temperature are those of the message with the latest header stamp
<= t (``--sync stamp``, the default), or — ``--sync receive`` — of the last message *received*
(bag time) before the sample was received, which is what a live node fed in recording order sees;
their age is t minus their header stamp (the node: its clock minus the stamp).

Stream anomalies (each counted in ``summary.json`` under ``anomalies``):

* only the configured joint (``--joint-name``) is used: a JointState that does not name it is
  another joint's message of a multi-joint stream and is no sample (``messages_without_joint``);
* a negative, unset (zero) or malformed header stamp makes the sample invalid, as in the node;
  if no sample has a usable stamp, the bag is refused with a message;
* samples are ordered by the sync time (``out_of_order_samples`` counts those recorded late);
* of samples with the same sync time the last recorded is used, the others are invalid
  (``duplicate_samples``);
* gaps: see the energy rule (``gaps``, ``gap_time_not_integrated_s``).

Energy rule (one rule for every quantity): each sample's power is held until the next sample
(zero-order hold, like the node's latest-value output): E = sum_i P_i * dt_i with
dt_i = t_(i+1) - t_i >= 0 on the sync times in order. A hold longer than ``--max-gap-s`` (default
5 median sample periods) is a gap in the stream: the sample is held one median period and the rest
is not integrated. The last sample is held one median period; duplicated times and unusable
stamps are held zero. Only valid samples (a converged loss) contribute; invalid samples count
zero. So every interval is non-negative and bounded, and a drive-only cycle with valid samples
has a positive input energy. Because the rule is linear and every counted sample satisfies
P_in - P_out = sum of its component losses (to the solver tolerance), E_in - E_out = E_loss and
the component energies add up to E_loss.

Outputs are atomic (:mod:`gearloss_core.outputs`): written into a hidden staging sibling and
renamed at the end; an --out that is, contains or lies inside the bag is refused, a non-empty
--out needs ``--force`` (and is replaced only if it is a previous result). The bag must be a
regular .mcap file or a rosbag2 directory (a FIFO is refused, not read); it is checked with the
integrity check shared with ``gearloss-replay`` (:func:`gearloss_ros.bagio.check_integrity`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gearloss_core.analysis import health
from gearloss_core.chain import EVALUATORS
from gearloss_core.evaluation.evaluators import EXACT, TABLE, SampleLosses
from gearloss_core.extras import MissingExtraError, missing_extra_message
from gearloss_core.outputs import OutputError, atomic_output_dir, check_output_dir
from gearloss_core.gearbox.transmission import TransmissionError, gear_label
from gearloss_core.gearbox.validity import (RPM, OperatingLimits, Status, Timeouts, check_samples,
                                     joint_without_data)

from . import bagio, cdr_columns, csv_columns
from . import loss_message as lm
from .loss_message import (STATUS_INVALID_INPUT, STATUS_NO_GEAR, STATUS_NO_OIL_TEMPERATURE,
                           STATUS_NOT_CONVERGED, STATUS_OK, STATUS_UNKNOWN_GEAR)

#: default gap limit of the energy rule, in median sample periods (option --max-gap-s)
MAX_GAP_PERIODS = 5.0
#: status of a sample whose sync time another, later recorded sample repeats
DUPLICATE = "duplicate sample time (a later sample has the same time)"
ENERGY_RULE = ("zero-order hold: E = sum P_i dt_i over valid samples, dt_i = next sample time - "
               "sample time (sync time, samples ordered by it); a hold longer than max_gap_s is a "
               "gap: held one median period, the rest not integrated; the last sample is held one "
               "median period; duplicated times and unusable stamps are held zero; invalid "
               "samples contribute zero")
DEFAULT_CHUNK = 4096
#: status of a sample whose power flow did not converge (the node appends the solver's message)
SOLVER_FAILED = lm.NOT_CONVERGED
MESH_KINDS = ("sun_planet", "ring_planet")
PARTS = ("sliding", "rolling")


# ------------------------------------------------------------------------------ progress
class Progress:
    """Plain-text progress on stderr (``\\r``-updated); silent unless enabled."""

    def __init__(self, total: int, enabled: bool, label: str = "solving"):
        self.total, self.enabled, self.label = max(int(total), 1), enabled, label
        self.done = 0
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, n: int) -> None:
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        frac = min(self.done / self.total, 1.0)
        bar = "#" * int(30 * frac)
        el = now - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}% {self.done}/{self.total}"
                         f"  {el:6.1f} s elapsed, ~{eta:5.0f} s left ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


# ------------------------------------------------------------------------------ outputs
def require_installed(module: str, needed_for: str) -> None:
    """Raise :class:`~gearloss_core.extras.MissingExtraError` (naming the extra) if ``module``
    is not installed — without importing it here (the output worker imports matplotlib)."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise MissingExtraError(missing_extra_message(ModuleNotFoundError(name=module),
                                                      needed_for), name=module)


def _end_with_parent(parent_pid: int) -> None:
    """Linux: this (forked) process gets SIGKILL when its parent ``parent_pid`` ends (prctl
    PR_SET_PDEATHSIG); elsewhere nothing."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import os
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:   # the parent ended before the call
        os._exit(1)


#: cores that must be idle for the output worker (``parallel_outputs`` None): the 1-minute load
#: average must be below the number of cores minus this (the analysis itself counts as one)
FREE_CORES_FOR_WORKER = 0.5


def core_free() -> bool:
    """A core is free for the output worker: the 1-minute load average is below the number of
    cores minus :data:`FREE_CORES_FOR_WORKER` (True where the load average is unknown)."""
    import os

    try:
        load = os.getloadavg()[0]
    except (OSError, AttributeError):
        return True
    return load < (os.cpu_count() or 1) - FREE_CORES_FOR_WORKER


class OutputWorker:
    """Output files written by a forked child process while this one writes the bag.

    ``jobs``: (name, function) pairs, run in order; each writes its file into the staging
    directory of :func:`~gearloss_core.outputs.atomic_output_dir`. The child is a fork (it
    has the arrays without copying or pickling them) started by :meth:`__init__`;
    :meth:`result` waits for it and returns the seconds each job took, or raises the child's
    exception (a child that died without one, e.g. killed for memory:
    :class:`~gearloss_core.outputs.OutputError` with its exit code), so a failed plot or CSV
    fails the run and the staging directory is removed as for any error. :meth:`cancel`
    (always called, ``finally``) stops a child that is still running when this process fails,
    before the staging directory is removed; on Linux the child also ends with this process
    if that is killed (``PR_SET_PDEATHSIG``), so a killed run leaves no writer behind.

    The jobs run in this process, in :meth:`result`, when ``parallel`` is False — or None (the
    default) and no core is free (:func:`core_free`: the fork costs CPU time and gains nothing
    when the cores are busy anyway) —, when the ``fork`` start method does not exist (Windows),
    in a daemonic process (a Dask worker of a fleet run: it may not have children) or when
    other threads run (forking them is unsafe).
    """

    def __init__(self, jobs: list, parallel: bool | None = None):
        import multiprocessing as mp
        import os
        import threading

        self.jobs = list(jobs)
        self.proc = None
        self._conn = None
        #: the jobs run in a child process (else in this one, in :meth:`result`)
        self.forked = False
        if parallel is None:
            parallel = core_free()
        if not (self.jobs and parallel and "fork" in mp.get_all_start_methods()
                and not mp.current_process().daemon and threading.active_count() == 1):
            return
        ctx = mp.get_context("fork")
        self._parent_pid = os.getpid()
        self._conn, child_end = ctx.Pipe(duplex=False)
        sys.stdout.flush()   # the child flushes its copies of the buffers when it ends
        sys.stderr.flush()
        self.proc = ctx.Process(target=self._child, args=(child_end,), daemon=True,
                                name="gearloss-outputs")
        self.proc.start()
        child_end.close()
        self.forked = True

    def _run(self) -> dict[str, float]:
        times = {}
        for name, job in self.jobs:
            t = time.perf_counter()
            job()
            times[name] = time.perf_counter() - t
        return times

    def _child(self, conn) -> None:
        _end_with_parent(self._parent_pid)
        try:
            message: tuple = ("ok", self._run())
        except BaseException as exc:  # noqa: BLE001  every failure goes to the parent
            message = ("error", exc)
        try:
            conn.send(message)
        except Exception:  # noqa: BLE001  an exception that cannot be pickled: its text
            exc = message[1]
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
        conn.close()

    def result(self) -> dict[str, float]:
        """Seconds per job; raises the exception of a job that failed."""
        if self.proc is None:
            return self._run()
        names = ", ".join(n for n, _ in self.jobs)
        try:
            kind, payload = self._conn.recv()
        except EOFError:   # the child ended without a word (killed, out of memory)
            kind, payload = "died", None
        self.proc.join()
        self._conn.close()
        code, self.proc = self.proc.exitcode, None
        if kind == "error":
            raise payload
        if kind != "ok" or code != 0:
            how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            raise OutputError(f"the output worker writing {names} ended ({how}) before it "
                              "finished")
        return payload

    def cancel(self) -> None:
        """Stop a child that is still running (this process failed first)."""
        if self.proc is not None:
            self.proc.terminate()
            self.proc.join()
            self._conn.close()
            self.proc = None


# ------------------------------------------------------------------------------ samples
@dataclass
class Samples:
    """The shaft samples of the configured joint in the order of the sync time, with every
    anomaly found on the way (see :func:`prepare`)."""

    order: np.ndarray          #: indices into the BagInputs shaft arrays, in sync-time order
    time_ns: np.ndarray        #: sync time of each sample (stamp or receive time), ns
    stamp_ok: np.ndarray       #: bool: the header stamp is usable
    stamp_reason: np.ndarray   #: '' or why the stamp is not
    duplicate: np.ndarray      #: bool: another sample has the same sync time and comes later
    anomalies: dict


def prepare(inp: bagio.BagInputs, sync: str = "stamp", joint_name: str = "input_shaft"):
    """Select the configured joint's samples and order them by the sync time.

    * A JointState without the joint is another joint's message (a multi-joint stream): it is no
      sample of the input shaft and is left out (counted: ``messages_without_joint``).
    * A header stamp that is negative, has nanosec >= 1e9 or is zero (unset) makes the sample
      invalid (as in the node); with ``--sync stamp`` it is placed by its receive time.
    * Samples out of order (a sync time below an earlier one) are ordered by the sync time
      (stable; counted: ``out_of_order_samples``).
    * Samples with the same sync time: the last recorded is used, the others are invalid
      ("duplicate sample time", counted: ``duplicate_samples``).
    """
    if sync not in ("stamp", "receive"):
        raise ValueError(f"--sync must be 'stamp' or 'receive', not {sync!r}")
    keep = np.flatnonzero(inp.joint_found)
    n_other = int(inp.joint_found.size - keep.size)
    if keep.size == 0:
        raise bagio.BagError(f"{inp.path}: no /input_shaft message names the joint "
                             f"'{joint_name}' (see --joint-name)")
    sec, nsec = inp.shaft_sec[keep], inp.shaft_nanosec[keep]
    # the usual case vectorised; lm.stamp_problem words the few bad ones
    bad = (sec < 0) | (nsec < 0) | (nsec >= 1_000_000_000) | ((sec == 0) & (nsec == 0))
    reason = np.full(sec.size, "", dtype=object)
    for i in np.flatnonzero(bad):
        reason[i] = lm.stamp_problem(sec[i], nsec[i])
    stamp_ok = reason == ""
    if not stamp_ok.any():
        raise bagio.BagError(f"{inp.path}: no /input_shaft sample has a usable header stamp "
                             f"(first: {reason[0]}): none can get a loss (the node refuses such "
                             "samples too)")
    if sync == "stamp":
        t = np.where(stamp_ok, inp.shaft_stamp[keep], inp.shaft_recv[keep])
    else:
        t = inp.shaft_recv[keep]
    t = t.astype(np.int64)
    running_max = np.maximum.accumulate(t)
    out_of_order = int(np.count_nonzero(t[1:] < running_max[:-1]))
    o = np.argsort(t, kind="stable")
    t, stamp_ok, reason = t[o], stamp_ok[o], reason[o]
    dup = np.zeros(t.size, dtype=bool)
    dup[:-1] = t[1:] == t[:-1]
    anomalies = {
        "messages_without_joint": n_other,
        "out_of_order_samples": out_of_order,
        "duplicate_samples": int(dup.sum()),
        "invalid_stamps": int((~stamp_ok).sum()),
        "zero_stamps": int(np.count_nonzero((sec == 0) & (nsec == 0))),
        "negative_stamps": int(np.count_nonzero(sec < 0)),
    }
    return Samples(order=keep[o], time_ns=t, stamp_ok=stamp_ok, stamp_reason=reason,
                   duplicate=dup, anomalies=anomalies)


def pair_inputs(inp: bagio.BagInputs, smp: Samples, model, sync: str = "stamp",
                joint_name="input_shaft", limits=None, timeouts: Timeouts | None = None,
                default_oil_temperature_c: float | None = None):
    """Per sample (in :class:`Samples` order): gear, shift flag, oil temperature and the node's
    verdict (:func:`gearloss_core.gearbox.validity.check_samples` with the same timeouts and limits).

    The gear state and oil temperature of a sample are those of the message with the latest
    header stamp <= the sample's stamp (``sync`` 'stamp'), or the last one received before the
    sample was received ('receive'). Their age is the sample's sync time minus their header
    stamp — the node's "clock minus stamp", with the sample time as the clock."""
    timeouts = timeouts or Timeouts()
    limits = limits or model.limits
    n = smp.order.size
    q = smp.time_ns
    if sync == "stamp":
        gt, tt = inp.gear_stamp, inp.temp_stamp
    else:
        gt, tt = inp.gear_recv, inp.temp_recv
    gi = bagio.latest_index(gt, q) if gt.size else np.full(n, -1)
    ti = bagio.latest_index(tt, q) if tt.size else np.full(n, -1)
    has_g, has_t = gi >= 0, ti >= 0
    gear = np.where(has_g, inp.gear[np.clip(gi, 0, None)] if inp.gear.size else 0, 0)
    shift = np.where(has_g, inp.shift[np.clip(gi, 0, None)] if inp.shift.size else False, False)
    temp = np.where(has_t, inp.temperature[np.clip(ti, 0, None)] if inp.temperature.size
                    else np.nan, np.nan)
    gear_age = np.where(has_g, (q - (inp.gear_stamp[np.clip(gi, 0, None)] if inp.gear.size
                                     else 0)) * 1e-9, np.nan)
    temp_age = np.where(has_t, (q - (inp.temp_stamp[np.clip(ti, 0, None)]
                                     if inp.temperature.size else 0)) * 1e-9, np.nan)
    speed, torque = inp.speed[smp.order], inp.torque[smp.order]
    # the validity contract addresses numbered gears (a named range such as M1 of the file is
    # not a gear number a TCU publishes)
    v = check_samples(limits, gear, speed, torque, temp, model.transmission.numbered_gears, shift,
                      gear_age_s=gear_age, oil_temperature_age_s=temp_age, timeouts=timeouts,
                      default_oil_temperature_c=default_oil_temperature_c)
    status, code = v.reason.copy(), v.status.copy()

    def mark(mask, text, number):
        status[mask] = text
        code[mask] = number

    # checks the node makes before the contract's (later marks take precedence): the stamp,
    # the joint's data; the analyzer's own: duplicated sample times
    mark(smp.duplicate, DUPLICATE, STATUS_INVALID_INPUT)
    no_data = ~inp.joint_data[smp.order]
    mark(no_data, joint_without_data(joint_name), STATUS_INVALID_INPUT)
    if inp.shaft_error is not None:   # speed and torque on two topics: the pairing's reason
        errors = inp.shaft_error[smp.order]
        status[no_data] = errors[no_data]
    bad = ~smp.stamp_ok
    status[bad] = smp.stamp_reason[bad]
    code[bad] = STATUS_INVALID_INPUT
    valid = v.valid & ~smp.duplicate & ~no_data & smp.stamp_ok
    return (gear.astype(int), shift.astype(bool), v.oil_temperature_c.astype(float), valid,
            status, code.astype(np.uint8))


def evaluate_samples(model, gears, speeds, torques, temps, valid, chunk=DEFAULT_CHUNK,
                     progress: Progress | None = None, evaluator: str | None = None):
    """Losses of the valid samples with the model's evaluator (``evaluator`` "table" or "exact"
    overrides it): :class:`~gearloss_core.evaluation.evaluators.TableEvaluator` (the loss table, the exact
    solver outside its domain or when the model's parameters differ from the table's) or
    :class:`~gearloss_core.evaluation.evaluators.ExactEvaluator`. The samples are grouped by gear and
    evaluated in blocks of ``chunk`` points (bounds the exact solver's memory); points that do
    not converge keep their result with ``converged`` false (:func:`analyze` makes them invalid,
    as the node does). Returns (SampleLosses over all samples, unknown): ``unknown`` maps the
    samples of a gear whose gear train cannot be built to the reason (UNKNOWN_GEAR)."""
    ev = model.exact if evaluator == EXACT else model.evaluator if evaluator in (None, TABLE) \
        else None
    if ev is None:
        raise ValueError(f"--evaluator must be one of {', '.join(EVALUATORS)}, not {evaluator!r}")
    gears = np.asarray(gears, dtype=int)
    ok = np.asarray(valid, bool).copy()
    unknown: dict[str, np.ndarray] = {}
    for g in np.unique(gears[ok]):
        try:  # a gear whose state is invalid gets no loss, like an unknown gear
            model.train(int(g))
        except TransmissionError as exc:
            bad = ok & (gears == g)
            unknown[str(exc)] = bad
            ok &= ~bad
    # all samples, none computed (the evaluator allocates the arrays), then filled block-wise
    out = ev.evaluate(gears, speeds, torques, temps, valid=np.zeros(gears.size, bool))
    idx = np.flatnonzero(ok)
    idx = idx[np.argsort(gears[idx], kind="stable")]
    for a in range(0, idx.size, chunk):
        sub = idx[a:a + chunk]
        part = ev.evaluate(gears[sub], speeds[sub], torques[sub], temps[sub])
        for f in dataclasses.fields(part):
            v = getattr(part, f.name)
            if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == sub.size:
                getattr(out, f.name)[sub] = v
        if progress is not None:
            progress.update(sub.size)
    out.min_power_for_efficiency = model.limits.min_power_for_efficiency
    return out, unknown


def series(res: SampleLosses, stage_names) -> dict[str, np.ndarray]:
    """Arrays over all samples (NaN where no loss) of every reported quantity, from the
    evaluators' component columns."""
    s = {
        "input_speed": res.input_speed.copy(),
        "input_torque": res.input_torque.copy(),
        "input_power": res.input_power,
        "output_speed": res.output_speed,
        "output_torque": res.output_torque,
        "output_power": res.output_power,
        "total_loss": res.total_loss,
        "mesh_loss": res.mesh_loss,
        "bearing_loss": res.bearing_loss,
        "efficiency": res.efficiency,
        "converged": res.valid & res.converged,
    }
    stage_loss = res.stage_loss()
    for j, name in enumerate(stage_names):
        s[f"{name}_total_w"] = stage_loss[:, j]
        for kind in MESH_KINDS:
            kinds = lm.SUN_PLANET_KINDS if kind == "sun_planet" else lm.RING_PLANET_KINDS
            for part in PARTS:
                s[f"{name}_{kind}_{part}_w"] = res.mesh_kind_w(name, kinds, part)
        s[f"{name}_bearings_w"] = res.component(f"{name}.bearings")
    for kind in MESH_KINDS:
        for part in PARTS:
            s[f"{kind}_{part}_w"] = sum(s[f"{n}_{kind}_{part}_w"] for n in stage_names)
    s.update(spin_series(res))
    return s


#: Load-independent series (W) in losses.csv and their energies in summary.json.
SPIN_COLUMNS = ("load_dependent_loss", "load_independent_loss", "clutch_drag_loss",
                "bearing_no_load_loss", "seal_loss")


def open_element_mask(res: SampleLosses) -> np.ndarray:
    """(n, E) bool: shift element k (``layout.open_elements``) is open (has a slip) in sample i."""
    assert res.element_slip is not None   # set by every evaluator
    return res.valid[:, None] & np.isfinite(res.element_slip)


def spin_series(res: SampleLosses) -> dict[str, np.ndarray]:
    """Load-dependent vs load-independent losses and the drag of each shift element that is
    open in some sample with a loss (0 where engaged; NaN where no loss was computed)."""
    s = {c: getattr(res, c) for c in SPIN_COLUMNS}
    used = open_element_mask(res).any(axis=0)
    loss = res.element_loss
    for k in np.argsort(res.layout.open_elements):
        if used[k]:
            e = res.layout.open_elements[k]
            s[f"drag_{e}_w"] = loss[:, k]
    return s


def hold_intervals(time_ns: np.ndarray, integrable=None, max_gap_s: float | None = None):
    """dt_i of the energy rule, s: the zero-order hold of sample i until the next sample.

    ``time_ns`` must be sorted (sync-time order). The source period is the median of the
    positive differences of consecutive integrable samples (``integrable``: bool mask; default all).
    A hold longer than ``max_gap_s`` (default ``MAX_GAP_PERIODS`` periods) is a gap: the sample
    is held for one period and the rest is not integrated. The last sample is held one period.
    Samples that are not integrable get dt = 0. Every dt is finite and in [0, max(period,
    max_gap)].

    Returns (dt, period_s, gaps) with gaps = (count, time not integrated s, limit s).
    """
    t = np.asarray(time_ns, dtype=np.int64)
    ok = np.ones(t.size, bool) if integrable is None else np.asarray(integrable, bool)
    idx = np.flatnonzero(ok)
    dt = np.zeros(t.size)
    if idx.size == 0:
        return dt, math.nan, (0, 0.0, max_gap_s if max_gap_s is not None else math.nan)
    d = np.diff(t[idx]) / 1e9
    pos = d[d > 0]
    if pos.size == 0:
        raise bagio.BagError("cannot integrate energies: no two samples with distinct times "
                             "(the sample period is unknown)")
    period = float(np.median(pos))
    limit = MAX_GAP_PERIODS * period if max_gap_s is None else float(max_gap_s)
    held = np.append(d, period)
    gap = held > limit
    hold = np.where(gap, min(period, limit), held)
    dt[idx] = hold
    lost = float(np.sum(held[gap] - hold[gap]))
    return dt, period, (int(gap.sum()), lost, limit)


def energy(power: np.ndarray, dt: np.ndarray, counted: np.ndarray) -> float:
    return float(np.sum(np.where(counted, power, 0.0) * dt))


# ------------------------------------------------------------------------------ main work
#: keys of the timing breakdown (summary.json "timings_s", printed with --timings), s
TIMING_KEYS = ("read", "solve", "health", "serialize", "write", "csv", "plot", "other", "wait",
               "total")


def analyze(bag, out, *, model, joint_name="input_shaft", sync="stamp", start_s=None,
            duration_s=None, plot=True, progress=False, chunk=DEFAULT_CHUNK,
            timeouts: Timeouts | None = None, limits=None, max_gap_s: float | None = None,
            default_oil_temperature_c: float | None = None, force: bool = False,
            output_joint: str = "output_shaft",
            health_params: health.HealthParams | None = None,
            topics: dict | None = None, types: dict | None = None,
            torque_timeout_s: float = 0.1, evaluator: str | None = None,
            write_csv: bool = False, parallel_outputs: bool | None = None) -> dict:
    """Run the analysis; write DIR/losses/, summary.json, cycle.png (unless ``plot`` is False)
    and losses.csv (if ``write_csv``, ``--csv``) atomically
    (:func:`gearloss_core.outputs.atomic_output_dir`: a staging sibling renamed at the end; an
    --out that is or contains the bag, or a non-empty --out without ``force``, is refused before
    anything is read). ``evaluator`` ("table" or "exact"; default: the model's) chooses how the
    losses are computed (:func:`evaluate_samples`). ``parallel_outputs`` True: cycle.png and
    losses.csv are written by a forked worker process while this one serializes and writes the
    bag (:class:`OutputWorker`; in this process where forking is not possible); False: in this
    process; None (default): in the worker if a core is free (:func:`core_free`). Returns the
    summary dict; its ``timings_s`` holds the breakdown :data:`TIMING_KEYS`."""
    t_wall = time.perf_counter()
    clock = {"t": t_wall}
    timings = dict.fromkeys(TIMING_KEYS, 0.0)

    def lap(key):
        now = time.perf_counter()
        timings[key] += now - clock["t"]
        clock["t"] = now

    bag = Path(bag)
    out = Path(out)
    timeouts = timeouts or Timeouts()
    limits = limits or model.limits
    check_output_dir(out, force=force, inputs=[bag])
    bagio.check_bag_path(bag)
    if plot:   # imported where the plot is drawn (the worker): only its presence here
        require_installed("matplotlib", "cycle.png; or use --no-plot")
    inp = bagio.read_inputs(bag, joint_name, start_s, duration_s, topics=topics, types=types,
                            torque_timeout_s=torque_timeout_s, output_joint=output_joint)
    smp = prepare(inp, sync, joint_name)
    gear, shift, temp, valid, status, code = pair_inputs(
        inp, smp, model, sync, joint_name, limits, timeouts, default_oil_temperature_c)
    speed_in, torque_in = inp.speed[smp.order], inp.torque[smp.order]
    stage_names = [st.name for st in model.transmission.stages]
    n = smp.order.size
    lap("read")
    bar = Progress(int(valid.sum()), progress)
    res, unknown = evaluate_samples(model, gear, speed_in, torque_in, temp, valid, chunk, bar,
                                    evaluator)
    bar.close()
    evaluator_name = requested_evaluator(model, evaluator)
    lap("solve")
    s = series(res, stage_names)
    conv = s["converged"]
    # As the live node: a sample whose power flow did not converge (typically drag losses above
    # a near-zero input power) gets no loss: invalid, its numbers NaN, not counted. A gear whose
    # gear train cannot be built gets none either (UNKNOWN_GEAR).
    status = status.copy()
    for why, bad in unknown.items():
        status[bad] = why
        code[bad] = STATUS_UNKNOWN_GEAR
    valid = valid & ~sum((m for m in unknown.values()), np.zeros(n, bool))
    not_conv = valid & res.valid & ~conv
    status[not_conv] = SOLVER_FAILED
    code[not_conv] = STATUS_NOT_CONVERGED
    valid = valid & res.valid & conv
    for k in s:
        if k != "converged":
            s[k] = np.where(valid, s[k], np.nan)
    counted = valid
    integrable = smp.stamp_ok & ~smp.duplicate if sync == "stamp" else ~smp.duplicate
    dt, period, (n_gaps, gap_lost_s, gap_limit) = hold_intervals(smp.time_ns, integrable,
                                                                max_gap_s)
    lap("other")
    hs = health_of(inp, smp, s["total_loss"], valid, health_params)
    lap("health")
    stamps_sec = inp.shaft_sec[smp.order]
    stamps_nsec = inp.shaft_nanosec[smp.order]
    stamp_ns = inp.shaft_stamp[smp.order]
    model_name = model.loss_model.name
    used_by = np.where(valid, res.evaluator, "")

    t0 = int(smp.time_ns[0])
    time_s = (smp.time_ns - t0) / 1e9
    speed = np.where(valid, s["input_speed"], speed_in)
    torque = np.where(valid, s["input_torque"], torque_in)
    # ---- summary
    E = {k: energy(s[k], dt, counted) for k in ("input_power", "output_power", "total_loss",
                                                "mesh_loss", "bearing_loss")}
    e_stage = {}
    for name in stage_names:
        e_stage[name] = {"total_j": energy(s[f"{name}_total_w"], dt, counted),
                         "bearings_j": energy(s[f"{name}_bearings_w"], dt, counted)}
        for k in MESH_KINDS:
            for p in PARTS:
                e_stage[name][f"{k}_{p}_j"] = energy(s[f"{name}_{k}_{p}_w"], dt, counted)
    e_kind = {k: {p: energy(s[f"{k}_{p}_w"], dt, counted) for p in PARTS}
              for k in MESH_KINDS}
    drive = counted & (np.nan_to_num(s["input_power"]) > 0)
    e_in_drive = energy(s["input_power"], dt, drive)
    e_out_drive = energy(s["output_power"], dt, drive)
    time_gear: dict[str, float] = {}
    no_gear = code == STATUS_NO_GEAR
    if no_gear.any():
        time_gear["no gear state"] = float(dt[no_gear].sum())
    for g in np.unique(gear):
        m = (gear == g) & ~shift & ~no_gear
        if m.any():
            time_gear["N" if g == 0 else gear_label(int(g))] = float(dt[m].sum())
    time_gear["shifting"] = float(dt[shift & ~no_gear].sum())
    texts, text_code = csv_columns.factorize(status)   # in order of first appearance
    counts = dict(zip(texts, np.bincount(text_code, minlength=len(texts)).tolist()))
    code_counts = {Status(int(c)).name: int(k) for c, k in
                   zip(*np.unique(code, return_counts=True))}
    anomalies = dict(smp.anomalies)
    anomalies.update({"gaps": n_gaps, "gap_time_not_integrated_s": gap_lost_s,
                      "max_gap_s": gap_limit,
                      "stale_or_missing_gear": int(np.count_nonzero(code == STATUS_NO_GEAR)),
                      "stale_or_missing_oil_temperature": int(np.count_nonzero(
                          code == STATUS_NO_OIL_TEMPERATURE)),
                      "invalid_inputs": int(np.count_nonzero(code == STATUS_INVALID_INPUT)),
                      "unknown_gear": int(np.count_nonzero(code == STATUS_UNKNOWN_GEAR)),
                      "not_converged": int(not_conv.sum())})
    duration = float(dt.sum())
    summary = {
        "bag": str(bag),
        "window": {"start_s": start_s, "duration_s": duration_s,
                   "first_time_ns": t0, "last_time_ns": int(smp.time_ns[-1])},
        "loss_model": model_name,
        "loss_allocation": model.loss_allocation,
        "evaluator": evaluator_name,
        "evaluator_counts": {e: int(np.count_nonzero(used_by == e)) for e in EVALUATORS},
        "evaluator_rule": ("per sample with a loss: 'table' = the loss table interpolated, "
                           "'exact' = the converged power flow (the exact evaluator, or "
                           "the table evaluator outside the table's domain or when the "
                           "model's parameters differ from the table's)"),
        "transmission": model.transmission.name,
        "joint_name": joint_name,
        "sync": sync,
        "rules": {"gear_timeout_s": timeouts.gear_timeout_s,
                  "oil_temperature_timeout_s": timeouts.oil_temperature_timeout_s,
                  "default_oil_temperature_c": default_oil_temperature_c,
                  "limits": dataclasses.asdict(limits), "max_gap_s": gap_limit},
        "energy_rule": ENERGY_RULE,
        "duration_s": duration,
        "span_s": (int(smp.time_ns[-1]) - t0) / 1e9 + period,
        "median_period_s": period,
        "samples": int(n),
        "valid_samples": int(valid.sum()),
        "counted_samples": int(counted.sum()),
        "not_converged_samples": int(not_conv.sum()),
        "status_counts": counts,
        "status_code_counts": code_counts,
        "anomalies": anomalies,
        "counted_time_s": float(dt[counted].sum()),
        "messages": inp.messages,
        "energy_in_j": E["input_power"],
        "energy_out_j": E["output_power"],
        "energy_loss_j": E["total_loss"],
        "energy_mesh_j": E["mesh_loss"],
        "energy_bearings_j": E["bearing_loss"],
        "energy_per_stage_j": e_stage,
        "scope": model.scope,
        "energy_load_dependent_j": energy(s["load_dependent_loss"], dt, counted),
        "energy_load_independent_j": energy(s["load_independent_loss"], dt, counted),
        "energy_clutch_drag_j": energy(s["clutch_drag_loss"], dt, counted),
        "energy_bearing_no_load_j": energy(s["bearing_no_load_loss"], dt, counted),
        "energy_seals_j": energy(s["seal_loss"], dt, counted),
        "energy_drag_per_element_j": {c[5:-2]: energy(s[c], dt, counted)
                                      for c in sorted(s) if c.startswith("drag_")},
        "energy_per_mesh_kind_j": e_kind,
        "energy_sliding_j": sum(e_kind[k]["sliding"] for k in MESH_KINDS),
        "energy_rolling_j": sum(e_kind[k]["rolling"] for k in MESH_KINDS),
        "energy_in_drive_j": e_in_drive,
        "energy_out_drive_j": e_out_drive,
        "cycle_efficiency": (E["output_power"] / E["input_power"]
                             if E["input_power"] > 0 and E["output_power"] >= 0 else None),
        "drive_efficiency": (e_out_drive / e_in_drive
                             if e_in_drive > 0 and e_out_drive >= 0 else None),
        "efficiency_definition": ("cycle_efficiency = energy_out_j / energy_in_j (net, "
                                  "coasting included; null unless both are >= 0 and the "
                                  "input positive); drive_efficiency = the same over samples "
                                  "with positive input power only"),
        "time_per_gear_s": time_gear,
        "health": health_summary(hs, time_s, health_params, output_joint),
    }
    lap("other")

    with atomic_output_dir(out, force=force, inputs=[bag], command="analyze") as stage:
        # ---- CSV and plot: started first, in a worker process where possible
        jobs = []
        if write_csv:
            columns = csv_table(time_s, stamp_ns, gear, shift, valid, conv, counted, status, code,
                                used_by, dt, temp, speed, torque, s, stage_names, hs)
            jobs.append(("csv", lambda: csv_columns.write_csv(stage / "losses.csv", columns)))
        if plot:
            jobs.append(("plot", lambda: plot_cycle(
                stage / "cycle.png", time_s, speed, torque, gear, shift, temp, s, stage_names,
                counted, dt, title=f"{bag.name} — {model_name}")))
        worker = OutputWorker(jobs, parallel=parallel_outputs)
        try:
            # ---- bag of GearTrainLoss: serialized in groups of one byte layout
            data = loss_messages(res, valid, status, code, gear, speed_in, torque_in, temp,
                                 stamps_sec, stamps_nsec, model_name, stage_names, model.scope)
            lap("serialize")
            # bag time: the sync time (sorted); provenance as the user gave it, not resolved
            bagio.write_topic(stage / "losses", bagio.LOSS_TOPIC, bagio.LOSS_TYPE,
                              [bagio.qos(True, 100)], smp.time_ns, data,
                              custom={"gearloss.source_bag": str(bag),
                                      "gearloss.loss_model": model_name,
                                      "gearloss.loss_allocation": model.loss_allocation,
                                      "gearloss.evaluator": evaluator_name,
                                      "gearloss.sync": sync})
            del data
            lap("write")
            step_times = worker.result()
        finally:
            worker.cancel()
        lap("wait")
        timings.update(step_times)
        if not worker.forked:   # run here, after the bag: their time is theirs, not a wait
            timings["wait"] = max(0.0, timings["wait"] - sum(step_times.values()))
        wall = time.perf_counter() - t_wall
        timings["total"] = wall
        summary["solve_time_s"] = timings["solve"]
        summary["wall_time_s"] = wall
        summary["real_time_factor"] = summary["duration_s"] / wall if wall > 0 else None
        summary["timings_s"] = dict(timings)
        summary["timings_in_worker"] = [k for k, _ in jobs] if worker.forked else []
        summary["timings_definition"] = TIMINGS_DEFINITION
        with open(stage / "summary.json", "w") as fh:
            json.dump(summary, fh, indent=2, allow_nan=False, default=_json_default)
    return summary


TIMINGS_DEFINITION = (
    "s of wall time: read = bag read, integrity check, pairing and validity; solve = the "
    "evaluator (incl. loading the loss table); health = the health detector; serialize = CDR "
    "of the /losses messages; write = the MCAP bag; csv = losses.csv; plot = cycle.png; other "
    "= series, energies, summary; wait = waiting for the output worker; total = all (the rest: "
    "summary.json and the atomic rename). The steps named in timings_in_worker ran in a worker "
    "process concurrently with serialize, write and other (their times are the worker's and "
    "overlap those); the others add up to at most total.")


def csv_table(time_s, stamp_ns, gear, shift, valid, conv, counted, status, code, used_by, dt,
              temp, speed, torque, s, stage_names, hs) -> list:
    """The columns of losses.csv, (header, kind, values) for :func:`csv_columns.write_csv`."""
    cols = ["input_power", "output_speed", "output_torque", "output_power", "total_loss",
            "mesh_loss", "bearing_loss", "efficiency"]
    stage_cols = []
    for name in stage_names:
        stage_cols.append(f"{name}_total_w")
        stage_cols += [f"{name}_{k}_{p}_w" for k in MESH_KINDS for p in PARTS]
        stage_cols.append(f"{name}_bearings_w")
    kind_cols = [f"{k}_{p}_w" for k in MESH_KINDS for p in PARTS]
    kind_cols += list(SPIN_COLUMNS) + sorted(c for c in s if c.startswith("drag_"))
    health_cols = {}
    if hs is not None:  # the measured output shaft: measured loss, residual, detector
        health_cols = {"measured_loss_w": hs.measured_loss, "loss_residual_w": hs.residual,
                       "relative_residual": hs.relative_residual,
                       "health_cusum_high": hs.cusum_high, "health_cusum_low": hs.cusum_low,
                       "health_level": hs.level.astype(float)}
    labels = {int(g): ("N" if g == 0 else gear_label(int(g))) for g in np.unique(gear)}
    return ([
        ("time_s", "f6", time_s), ("stamp_ns", "int", stamp_ns),
        ("gear", "text", _labels(gear, labels)),
        ("shift_in_progress", "int", shift.astype(np.int64)),
        ("valid", "int", valid.astype(np.int64)),
        ("converged", "int", (conv & valid).astype(np.int64)),
        ("counted", "int", counted.astype(np.int64)), ("status", "text", status),
        ("status_code", "int", code.astype(np.int64)), ("evaluator", "text", used_by),
        ("hold_s", "g9", dt), ("oil_temperature_c", "g9", temp),
        ("input_speed_rad_s", "g9", speed), ("input_torque_nm", "g9", torque)]
        + [(c, "g9", s[c]) for c in cols + stage_cols + kind_cols]
        + [(c, "g9", v) for c, v in health_cols.items()])


def requested_evaluator(model, evaluator: str | None) -> str:
    """The evaluator a run asked for: ``evaluator`` or the model's."""
    return evaluator or (EXACT if model.evaluator is model.exact else TABLE)


def _labels(gear: np.ndarray, labels: dict) -> np.ndarray:
    """Gear labels per sample (one lookup per distinct gear)."""
    keys = np.array(sorted(labels))
    text = np.array([labels[k] for k in keys], dtype=object)
    return text[np.searchsorted(keys, gear)]


def loss_messages(res: SampleLosses, valid, status, code, gear, speed_in, torque_in, temp,
                  stamps_sec, stamps_nsec, model_name: str, stage_names, scope: str) -> list:
    """CDR bytes of the GearTrainLoss of every sample, in sample order (memoryviews of the
    groups' buffers): the fields of :mod:`gearloss_ros.loss_message` (the node's mapping) for
    the samples with a loss
    (:func:`~gearloss_ros.loss_message.sample_columns`) and without one
    (:func:`~gearloss_ros.loss_message.invalid_columns`: the measured speed and torque; the oil
    temperature only where the solver did not converge, as the node), serialized in groups of
    one byte layout (same status, evaluator and open shift elements) by
    :func:`gearloss_ros.cdr_columns.serialize`."""
    n = gear.size
    ts = bagio.typestore()
    fw = res.freewheeling if res.freewheeling is not None else np.zeros(n, bool)
    # the message's status: a valid sample's is "ok" (or freewheeling) unless the pairing gave
    # another (e.g. computed at the default oil temperature)
    msg_status = np.where(valid & (code == STATUS_OK), np.where(fw, lm.FREEWHEELING, "ok"),
                          status.astype(str)).astype(object)
    open_mask = open_element_mask(res) & valid[:, None]
    bits = (open_mask * (1 << np.arange(open_mask.shape[1], dtype=np.int64))).sum(axis=1) \
        if open_mask.shape[1] else np.zeros(n, np.int64)
    texts, text_code = csv_columns.factorize(msg_status)
    evs, ev_code = csv_columns.factorize(np.where(valid, res.evaluator, ""))
    keys = np.column_stack([valid.astype(np.int64), text_code.ravel(), code.astype(np.int64),
                            ev_code.ravel(), bits])
    # one integer per key row (mixed radix), so that grouping sorts integers, not rows
    radix = keys.max(axis=0) + 1
    packed = np.zeros(n, np.int64)
    for j in range(keys.shape[1]):
        packed = packed * int(radix[j]) + keys[:, j]
    _, first, group = np.unique(packed, return_index=True, return_inverse=True)
    uniq = keys[first]
    group = group.ravel()
    data: list = [b""] * n   # each message's bytes: a view of its row, placed group by group
    columns = lm.sample_columns(res, scope=scope)
    for g, key in enumerate(uniq):
        idx = np.flatnonzero(group == g)
        is_valid, text, c = bool(key[0]), str(texts[key[1]]), int(key[2])
        header = {"stamp": {"sec": stamps_sec[idx].astype(np.int32),
                            "nanosec": stamps_nsec[idx].astype(np.uint32)}, "frame_id": ""}
        if is_valid:
            opened = [k for k in range(len(res.layout.open_elements)) if key[4] >> k & 1]
            f = lm.take_columns(columns, idx, n, opened)
            f.update(status=text, status_code=c, evaluator=str(evs[key[3]]))
        else:
            f = lm.invalid_columns(gear[idx], text, c, input_speed=speed_in[idx],
                                   input_torque=torque_in[idx],
                                   oil_temperature=(temp[idx] if c == STATUS_NOT_CONVERGED
                                                    else np.full(idx.size, np.nan)),
                                   loss_model=model_name, stage_names=stage_names)
        f["header"] = header
        buf = cdr_columns.serialize(ts, bagio.LOSS_TYPE, f, idx.size)
        flat, size = memoryview(buf.reshape(-1)), buf.shape[1]   # no copy of the bytes
        for r, i in enumerate(idx.tolist()):
            data[i] = flat[r * size:(r + 1) * size]
    return data


def health_of(inp: bagio.BagInputs, smp: Samples, model_loss, valid,
              params: health.HealthParams | None):
    """The health detector over the samples in sync order (None without a measured output
    shaft): the core's :class:`~gearloss_core.analysis.health.HealthDetector`, as the live node runs it."""
    w_out, t_out = inp.out_speed[smp.order], inp.out_torque[smp.order]
    have = np.isfinite(w_out) & np.isfinite(t_out)
    if not have.any():
        return None
    time_s = (smp.time_ns - smp.time_ns[0]) / 1e9
    p_model = np.where(valid & have, model_loss, np.nan)
    return health.detect(time_s, inp.speed[smp.order], inp.torque[smp.order], w_out, t_out,
                         p_model, params)


def health_summary(hs, time_s, params, output_joint) -> dict:
    """Verdict and timing of the health detector for the summary (and the fleet table)."""
    if hs is None:
        return {"verdict": "not measured", "output_joint": output_joint}
    p = params or health.HealthParams()
    used = np.isfinite(hs.residual)
    final = int(hs.level[-1])
    return {"verdict": health.LEVEL_NAMES[int(hs.level.max())],
            "final_level": health.LEVEL_NAMES[final],
            "final_since_s": (None if not math.isfinite(hs.since_s[-1])
                              else float(hs.since_s[-1])),
            "first_warn_s": hs.first_time(time_s, health.WARN),
            "first_error_s": hs.first_time(time_s, health.ERROR),
            "alarms": hs.alarms(health.WARN),
            "samples_used": int(used.sum()),
            "max_cusum_high": float(np.nanmax(hs.cusum_high)),
            "max_cusum_low": float(np.nanmax(hs.cusum_low)),
            "final_relative_residual": (None if not math.isfinite(hs.relative_residual[-1])
                                        else float(hs.relative_residual[-1])),
            "mean_residual_w": float(np.mean(hs.residual[used])) if used.any() else None,
            "output_joint": output_joint, "parameters": dataclasses.asdict(p),
            "time_origin": "s from the first sample (window.first_time_ns)"}


def health_params_from_args(args) -> health.HealthParams:
    d = health.HealthParams()
    return health.HealthParams(**{f: getattr(args, f"health_{f}", getattr(d, f))
                                  for f in dataclasses.asdict(d)})


def add_health_options(p) -> None:
    d = health.HealthParams()
    p.add_argument("--output-joint", default="output_shaft",
                   help="JointState joint of the measured output shaft (health residual)")
    p.add_argument("--health-torque-uncertainty-pct", type=float,
                   default=d.torque_uncertainty_pct, metavar="PCT",
                   help=f"torque sensors' 1-sigma uncertainty, %% of reading (default "
                        f"{d.torque_uncertainty_pct:g})")
    p.add_argument("--health-torque-floor-nm", type=float, default=d.torque_floor_nm,
                   metavar="NM", help=f"absolute part of it (default {d.torque_floor_nm:g})")
    p.add_argument("--health-allowance", type=float, default=d.allowance, metavar="K",
                   help=f"CUSUM allowance, sigma (default {d.allowance:g})")
    p.add_argument("--health-warn-threshold", type=float, default=d.warn_threshold,
                   metavar="H", help=f"CUSUM WARN level, sigma (default {d.warn_threshold:g})")
    p.add_argument("--health-error-threshold", type=float, default=d.error_threshold,
                   metavar="H", help=f"CUSUM ERROR level, sigma (default {d.error_threshold:g})")


def _g(v) -> str:
    v = float(v)
    return "" if not math.isfinite(v) else f"{v:.9g}"


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o))


# ------------------------------------------------------------------------------ plot
#: points per pixel column above which the plot draws each bin's extremes only
PLOT_WIDTH_PX = 1320  # 12 in at 110 dpi
#: subplot margins of cycle.png (figure fractions)
PLOT_MARGINS = {"left": 0.07, "right": 0.935, "top": 0.965, "bottom": 0.055, "hspace": 0.13}


def envelope_indices(n: int, bins: int, series, keep=None) -> np.ndarray:
    """Sample indices that draw the same picture as all n at ``bins`` pixel columns: per bin
    of consecutive samples its first and last sample and the sample of each series' minimum
    and maximum (NaN ignored), plus every index where ``keep`` (bool) changes. All of them if
    n <= 4 * bins."""
    if n <= 4 * bins:
        return np.arange(n)
    k = -(-n // bins)
    out = [np.arange(0, n, k), np.minimum(np.arange(k - 1, n + k - 1, k), n - 1)]
    for v in series:
        v = np.asarray(v, dtype=float)
        pad = np.full(bins * k, np.nan)
        pad[:n] = v
        rows = pad.reshape(bins, k)
        base = np.arange(bins) * k
        hi = np.where(np.isnan(rows), -np.inf, rows).argmax(axis=1)
        lo = np.where(np.isnan(rows), np.inf, rows).argmin(axis=1)
        out += [base + hi, base + lo]
    for m in keep or ():
        m = np.asarray(m)
        ch = np.flatnonzero(m[1:] != m[:-1])
        out += [ch, ch + 1]
    idx = np.unique(np.concatenate(out))
    return idx[idx < n]


def plot_cycle(path, t, speed, torque, gear, shift, temp, s, stage_names, counted, dt, title=""):
    """cycle.png: speed, torque, gear, oil temperature, stage losses and cumulative energies
    over time. A long cycle is drawn from each pixel column's extremes
    (:func:`envelope_indices`), the energies accumulated over all samples first."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kk = [("sun_planet", "sliding"), ("sun_planet", "rolling"), ("ring_planet", "sliding"),
          ("ring_planet", "rolling")]
    cum = [np.cumsum(np.where(counted, np.nan_to_num(s[f"{k}_{p}_w"]), 0) * dt) / 1e3
           for k, p in kk]
    cum.append(np.cumsum(np.where(counted, np.nan_to_num(s["bearing_loss"]), 0) * dt) / 1e3)
    stacked = np.cumsum([np.nan_to_num(s[f"{n}_total_w"]) for n in stage_names], axis=0)
    sel = envelope_indices(t.size, PLOT_WIDTH_PX,
                           [speed, torque, temp, s["bearing_loss"], s["load_independent_loss"],
                            *stacked], keep=[gear, shift, np.isnan(s["total_loss"])])
    t, speed, torque, gear, shift, temp = (x[sel] for x in (t, speed, torque, gear, shift, temp))
    s = {k: v[sel] for k, v in s.items()}
    cum = [c[sel] for c in cum]

    fig, ax = plt.subplots(5, 1, figsize=(12, 11), sharex=True,
                           gridspec_kw={"height_ratios": [1.2, 0.8, 0.6, 1.4, 1.0]})
    a = ax[0]
    a.plot(t, speed * 30 / math.pi, lw=0.7, color="tab:blue")
    a.set_ylabel("input speed, rpm", color="tab:blue")
    b = a.twinx()
    b.plot(t, torque, lw=0.5, color="tab:red", alpha=0.8)
    b.set_ylabel("input torque, N·m", color="tab:red")
    b.axhline(0, color="0.6", lw=0.5)
    a.set_title(title)
    a = ax[1]
    a.step(t, gear, where="post", lw=1.0, color="k")
    if shift.any():
        a.fill_between(t, -1.5, 8.5, where=shift, step="post", color="orange", alpha=0.4,
                       lw=0, label="shift in progress")
        a.legend(loc="upper left", fontsize=8)
    a.set_ylabel("gear")
    a.set_yticks(range(-1, 9))
    a.set_yticklabels(["R", "N"] + [str(g) for g in range(1, 9)])
    a.set_ylim(-1.5, 8.5)
    a = ax[2]
    a.plot(t, temp, lw=1.0, color="tab:orange")
    a.set_ylabel("oil, °C")
    a = ax[3]
    parts = [np.nan_to_num(s[f"{n}_total_w"]) for n in stage_names]
    a.stackplot(t, *parts, labels=[f"{n}" for n in stage_names], alpha=0.85, lw=0)
    a.plot(t, s["bearing_loss"], lw=0.6, color="k", ls=":", label="all planet bearings")
    if np.nansum(s["load_independent_loss"]) > 0:
        a.plot(t, s["load_independent_loss"], lw=0.6, color="tab:purple",
               label="load-independent (drag, no-load, seals)")
    a.set_ylabel("power loss, W")
    a.legend(loc="upper left", fontsize=8, ncol=5)
    a = ax[4]
    a.stackplot(t, *cum, labels=[f"{k.replace('_', '–')} {p}" for k, p in kk] + ["bearings"],
                alpha=0.85, lw=0)
    a.set_ylabel("energy lost, kJ")
    a.legend(loc="upper left", fontsize=8, ncol=3)
    a.set_xlabel("time from first sample, s")
    for x in ax:
        x.grid(alpha=0.3)
    # fixed margins (what tight_layout finds for this figure, with room for five-digit tick
    # labels): tight_layout lays every text out once more, a quarter of the plot's time
    fig.subplots_adjust(**PLOT_MARGINS)
    # zlib level 1: a 15 % larger file written in a third of level 6's time
    fig.savefig(path, dpi=110, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------ report
def format_timings(sm: dict) -> str:
    """The time breakdown of a run (``--timings``): seconds and share of the total; the steps
    that ran in the output worker (concurrently with serialize and write) marked so."""
    t = sm["timings_s"]
    total = t["total"] or float("nan")
    in_worker = set(sm.get("timings_in_worker", ()))
    parts = ", ".join(f"{k} {t[k]:.3f} s ({100 * t[k] / total:.0f} %"
                      + (", in the output worker)" if k in in_worker else ")")
                      for k in TIMING_KEYS if k != "total")
    return (f"timings: total {t['total']:.3f} s ({sm['real_time_factor']:.0f}x real time): "
            f"{parts}")


def format_summary(sm: dict) -> str:
    L = sm["energy_loss_j"]

    def pc(x):
        return f"{100 * x / L:5.1f} %" if L else "  n/a"

    lines = [
        f"{Path(sm['bag']).name}: {sm['duration_s']:.1f} s, {sm['samples']} samples "
        f"({sm['valid_samples']} with losses, {sm['counted_samples']} counted), model "
        f"{sm['loss_model']}, evaluator {sm['evaluator']} ("
        + ", ".join(f"{k} {v}" for k, v in sm["evaluator_counts"].items()) + " samples), "
        f"analysed in {sm['wall_time_s']:.1f} s "
        f"({sm['real_time_factor']:.1f}x real time)",
        f"energy in {sm['energy_in_j'] / 1e3:.1f} kJ, out {sm['energy_out_j'] / 1e3:.1f} kJ, "
        f"lost {L / 1e3:.2f} kJ; cycle efficiency "
        + (f"{100 * sm['cycle_efficiency']:.2f} %" if sm["cycle_efficiency"] is not None else "n/a")
        + (f" (drive only {100 * sm['drive_efficiency']:.2f} %)"
           if sm["drive_efficiency"] is not None else ""),
        "where the energy went (valid samples only):",
    ]
    if sm["not_converged_samples"]:
        lines.insert(2, f"{sm['not_converged_samples']} samples did not converge (no loss, "
                        f"status '{SOLVER_FAILED}', not counted in the energies)")
    for name, e in sm["energy_per_stage_j"].items():
        lines.append(f"  stage {name:6} {e['total_j'] / 1e3:8.2f} kJ {pc(e['total_j'])}")
    lines.append(f"  meshes       {sm['energy_mesh_j'] / 1e3:8.2f} kJ {pc(sm['energy_mesh_j'])}"
                 f"   bearings {sm['energy_bearings_j'] / 1e3:8.2f} kJ "
                 f"{pc(sm['energy_bearings_j'])}")
    for k, d in sm["energy_per_mesh_kind_j"].items():
        lines.append(f"  {k:12} sliding {d['sliding'] / 1e3:7.2f} kJ {pc(d['sliding'])}, rolling "
                     f"{d['rolling'] / 1e3:7.2f} kJ {pc(d['rolling'])}")
    lines.append(f"  sliding      {sm['energy_sliding_j'] / 1e3:8.2f} kJ "
                 f"{pc(sm['energy_sliding_j'])}   rolling {sm['energy_rolling_j'] / 1e3:8.2f} kJ "
                 f"{pc(sm['energy_rolling_j'])}")
    if sm.get("scope") == "total":
        lines.append(f"  load-dependent {sm['energy_load_dependent_j'] / 1e3:8.2f} kJ "
                     f"{pc(sm['energy_load_dependent_j'])}   load-independent "
                     f"{sm['energy_load_independent_j'] / 1e3:8.2f} kJ "
                     f"{pc(sm['energy_load_independent_j'])} (clutch/brake drag "
                     f"{sm['energy_clutch_drag_j'] / 1e3:.2f} kJ, bearing no-load "
                     f"{sm['energy_bearing_no_load_j'] / 1e3:.2f} kJ, seals "
                     f"{sm['energy_seals_j'] / 1e3:.2f} kJ)")
        lines.append("  open-element drag: " + ", ".join(
            f"{e} {v / 1e3:.2f} kJ" for e, v in sm["energy_drag_per_element_j"].items()))
    else:
        lines.append("  load-independent losses not included (scope load-dependent)")
    tg = ", ".join(f"{g} {v:.1f} s" for g, v in sm["time_per_gear_s"].items())
    lines.append(f"time per gear: {tg}")
    h = sm.get("health", {})
    if h.get("verdict") not in (None, "not measured"):
        lines.append(f"health (measured output shaft '{h['output_joint']}'): {h['verdict']}"
                     + (f", first WARN at {h['first_warn_s']:.1f} s" if h["first_warn_s"]
                        is not None else "")
                     + (f", first ERROR at {h['first_error_s']:.1f} s" if h["first_error_s"]
                        is not None else "")
                     + f"; mean residual {h['mean_residual_w']:+.1f} W over "
                       f"{h['samples_used']} samples")
    return "\n".join(lines)


def limits_from_args(args, model) -> OperatingLimits:
    """The model's limits (transmission file and lubricant), narrowed by the options; an option
    beyond the model's limit is refused (the node's parameter ranges end there too)."""
    base = model.limits
    kw = {}
    for opt, field_, scale in (("max_input_speed_rpm", "max_input_speed", RPM),
                               ("max_input_torque_nm", "max_input_torque", 1.0),
                               ("min_oil_temp_c", "min_oil_temperature_c", 1.0),
                               ("max_oil_temp_c", "max_oil_temperature_c", 1.0)):
        v = getattr(args, opt, None)
        if v is None:
            continue
        v = float(v) * scale
        lo_ok = field_.startswith("min") and v >= getattr(base, field_)
        hi_ok = field_.startswith("max") and v <= getattr(base, field_)
        if not (math.isfinite(v) and (lo_ok or hi_ok)):
            raise ValueError(f"--{opt.replace('_', '-')} {getattr(args, opt)} is beyond the "
                             f"transmission's/lubricant's limit ({field_} = "
                             f"{getattr(base, field_):g}); options can only narrow the limits")
        kw[field_] = v
    return dataclasses.replace(base, **kw) if kw else base
