"""Core result -> ``gearloss_msgs/GearTrainLoss`` field values, as plain Python data.

One mapping serves both message implementations: the rclpy classes of the live node and the
``rosbags`` dataclasses of the offline analyzer (:func:`fill` builds either from the same dict).
No physics here: values are copied from :class:`gearloss_core.evaluation.powerflow.PowerFlowResult`
(:func:`loss_fields`, one point) or, for a whole series at once (O(1) per sample), from the
evaluators' :class:`gearloss_core.evaluation.evaluators.SampleLosses`: as columns for the analyzer's bulk
serialization (:mod:`gearloss_ros.cdr_columns`; :func:`sample_columns`, :func:`invalid_columns`)
and as per-sample fields for the live node's batches (:func:`batch_columns`, :func:`batch_fields`).
"""

from __future__ import annotations

import math

from dataclasses import is_dataclass
from functools import lru_cache
from typing import Any, Callable

import numpy as np
from gearloss_core.evaluation.evaluators import EXACT  # GearTrainLoss.evaluator: "exact", "table" or ""
from gearloss_core.gearbox.validity import (NEUTRAL, NOT_CONVERGED, OIL_TEMPERATURE_NOT_FINITE,  # noqa: F401
                                    SHIFTING, SPEED_TORQUE_NOT_FINITE, Status,
                                    joint_missing, not_received, unknown_gear)

NAN = float("nan")

# The status codes (GearTrainLoss.STATUS_*; tests check them against msg_defs) and the status
# texts are those of the core's validity contract: one source for the node, the analyzer, the CLI.
STATUS_OK = int(Status.OK)
STATUS_OK_DEFAULT_OIL_TEMPERATURE = int(Status.OK_DEFAULT_OIL_TEMPERATURE)
STATUS_NEUTRAL = int(Status.NEUTRAL)
STATUS_SHIFT_IN_PROGRESS = int(Status.SHIFT_IN_PROGRESS)
STATUS_NO_GEAR = int(Status.NO_GEAR)
STATUS_NO_OIL_TEMPERATURE = int(Status.NO_OIL_TEMPERATURE)
STATUS_INVALID_INPUT = int(Status.INVALID_INPUT)
STATUS_UNKNOWN_GEAR = int(Status.UNKNOWN_GEAR)
STATUS_NOT_CONVERGED = int(Status.NOT_CONVERGED)
STATUS_ERROR = int(Status.ERROR)


def stamp_problem(sec: int, nanosec: int) -> str:
    """'' if a header stamp can be a sample time, else why not (the node and the analyzer refuse
    such samples with STATUS_INVALID_INPUT): negative seconds, nanoseconds >= 1e9, or zero (unset).
    Pure integer arithmetic: never raises for any int32/uint32 field value."""
    sec, nanosec = int(sec), int(nanosec)
    if sec < 0:
        return f"header stamp negative ({sec} s)"
    if not 0 <= nanosec < 1_000_000_000:
        return f"header stamp nanosec {nanosec} outside [0, 1e9)"
    if sec == 0 and nanosec == 0:
        return "header stamp not set (0)"
    return ""


def stamp_ahead(what: str, lead_s: float) -> str:
    """Reason for a sample stamped ``lead_s`` s ahead of the clock (beyond the gear timeout)."""
    return f"{what} stamp {lead_s:.3g} s ahead of the clock"


MESH_KINDS = ("sun_planet", "ring_planet")
#: mesh kinds reported in each MeshLoss field: the planet-planet meshes (double-planet and
#: compound stages) are external meshes and go with the sun-planet ones
SUN_PLANET_KINDS = ("sun_planet", "planet_planet")
RING_PLANET_KINDS = ("ring_planet",)


def _f(x, i: int) -> float:
    return float(x[i])


#: result properties loss_fields reads (each an array over the result's points)
_RESULT_ARRAYS = ("load_dependent_loss", "load_independent_loss", "clutch_drag_loss",
                  "bearing_no_load_loss", "seal_loss", "input_power", "output_power",
                  "total_loss", "efficiency")


def _arrays(result) -> dict[str, Any]:
    """The derived arrays of a result that :func:`loss_fields` reads, computed once per result
    (its properties sum over all points: read per sample they made a group of n samples cost
    O(n²)); kept on the result object."""
    cache = result.__dict__.get("_loss_field_arrays")
    if cache is None:
        cache = {k: np.asarray(getattr(result, k)) for k in _RESULT_ARRAYS}
        cache["stage_total_w"] = [np.asarray(st.total_w) for st in result.stages]
        cache["mesh_total_w"] = [{k: np.asarray(m.total_w) for k, m in st.meshes.items()}
                                 for st in result.stages]
        result.__dict__["_loss_field_arrays"] = cache
    return cache


def _mesh(st, kinds: tuple[str, ...], i: int, totals: dict | None = None) -> dict:
    """The meshes of a stage of the given kinds as one message entry: sums of powers, the
    minimum film parameter; the mean friction coefficient of the first (a single mesh of a
    simple stage; compound stages have several of a kind). ``totals``: the meshes' total_w
    arrays by key (computed once per result)."""
    keys = [k for k, m in st.meshes.items() if m.kind in kinds]
    ms = [st.meshes[k] for k in keys]
    if not ms:
        return {"sliding_w": 0.0, "rolling_w": 0.0, "total_w": 0.0,
                "min_film_parameter": NAN, "mean_friction_coefficient": NAN}
    film = [_f(m.min_film_parameter, i) for m in ms]
    film = [x for x in film if not math.isnan(x)]
    return {"sliding_w": sum(_f(m.sliding_w, i) for m in ms),
            "rolling_w": sum(_f(m.rolling_w, i) for m in ms),
            "total_w": sum(_f(totals[k] if totals is not None else st.meshes[k].total_w, i)
                           for k in keys),
            "min_film_parameter": min(film) if film else NAN,
            "mean_friction_coefficient": _f(ms[0].mean_friction_coefficient, i)}


#: Status text of a valid sample in a gear held only by overrunning one-way clutches.
FREEWHEELING = ("ok: freewheeling (one-way clutch overrunning): no torque transmitted, no "
                "engine braking")


def _freewheeling(result, i: int) -> bool:
    fw = getattr(result, "freewheeling", None)
    return fw is not None and bool(fw[i])


def loss_fields(result, i: int) -> dict[str, Any]:
    """Fields of GearTrainLoss (without header) for point ``i`` of a PowerFlowResult (whose
    ``efficiency`` follows the core's rule, :func:`gearloss_core.gearbox.validity.efficiency`: NaN, not a
    number like -3e10 %, when the power is near zero or the loss exceeds it)."""
    a = _arrays(result)
    stages = []
    for j, st in enumerate(result.stages):
        # Planet-planet meshes (double-planet and compound stages) have no field of their own;
        # they are external, so they are reported with the sun-planet meshes (sums of powers;
        # min film parameter). A compound stage's several meshes of a kind are summed.
        sp = _mesh(st, SUN_PLANET_KINDS, i, a["mesh_total_w"][j])
        stages.append({
            "name": st.name,
            "loaded": bool(st.loaded[i]),
            "sun_planet": sp,
            "ring_planet": _mesh(st, RING_PLANET_KINDS, i, a["mesh_total_w"][j]),
            "planet_bearings": {"total_w": _f(st.bearings_w, i),
                                "radial_load_n": _f(st.bearing_radial_load_n, i),
                                "min_film_parameter": _f(st.bearing_min_film_parameter, i)},
            "total_w": _f(a["stage_total_w"][j], i),
            "carrier_speed": _f(st.carrier_speed, i),
            "planet_speed": _f(st.planet_speed, i),
        })
    spin = result.spin
    elements = list(spin.elements.values()) if spin is not None else []
    return {
        "gear": int(result.gear),
        "scope": "total" if spin is not None else "load-dependent",
        "load_dependent_loss": _f(a["load_dependent_loss"], i),
        "load_independent_loss": _f(a["load_independent_loss"], i),
        "clutch_drag_loss": _f(a["clutch_drag_loss"], i),
        "bearing_no_load_loss": _f(a["bearing_no_load_loss"], i),
        "seal_loss": _f(a["seal_loss"], i),
        "open_elements": [p.name for p in elements],
        "open_element_slip": [_f(p.relative_speed, i) for p in elements],
        "open_element_drag": [_f(p.torque, i) for p in elements],
        "open_element_loss": [_f(p.power_w, i) for p in elements],
        "input_speed": _f(result.input_speed, i),
        "input_torque": _f(result.input_torque, i),
        "output_speed": _f(result.output_speed, i),
        "output_torque": _f(result.output_torque, i),
        "input_power": _f(a["input_power"], i),
        "output_power": _f(a["output_power"], i),
        "total_loss": _f(a["total_loss"], i),
        "efficiency": _f(a["efficiency"], i),
        "oil_temperature": _f(result.oil_temperature_c, i),
        "stages": stages,
        "iterations": int(result.point_iterations[i] if result.point_iterations is not None
                          else result.iterations),
        "converged": bool(result.converged[i]),
        "residual": _f(result.residual, i),
        "loss_model": str(result.loss_model),
        "evaluator": EXACT,  # a PowerFlowResult is the converged power flow
        "valid": True,
        "status": FREEWHEELING if _freewheeling(result, i) else "ok",
        "status_code": STATUS_OK,
    }


def invalid_fields(gear: int, status: str, code: int, *, input_speed=NAN, input_torque=NAN,
                   oil_temperature=NAN, loss_model: str = "", stage_names=()) -> dict[str, Any]:
    """Fields of a GearTrainLoss that carries no loss (neutral, shift, stale or bad input):
    ``valid`` false, ``status`` the reason and ``status_code`` its STATUS_* number, numbers NaN
    (the measured inputs are kept)."""
    nan_mesh = {"sliding_w": NAN, "rolling_w": NAN, "total_w": NAN,
                "min_film_parameter": NAN, "mean_friction_coefficient": NAN}
    return {
        "gear": int(gear), "input_speed": float(input_speed), "input_torque": float(input_torque),
        "output_speed": NAN, "output_torque": NAN, "input_power": NAN, "output_power": NAN,
        "total_loss": NAN, "efficiency": NAN, "oil_temperature": float(oil_temperature),
        "scope": "", "load_dependent_loss": NAN, "load_independent_loss": NAN,
        "clutch_drag_loss": NAN, "bearing_no_load_loss": NAN, "seal_loss": NAN,
        "open_elements": [], "open_element_slip": [], "open_element_drag": [],
        "open_element_loss": [],
        "stages": [{"name": n, "loaded": False, "sun_planet": dict(nan_mesh),
                    "ring_planet": dict(nan_mesh),
                    "planet_bearings": {"total_w": NAN, "radial_load_n": NAN,
                                        "min_film_parameter": NAN},
                    "total_w": NAN, "carrier_speed": NAN, "planet_speed": NAN}
                   for n in stage_names],
        "iterations": 0, "converged": False, "residual": NAN, "loss_model": loss_model,
        "evaluator": "", "valid": False, "status": status, "status_code": int(code),
    }


def fill(factory: Callable[[str], Callable[..., Any]], fields: dict[str, Any], header=None):
    """Build a GearTrainLoss from ``fields`` with message classes given by ``factory(name)``
    for ``"GearTrainLoss"``, ``"StageLoss"``, ``"MeshLoss"``, ``"BearingLoss"`` (keyword
    constructors, as both rclpy and rosbags message classes have)."""
    stage_cls, mesh_cls, bear_cls = factory("StageLoss"), factory("MeshLoss"), factory("BearingLoss")
    stages = [stage_cls(name=s["name"], loaded=s["loaded"],
                        sun_planet=mesh_cls(**s["sun_planet"]),
                        ring_planet=mesh_cls(**s["ring_planet"]),
                        planet_bearings=bear_cls(**s["planet_bearings"]),
                        total_w=s["total_w"], carrier_speed=s["carrier_speed"],
                        planet_speed=s["planet_speed"]) for s in fields["stages"]]
    kw = dict(fields, stages=stages)
    if header is not None:
        kw["header"] = header
    cls = factory("GearTrainLoss")
    if is_dataclass(cls):  # rosbags classes serialise float64[] from numpy arrays (rclpy: lists)
        for key in FLOAT_ARRAY_FIELDS:
            kw[key] = np.asarray(kw[key], dtype=np.float64)
    has_evaluator = ("evaluator" in cls.__dataclass_fields__ if is_dataclass(cls)
                     else hasattr(cls, "evaluator"))
    if has_evaluator:
        # fields of loss_fields (a PowerFlowResult: the converged power flow) or invalid_fields
        kw.setdefault("evaluator", "exact" if kw.get("valid") else "")
    else:
        # gearloss_msgs built from definitions older than the evaluator field (an installed
        # interface package not rebuilt since): the message goes without it
        kw.pop("evaluator", None)
    return cls(**kw)


#: float64[] fields of GearTrainLoss.
FLOAT_ARRAY_FIELDS = ("open_element_slip", "open_element_drag", "open_element_loss")



# ------------------------------------------------------------------ column form (many samples)
class _ColumnPlan:
    """Where the GearTrainLoss numbers of every sample of one component layout come from: the
    column groups whose sums, minima or values each field is, as index arrays for one
    ``reduceat`` or gather over all samples (built once per layout, :func:`_column_plan`).

    Sums over the components (W) are taken over the component array with a zero column
    appended (index C), so that an empty group (a stage without a mesh kind) sums to 0; film
    minima over the indicators with a NaN column appended (index I): ``fmin`` ignores NaN, so
    a group's minimum is that of the meshes with a contact, NaN if none has (as
    :func:`_mesh`)."""

    def __init__(self, layout):
        n_c, n_i = len(layout.components), len(layout.indicators)
        kinds = (SUN_PLANET_KINDS, RING_PLANET_KINDS)
        sums: list[list[int]] = []   # component groups, summed
        films: list[list[int]] = []  # indicator groups, minimum ignoring NaN
        picks: list[int] = []        # indicator columns taken as they are
        self.bearing = []            # component column of each stage's planet bearings
        for j, stage in enumerate(layout.stages):
            for kind in kinds:
                keys = layout.mesh_kind_keys(stage, kind)
                for part in ("sliding", "rolling"):
                    sums.append(layout.mesh_kind_columns(stage, kind, part))
                films.append([layout.index(f"{stage}.{k}.min_film_parameter") for k in keys])
                # the mean μ of the kind's first mesh, as _mesh reports it
                picks.append(layout.index(f"{stage}.{keys[0]}.mean_friction_coefficient")
                             if keys else n_i)
            picks += [layout.index(f"{stage}.bearings.radial_load_n"),
                      layout.index(f"{stage}.bearings.min_film_parameter")]
            self.bearing.append(layout.index(f"{stage}.bearings"))
        n_dep = layout.n_load_dependent
        self.n_stage_groups = len(sums)   # 4 per stage: sun sliding, rolling; ring sliding, rolling
        sums += [list(c) for c in layout.stage_columns]
        sums += [list(range(n_dep)), list(range(n_dep, n_c))]
        sums += [layout.spin_kind_columns(k) for k in ("clutch_drag", "bearing_no_load", "seal")]
        self.n_components, self.n_indicators = n_c, n_i
        self.sum_order, self.sum_starts = _groups(sums, n_c)
        self.film_order, self.film_starts = _groups(films, n_i)
        self.picks = np.array(picks, dtype=np.intp)

    #: samples per pass of :meth:`evaluate` (its gathered copies of a pass stay in cache)
    CHUNK = 2048

    def evaluate(self, components: np.ndarray, indicators: np.ndarray):
        """(sums (n, G) W, film minima (n, 2S), picked indicators (n, 4S)) of n samples."""
        n = components.shape[0]
        sums = np.zeros((n, self.sum_starts.size))
        films = np.full((n, self.film_starts.size), np.nan)
        picks = np.full((n, self.picks.size), np.nan)
        for a in range(0, n, self.CHUNK):
            rows = slice(a, a + self.CHUNK)
            m = min(n, a + self.CHUNK) - a
            cx = np.zeros((m, self.n_components + 1))
            cx[:, :-1] = components[rows]
            ix = np.full((m, self.n_indicators + 1), np.nan)
            ix[:, :-1] = indicators[rows]
            sums[rows] = np.add.reduceat(cx[:, self.sum_order], self.sum_starts, axis=1)
            films[rows] = np.fmin.reduceat(ix[:, self.film_order], self.film_starts, axis=1)
            picks[rows] = ix[:, self.picks]
        return sums, films, picks


def _groups(groups: list[list[int]], empty: int) -> tuple[np.ndarray, np.ndarray]:
    """(concatenated columns, start of each group) for ``reduceat``; an empty group is the
    one column ``empty``."""
    groups = [g if len(g) else [empty] for g in groups]
    starts = np.cumsum([0] + [len(g) for g in groups[:-1]])
    return np.array([c for g in groups for c in g], dtype=np.intp), starts.astype(np.intp)


@lru_cache(maxsize=64)
def _column_plan(layout) -> _ColumnPlan:
    return _ColumnPlan(layout)


def sample_columns(res, *, scope: str) -> dict[str, Any]:
    """Fields of GearTrainLoss (without header) of every sample of a
    :class:`gearloss_core.evaluation.evaluators.SampleLosses` as columns: the mapping of
    :func:`loss_fields`, from the evaluators' arrays (each computed once, in a few array
    operations per series: :class:`_ColumnPlan`). The element arrays (``open_element_*``) are
    (n, E) over ``layout.open_elements`` and ``open_elements`` is that tuple; ``status``,
    ``status_code`` and ``evaluator`` are left to the caller. Take a group of samples that share
    one layout with :func:`take_columns`."""
    lay = res.layout
    comps = res.components
    plan = _column_plan(lay)
    sums, films, picks = plan.evaluate(comps, res.indicators)
    mesh_total = sums[:, 0:plan.n_stage_groups:2] + sums[:, 1:plan.n_stage_groups:2]
    n_s = len(lay.stages)
    stage_total = sums[:, plan.n_stage_groups:plan.n_stage_groups + n_s]
    (load_dependent, load_independent, clutch_drag, bearing_no_load,
     seal) = sums[:, plan.n_stage_groups + n_s:].T
    stages = []
    for j, name in enumerate(lay.stages):
        meshes = [{"sliding_w": sums[:, 4 * j + 2 * k], "rolling_w": sums[:, 4 * j + 2 * k + 1],
                   "total_w": mesh_total[:, 2 * j + k], "min_film_parameter": films[:, 2 * j + k],
                   "mean_friction_coefficient": picks[:, 4 * j + k]} for k in (0, 1)]
        stages.append({
            "name": name,
            "loaded": res.loaded[:, j],
            "sun_planet": meshes[0],
            "ring_planet": meshes[1],
            "planet_bearings": {
                "total_w": comps[:, plan.bearing[j]],
                "radial_load_n": picks[:, 4 * j + 2],
                "min_film_parameter": picks[:, 4 * j + 3]},
            "total_w": stage_total[:, j],
            "carrier_speed": res.carrier_speed[:, j],
            "planet_speed": res.planet_speed[:, j],
        })
    assert res.element_slip is not None   # set by every evaluator
    return {
        "gear": res.gear,
        "scope": scope,
        "load_dependent_loss": load_dependent,
        "load_independent_loss": load_independent,
        "clutch_drag_loss": clutch_drag,
        "bearing_no_load_loss": bearing_no_load,
        "seal_loss": seal,
        "open_elements": list(lay.open_elements),
        "open_element_slip": res.element_slip,
        "open_element_drag": res.element_drag,
        "open_element_loss": res.element_loss,
        "input_speed": res.input_speed, "input_torque": res.input_torque,
        "output_speed": res.output_speed, "output_torque": res.output_torque,
        "input_power": res.input_power, "output_power": res.output_power,
        "total_loss": res.total_loss,
        "efficiency": res.efficiency,
        "oil_temperature": res.oil_temperature_c,
        "stages": stages,
        "iterations": res.iterations,
        "converged": res.converged,
        "residual": res.residual,
        "loss_model": str(res.loss_model),
        "valid": True,
    }


def take_columns(columns: dict[str, Any], idx, n: int, open_elements=None) -> dict[str, Any]:
    """The rows ``idx`` of column fields over n samples (arrays of first dimension n are
    indexed, everything else kept; every row in order: the columns themselves, in a new
    top-level dict); ``open_elements`` (indices into the element arrays) selects the open shift
    elements of the group."""
    def take(v):
        if isinstance(v, dict):
            return {k: take(x) for k, x in v.items()}
        if isinstance(v, list) and v and isinstance(v[0], dict):
            return [take(x) for x in v]
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n:
            return v[idx]
        return v

    idx = np.asarray(idx)
    if idx.size == n and (idx == np.arange(n)).all():
        out = dict(columns)   # every row in order: the columns as they are
    else:
        out = take(columns)
    if open_elements is not None:
        k = list(open_elements)
        out["open_elements"] = [columns["open_elements"][j] for j in k]
        for key in FLOAT_ARRAY_FIELDS:
            out[key] = out[key][:, k]
    return out


def invalid_columns(gear, status: str, code: int, *, input_speed, input_torque, oil_temperature,
                    loss_model: str = "", stage_names=()) -> dict[str, Any]:
    """:func:`invalid_fields` for many samples with the same status: the measured inputs (and
    the gear) as arrays, the rest as there."""
    f = invalid_fields(0, status, code, loss_model=loss_model, stage_names=stage_names)
    f.update(gear=np.asarray(gear), input_speed=np.asarray(input_speed, dtype=float),
             input_torque=np.asarray(input_torque, dtype=float),
             oil_temperature=np.asarray(oil_temperature, dtype=float), evaluator="")
    return f


# ---------------------------------------------------------------------------------------------
# A sample series from the core's evaluators (exact or table) -> fields, O(1) per sample


def batch_columns(losses, scope: str, columns: dict[str, Any] | None = None) -> dict[str, Any]:
    """GearTrainLoss field values of every sample of a
    :class:`gearloss_core.evaluation.evaluators.SampleLosses` (the result of either evaluator) as lists
    over the samples; :func:`batch_fields` picks one sample's fields from them (O(1)).

    The mapping is :func:`sample_columns`, the analyzer's, turned into Python lists once per
    series; ``scope`` is the model's (``"total"`` or ``"load-dependent"``). A sample whose gear
    is held by an overrunning one-way clutch (``SampleLosses.freewheeling``) transmits nothing
    and says so (:data:`FREEWHEELING`). ``columns``: the series' :func:`sample_columns`, if
    already computed."""
    def lists(v):
        if isinstance(v, dict):
            return {k: lists(x) for k, x in v.items()}
        if isinstance(v, list) and v and isinstance(v[0], dict):
            return [lists(x) for x in v]
        return v.tolist() if isinstance(v, np.ndarray) else v

    out = lists(columns if columns is not None else sample_columns(losses, scope=scope))
    n = len(losses)
    fw = losses.freewheeling if losses.freewheeling is not None else np.zeros(n, dtype=bool)
    assert losses.element_slip is not None   # set by every evaluator
    out.update(n=n, freewheeling=fw.tolist(), evaluator=losses.evaluator.tolist(),
               open=(~np.isnan(losses.element_slip)).tolist())
    return out


_SCALARS = ("input_speed", "input_torque", "output_speed", "output_torque", "input_power",
            "output_power", "total_loss", "efficiency", "oil_temperature",
            "load_dependent_loss", "load_independent_loss", "clutch_drag_loss",
            "bearing_no_load_loss", "seal_loss", "residual")


def batch_fields(columns: dict[str, Any], i: int) -> dict[str, Any]:
    """Fields of GearTrainLoss (without header) for sample ``i`` of :func:`batch_columns`
    (a sample with a loss; the same fields as :func:`loss_fields`, plus its evaluator)."""
    c = columns

    def pick(v):   # a column, or a value shared by every sample (a stage without a mesh kind)
        return v[i] if isinstance(v, list) else v

    stages = [{k: ({kk: pick(vv) for kk, vv in v.items()} if isinstance(v, dict)
                   else v if k == "name" else pick(v)) for k, v in st.items()}
              for st in c["stages"]]
    opened = [k for k, is_open in enumerate(c["open"][i]) if is_open]
    out = {key: c[key][i] for key in _SCALARS}
    out.update({
        "gear": int(c["gear"][i]), "scope": c["scope"], "stages": stages,
        "open_elements": [c["open_elements"][k] for k in opened],
        **{key: [c[key][i][k] for k in opened] for key in FLOAT_ARRAY_FIELDS},
        "iterations": int(c["iterations"][i]), "converged": bool(c["converged"][i]),
        "loss_model": c["loss_model"], "evaluator": str(c["evaluator"][i]), "valid": True,
        "status": FREEWHEELING if c["freewheeling"][i] else "ok", "status_code": STATUS_OK,
    })
    return out


def assign(msg, fields: dict[str, Any], factory: Callable[[str], Callable[..., Any]],
           header=None):
    """Write ``fields`` into an existing GearTrainLoss ``msg`` (a publisher that serialises on
    publish, as rclpy's, can reuse one message for every sample); its stage messages are reused
    when their number matches, else built with ``factory`` as in :func:`fill`. Returns msg."""
    stages = fields["stages"]
    if len(msg.stages) != len(stages):
        msg.stages = [factory("StageLoss")(sun_planet=factory("MeshLoss")(),
                                           ring_planet=factory("MeshLoss")(),
                                           planet_bearings=factory("BearingLoss")())
                      for _ in stages]
    for st_msg, st in zip(msg.stages, stages):
        for key, value in st.items():
            if isinstance(value, dict):
                part = getattr(st_msg, key)
                for k, v in value.items():
                    setattr(part, k, v)
            else:
                setattr(st_msg, key, value)
    for key, value in fields.items():
        if key != "stages":
            setattr(msg, key, value)
    if header is not None:
        msg.header = header
    return msg
