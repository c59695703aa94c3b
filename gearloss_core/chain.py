"""``TransmissionModel``: the thin object that composes a transmission, a loss model and an
evaluator (in the manner of pvlib's ModelChain).

The exact evaluator (:class:`~gearloss_core.evaluation.evaluators.ExactEvaluator`) caches one
:class:`~gearloss_core.evaluation.powerflow.GearTrain` per gear (kinematics and the inverted torque balance
are computed once per transmission and gear, not per sample); the table evaluator
(:class:`~gearloss_core.evaluation.evaluators.TableEvaluator`) interpolates a cached loss table and falls
back to the exact one. The facade offers the ways the product uses the core: one operating
point (always exact), a map over speed × torque, and a time series of samples with changing
gears (a drive cycle), each vectorised.

Every call applies the validity contract of :mod:`gearloss_core.gearbox.validity` with the model's
:attr:`TransmissionModel.limits`: a scalar call with bad input raises
:class:`~gearloss_core.gearbox.validity.OperatingPointError`; an array call gives NaN results, a per-point
``status`` and ``reason`` for the bad points and computes the others as if they were alone.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .evaluation.evaluators import EXACT, TABLE, ExactEvaluator, SampleLosses, TableEvaluator
from .losses.lossmodel import LossModel
from .losses.registry import DEFAULT_LOSS_MODEL, get_loss_model
from .evaluation.powerflow import (DEFAULT_LOSS_ALLOCATION, DEFAULT_MAX_ITERATIONS,
                        DEFAULT_TORQUE_TOLERANCE, LOSS_ALLOCATIONS, GearTrain, PowerFlowResult)
from .losses.spinloss import DEFAULT_SCOPE, SCOPES, SpinLossModel
from .gearbox.transmission import Transmission, TransmissionError, gear_label, load_transmission
from .gearbox.validity import (EXCLUDED, NOT_CONVERGED, OK_TEXT, OperatingLimits, OperatingPointError,
                       Status, check_samples, point_error)

#: Evaluator names of :class:`TransmissionModel`.
EVALUATORS = (EXACT, TABLE)


class TransmissionModel:
    """A transmission with a loss model.

    Parameters
    ----------
    transmission : Transmission or path or None
        ``None`` loads the bundled 8-speed.
    loss_model : str or LossModel, default "ehl"
        Registered model name (see :data:`gearloss_core.LOSS_MODELS`) or an instance; the
        default is the calibrated published-physics model, ``"none"`` is lossless.
    loss_allocation : {"paper", "carrier"}
        How mesh losses become loss torques: the paper's Eq. 11 or a couple in the carrier
        frame of the stage (see :mod:`gearloss_core.evaluation.powerflow`).
    scope : {"total", "load-dependent"}, default "total"
        ``"total"`` adds the load-independent losses (open-clutch and brake drag, bearing
        no-load drag, seals; from the transmission file's drag data) to the load-dependent mesh
        and bearing losses; ``"load-dependent"`` is the paper's scope (validation and
        calibration use it).
    spin_loss_model : SpinLossModel, optional
        The load-independent model for ``scope="total"``; default
        :class:`~gearloss_core.losses.spinloss.SpinLossModel` with the loss model's lubricant.
    evaluator : {"exact", "table"}, default "exact"
        How :meth:`evaluate` and :meth:`loss_map` get losses: the converged power flow, or the
        cached loss table (:mod:`gearloss_core.evaluation.losstable`; built on first use for the standard
        configuration, see :func:`gearloss_core.evaluation.tablecache.get_table`) with the exact solver
        outside its domain. :meth:`solve` is always exact.
    cache_dir : path, optional
        Directory of the table cache (default ``$GEARLOSS_CACHE_DIR`` or
        ``$XDG_CACHE_HOME/gearloss``).
    limits : OperatingLimits, optional
        The validity contract's limits; default
        :meth:`OperatingLimits.for_transmission` of the transmission and the loss model's
        lubricant.
    **model_params
        Parameters of the named loss model.
    """

    def __init__(self, transmission: Transmission | str | None = None,
                 loss_model: str | LossModel = DEFAULT_LOSS_MODEL, *,
                 torque_tolerance: float = DEFAULT_TORQUE_TOLERANCE,
                 max_iterations: int = DEFAULT_MAX_ITERATIONS,
                 unloaded_stage_bearing_loss: bool = False,
                 loss_allocation: str = DEFAULT_LOSS_ALLOCATION, scope: str = DEFAULT_SCOPE,
                 spin_loss_model: SpinLossModel | None = None, evaluator: str = EXACT,
                 cache_dir=None, limits: OperatingLimits | None = None, **model_params):
        if loss_allocation not in LOSS_ALLOCATIONS:
            raise ValueError(f"unknown loss allocation {loss_allocation!r}; known: "
                             f"{', '.join(LOSS_ALLOCATIONS)}")
        if evaluator not in EVALUATORS:
            raise ValueError(f"unknown evaluator {evaluator!r}; known: {', '.join(EVALUATORS)}")
        if not isinstance(transmission, Transmission):
            transmission = load_transmission(transmission)
        self.transmission = transmission
        self.loss_model = (loss_model if isinstance(loss_model, LossModel)
                           else get_loss_model(loss_model, **model_params))
        self.limits = limits if limits is not None else OperatingLimits.for_transmission(
            transmission, getattr(self.loss_model, "lubricant", None))
        self.torque_tolerance = torque_tolerance
        self.max_iterations = max_iterations
        self.unloaded_stage_bearing_loss = unloaded_stage_bearing_loss
        self.loss_allocation = loss_allocation
        if scope not in SCOPES:
            raise ValueError(f"scope must be one of {SCOPES}, got {scope!r}")
        self.scope = scope
        self.spin_loss_model = None if scope == "load-dependent" else (
            spin_loss_model or SpinLossModel(getattr(self.loss_model, "lubricant", None)))
        self.exact = ExactEvaluator(transmission, self.loss_model,
                                    torque_tolerance=torque_tolerance,
                                    max_iterations=max_iterations,
                                    unloaded_stage_bearing_loss=unloaded_stage_bearing_loss,
                                    loss_allocation=loss_allocation,
                                    spin_loss_model=self.spin_loss_model)
        self.cache_dir = cache_dir
        self._evaluator_name = evaluator
        self._evaluator: ExactEvaluator | TableEvaluator | None = (
            self.exact if evaluator == EXACT else None)

    @property
    def evaluator(self) -> ExactEvaluator | TableEvaluator:
        """The evaluator of :meth:`evaluate` (the table is loaded or built on first use)."""
        if self._evaluator is None:
            from .evaluation.tablecache import get_table

            self._evaluator = TableEvaluator(self.exact, get_table(self, directory=self.cache_dir))
        return self._evaluator

    def train(self, gear: int | str) -> GearTrain:
        """The cached :class:`GearTrain` of a gear."""
        return self.exact.train(gear)

    def ratio(self, gear: int) -> float:
        return self.train(gear).ratio

    def solve(self, gear: int | str, input_speed, input_torque=None, *, output_torque=None,
              oil_temperature_c=90.0,
              raise_on_nonconvergence: bool | None = None) -> PowerFlowResult:
        """Converged power flow with losses at one or more operating points of one gear.

        Parameters
        ----------
        gear : int
        input_speed : float or array_like
            Input speed, rad/s.
        input_torque, output_torque : float or array_like
            Exactly one: torque on the input member (N·m), or torque the output delivers to the
            load (N·m; checked against the input torque limit as ``T_out / ratio``).
        oil_temperature_c : float or array_like
            Oil temperature, °C.
        raise_on_nonconvergence : bool, optional
            Default: raise :class:`~gearloss_core.evaluation.powerflow.ConvergenceError` for a scalar call;
            for an array call flag the point (``converged`` False, status NOT_CONVERGED).

        Returns
        -------
        PowerFlowResult
            With ``status`` / ``reason`` per point; points outside the limits are NaN.

        Raises
        ------
        OperatingPointError
            Scalar call (all inputs scalars) outside the validity contract.
        ConvergenceError
            See ``raise_on_nonconvergence``.
        """
        if (input_torque is None) == (output_torque is None):
            raise ValueError("give exactly one of input_torque and output_torque")
        by_output = output_torque is not None
        given = output_torque if by_output else input_torque
        scalar = all(np.ndim(x) == 0 for x in (input_speed, given, oil_temperature_c))
        try:
            w, tq, temp = (np.array(a, dtype=float).ravel() for a in np.broadcast_arrays(
                np.asarray(input_speed, dtype=float), np.asarray(given, dtype=float),
                np.asarray(oil_temperature_c, dtype=float)))
        except (TypeError, ValueError) as exc:
            raise OperatingPointError(f"operating point must be numbers: {exc}") from None
        if raise_on_nonconvergence is None:
            raise_on_nonconvergence = scalar
        known = self.transmission.gears
        # The validity contract addresses numbered gears (int); a named range (M1, L) of the
        # file is checked here and stands in as one extra code for the limits' checks.
        codes, code = list(self.transmission.numbered_gears), gear
        if isinstance(gear, str):
            gear = self.train(gear).gear  # its spelling in the file; TransmissionError if unknown
            code = max([abs(g) for g in codes] + [0]) + 1
            codes.append(code)
        t_check = tq
        if by_output and gear in known:
            with np.errstate(all="ignore"):
                t_check = tq / self.train(gear).ratio  # the lossless input torque
        verdict = check_samples(self.limits, np.full(w.size, code), w, t_check, temp, codes)
        if scalar and not verdict.valid[0]:
            why = str(verdict.reason[0])
            prefix = (f"output torque {tq[0]:.6g} N*m in gear {gear_label(gear)}: "
                      if by_output and why.startswith("input torque") else "")
            raise point_error(self.limits, int(verdict.status[0]), why, gear, w[0], t_check[0],
                              temp[0], prefix)
        idx = np.flatnonzero(verdict.valid)
        if idx.size:
            sub = self._solve_valid(gear, w[idx], tq[idx], temp[idx], by_output,
                                    raise_on_nonconvergence)
        else:  # nothing to compute: the structure of a result, from one point inside the limits
            lim = self.limits
            w0 = 0.5 * (lim.min_input_speed + lim.max_input_speed)
            t0 = 0.25 * lim.max_input_torque
            temp0 = 0.5 * (lim.min_oil_temperature_c + lim.max_oil_temperature_c)
            sub = self._solve_valid(gear if gear in known else next(iter(known)),
                                    np.array([w0]), np.array([t0]), np.array([temp0]), False,
                                    False)
        spread = idx.size != w.size or w.size == 0
        res = _spread_result(sub, idx, w.size) if spread else sub
        if spread:
            res.gear = gear
            res.input_speed = w
            res.oil_temperature_c = temp
            if by_output:
                res.output_torque = np.where(verdict.valid, res.output_torque, tq)
            else:
                res.input_torque = np.where(verdict.valid, res.input_torque, tq)
        status = verdict.status.copy()
        reason = verdict.reason.copy()
        failed = verdict.valid & ~res.converged
        status[failed] = Status.NOT_CONVERGED
        reason[failed] = NOT_CONVERGED
        res.status, res.reason = status, reason
        res.min_power_for_efficiency = self.limits.min_power_for_efficiency
        return res

    def _solve_valid(self, gear, w, tq, temp, by_output, raise_on_nonconvergence):
        kw = dict(output_torque=tq) if by_output else dict(input_torque=tq)
        return self.exact.solve(gear, w, oil_temperature_c=temp,
                                raise_on_nonconvergence=raise_on_nonconvergence, **kw)

    def evaluate(self, gears, input_speeds, input_torques, oil_temperatures_c,
                 valid=None) -> SampleLosses:
        """Per-component losses of a sample series (gears, input speeds rad/s, input torques
        N·m, oil temperatures °C; arrays or scalars) with the model's evaluator; see
        :class:`~gearloss_core.evaluation.evaluators.SampleLosses`."""
        return self.evaluator.evaluate(gears, input_speeds, input_torques, oil_temperatures_c,
                                       valid)

    def solve_samples(self, gears, input_speeds, input_torques, oil_temperatures_c,
                      valid=None, *, chunk: int | None = None,
                      raise_on_nonconvergence: bool = True,
                      on_chunk: Callable[[int], None] | None = None,
                      shifting=None) -> "SampleSolution":
        """Losses of a time series of samples whose gear changes (a drive cycle).

        Each sample gets the verdict of :func:`gearloss_core.gearbox.validity.check_samples` (limits,
        neutral, shift in progress, unknown gear, temperature); samples with ``valid`` False
        (the caller's own checks) are excluded too. Valid samples are grouped by gear and each
        group is solved vectorised, in blocks of ``chunk`` points (all at once if None); the
        others get no loss (NaN in :meth:`SampleSolution.scatter`) and their status and reason in
        :attr:`SampleSolution.status` / ``reason``. With ``raise_on_nonconvergence`` False, points
        that do not converge keep their result with ``converged`` False and status NOT_CONVERGED.
        ``on_chunk(n)`` is called after each block (progress reporting).
        """
        gears = np.asarray(gears, dtype=int).ravel()
        w = np.asarray(input_speeds, dtype=float).ravel()
        t = np.asarray(input_torques, dtype=float).ravel()
        temp = np.broadcast_to(np.asarray(oil_temperatures_c, dtype=float), gears.shape)
        verdict = check_samples(self.limits, gears, w, t, temp, self.transmission.numbered_gears,
                                shifting)
        status, reason = verdict.status, verdict.reason
        ok = verdict.valid.copy()
        if valid is not None:
            excluded = ok & ~np.asarray(valid, bool).ravel()
            status[excluded] = Status.INVALID_INPUT
            reason[excluded] = EXCLUDED
            ok &= ~excluded
        groups = []
        for g in np.unique(gears[ok]):
            try:  # a gear whose state is invalid gets no loss, like an unknown gear
                self.train(int(g))
            except TransmissionError as exc:
                bad = ok & (gears == g)
                status[bad] = Status.UNKNOWN_GEAR
                reason[bad] = str(exc)
                ok[bad] = False
                continue
            idx = np.flatnonzero(ok & (gears == g))
            step = chunk or idx.size
            for a in range(0, idx.size, step):
                sub = idx[a:a + step]
                res = self._solve_valid(int(g), w[sub], t[sub], temp[sub], False,
                                        raise_on_nonconvergence)
                res.status = np.where(res.converged, Status.OK,
                                      Status.NOT_CONVERGED).astype(np.uint8)
                res.reason = np.where(res.converged, OK_TEXT, NOT_CONVERGED).astype(object)
                res.min_power_for_efficiency = self.limits.min_power_for_efficiency
                status[sub] = res.status
                reason[sub] = res.reason
                groups.append((int(g), sub, res))
                if on_chunk is not None:
                    on_chunk(sub.size)
        return SampleSolution(size=gears.size, valid=ok, groups=groups, status=status,
                              reason=reason)

    def loss_map(self, gear: int | str, input_speeds, input_torques,
                 oil_temperature_c: float = 90.0) -> "LossMap":
        """Losses over the grid input speed (rad/s) × input torque (N·m), one vectorised
        evaluation with the model's evaluator."""
        ws = np.asarray(input_speeds, dtype=float).ravel()
        ts = np.asarray(input_torques, dtype=float).ravel()
        W, T = np.meshgrid(ws, ts, indexing="ij")
        gears = np.full(W.size, gear)
        temp = np.full(W.size, float(oil_temperature_c))
        # the validity contract per grid point; the evaluator computes the valid ones
        verdict = check_samples(self.limits, gears, W.ravel(), T.ravel(), temp,
                                self.transmission.gears)
        res = self.evaluate(gears, W.ravel(), T.ravel(), temp, valid=verdict.valid)
        status, reason = verdict.status.copy(), verdict.reason.copy()
        failed = verdict.valid & ~res.converged
        status[failed], reason[failed] = Status.NOT_CONVERGED, NOT_CONVERGED
        res.status, res.reason = status, reason
        res.min_power_for_efficiency = self.limits.min_power_for_efficiency
        shape = (ws.size, ts.size)
        return LossMap(gear=gear, input_speeds=ws, input_torques=ts,
                       total_loss=res.total_loss.reshape(shape),
                       mesh_loss=res.mesh_loss.reshape(shape),
                       bearing_loss=res.bearing_loss.reshape(shape),
                       efficiency=res.efficiency.reshape(shape), result=res,
                       status=None if res.status is None else res.status.reshape(shape))


@dataclass
class LossMap:
    """Loss map of one gear: arrays of shape (len(input_speeds), len(input_torques)), W.
    The CLI's streamed maps keep only ``total_loss`` (the other arrays and ``result`` None)."""

    gear: int | str
    input_speeds: np.ndarray  #: rad/s
    input_torques: np.ndarray  #: N·m
    total_loss: np.ndarray
    mesh_loss: np.ndarray
    bearing_loss: np.ndarray
    efficiency: np.ndarray
    result: SampleLosses | None  #: all components, row-major (speed, torque); None if streamed
    status: np.ndarray | None = None  #: uint8 validity Status per grid point

    @property
    def evaluators(self) -> set[str]:
        """Which evaluators produced the map's points ("exact", "table")."""
        if self.result is None:
            return set()
        return set(np.unique(self.result.evaluator)) - {""}


@dataclass
class SampleSolution:
    """Per-gear results of a sample series; :meth:`scatter` maps them back to sample order."""

    size: int
    valid: np.ndarray  #: bool per sample: a loss was computed
    groups: list  #: (gear, sample indices, PowerFlowResult)
    status: np.ndarray | None = None  #: uint8 validity Status per sample
    reason: np.ndarray | None = None  #: status text per sample ("ok" if valid)

    def scatter(self, get, fill=np.nan) -> np.ndarray:
        """Array over all samples of ``get(result)`` (an array over that result's points)."""
        out = np.full(self.size, fill, dtype=float)
        for _, idx, res in self.groups:
            out[idx] = get(res)
        return out

    def locate(self, i: int):
        """(result, index within it) of sample i, or None if it has no loss. O(1): the
        sample -> (group, position) index is built once, on first use."""
        if not hasattr(self, "_where"):
            self._where = {int(i): (res, k) for _, idx, res in self.groups
                           for k, i in enumerate(idx)}
        return self._where.get(int(i))


def _spread(value, idx: np.ndarray, m: int, n: int):
    """``value`` (a result part over m points) spread to n points at ``idx``; the rest NaN
    (False for flags, 0 for counts)."""
    if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == m:
        fill = False if value.dtype == bool else 0 if value.dtype.kind in "iu" else np.nan
        out = np.full((n,) + value.shape[1:], fill, dtype=value.dtype if fill is not np.nan
                      else np.result_type(value.dtype, float))
        out[idx] = value
        return out
    if isinstance(value, dict):
        return {k: _spread(v, idx, m, n) for k, v in value.items()}
    if isinstance(value, list):
        return [_spread(v, idx, m, n) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.replace(value, **{
            f.name: _spread(getattr(value, f.name), idx, m, n)
            for f in dataclasses.fields(value) if f.init})
    return value


def _spread_result(res: PowerFlowResult, idx: np.ndarray, n: int) -> PowerFlowResult:
    """A result over n points from one over ``idx`` (points not in idx: NaN, not converged)."""
    m = len(res)
    return _spread(res, idx, m, n)
