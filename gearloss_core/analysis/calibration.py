"""Calibration of the default model's global parameters to the paper's two reported totals.

Discipline (issue "contact-level EHL loss models"): at most three global physical parameters of
the default model may be fitted, and only to the totals at 150 N·m / 2250 rpm / 90 °C:
G2 465 W and G7 129 W (Janakiraman, Kahraman & Talbot 2017, §3). No per-gear, per-stage or
per-case factor. Everything else the paper reports is then a prediction
(:mod:`gearloss_core.analysis.validation`).

With two targets and up to three parameters the fit is regularised: the objective is the sum of
squared log-errors of the two totals plus a small penalty on each parameter's log-distance from
its published/typical starting value, so that an underdetermined direction stays where the
literature puts it instead of drifting.

The fitted values are stored in ``gearloss_core/data/ehl_calibration.toml`` (with the residuals
and the date) and become the defaults of the ``"ehl"`` model; ``"ehl-uncalibrated"`` keeps the
literature defaults.

The stored values were fitted with the power flow's ``loss_allocation="paper"`` (Eq. 11a), before
the default became ``"carrier"``; the fit runs with the power flow's default allocation unless
``loss_allocation`` is passed among ``fixed``. With the stored values, ``"carrier"`` gives G2
463.4 W (−0.34 %) and G7 129.0 W (+0.01 %); a refit with it moves boundary_friction 0.06106 ->
0.06127 and rolling_traction_factor 0.2795 -> 0.2786 (palmgren_f1 unchanged).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize
import scipy.stats

from ..chain import TransmissionModel
from ..extras import require
from ..losses.models import CALIBRATION_FILE, load_calibration
from ..losses.registry import LOSS_MODELS, get_loss_model
from ..gearbox.transmission import gear_label, load_transmission, parse_gear

from ..units import RPM
TARGETS_W = {2: 465.0, 7: 129.0}
POINT = dict(torque_nm=150.0, speed_rpm=2250.0, oil_c=90.0)


def totals(params: dict, transmission=None, model="ehl-uncalibrated", **fixed) -> dict[int, float]:
    """Totals at the paper's point for the calibration gears with the given parameters."""
    tm = TransmissionModel(transmission or load_transmission(), model, scope="load-dependent",
                           **fixed, **params)
    return {g: float(tm.solve(g, POINT["speed_rpm"] * RPM, POINT["torque_nm"],
                              oil_temperature_c=POINT["oil_c"]).total_loss[0])
            for g in TARGETS_W}


#: The default calibration: the three global parameters of the ``ehl`` model, their
#: literature starting values and physical bounds, and the options held fixed.
DEFAULT_START = {"boundary_friction": 0.10,  # boundary μ of steel in additive oils, 0.08–0.13
                 "rolling_traction_factor": 0.5,  # (0, 1]: thermal/starvation reduction
                 "palmgren_f1": 3.0e-4}  # Palmgren f1, caged cylindrical roller bearing
DEFAULT_BOUNDS = {"boundary_friction": (0.02, 0.20), "rolling_traction_factor": (0.05, 1.0),
                  "palmgren_f1": (5e-5, 1.5e-3)}
DEFAULT_FIXED: dict[str, Any] = {"bearing_load_term": "palmgren_m1"}


def calibrate_default(transmission=None) -> dict:
    """Fit the ``ehl`` model's three calibration parameters with the default anchors."""
    return fit(DEFAULT_START, DEFAULT_BOUNDS, transmission=transmission, **DEFAULT_FIXED)


def fit(start: dict[str, float], bounds: dict[str, tuple[float, float]], *,
        regularisation: float = 0.02, transmission=None, **fixed) -> dict:
    """Fit ``start``'s parameters (≤ 3) to the two totals; returns values, totals, residuals."""
    names = list(start)
    if not 1 <= len(names) <= 3:
        raise ValueError("calibrate one to three global parameters")
    x0 = np.log([start[n] for n in names])
    lo = np.log([bounds[n][0] for n in names])
    hi = np.log([bounds[n][1] for n in names])

    def residuals(x):
        p = dict(zip(names, np.exp(x)))
        t = totals(p, transmission, **fixed)
        r = [math.log(t[g] / TARGETS_W[g]) for g in TARGETS_W]
        return np.array(r + list(regularisation * (x - x0)))

    sol = scipy.optimize.least_squares(residuals, x0, bounds=(lo, hi), x_scale=1.0,
                                       diff_step=1e-3)
    values = dict(zip(names, map(float, np.exp(sol.x))))
    t = totals(values, transmission, **fixed)
    return {"parameters": values, "totals_w": t,
            "relative_error": {g: t[g] / TARGETS_W[g] - 1 for g in TARGETS_W},
            "fixed": fixed, "start": start}


def write_calibration(result: dict, path: Path | None = None) -> Path:
    path = path or Path(__file__).parents[1] / "data" / CALIBRATION_FILE
    lines = [
        "# Fitted global parameters of the default 'ehl' loss model.",
        "# Written by `gearloss calibrate` (gearloss_core/analysis/calibration.py). Fitted ONLY to the",
        "# paper's totals at 150 N·m / 2250 rpm / 90 °C: G2 465 W, G7 129 W.",
        f"# date = {date.today().isoformat()}",
        "",
        "[parameters]",
    ]
    lines += [f"{k} = {v:.6g}" for k, v in result["parameters"].items()]
    lines += ["", "[fixed]  # options held fixed during the fit (part of the calibrated model)"]
    for k, v in result["fixed"].items():
        lines.append(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"')
    lines += ["", "[start]  # literature/typical starting values (regularisation anchor)"]
    lines += [f"{k} = {v:.6g}" for k, v in result["start"].items()]
    lines += ["", "[result]"]
    lines += [f"total_G{g}_w = {v:.4f}" for g, v in result["totals_w"].items()]
    lines += [f"relative_error_G{g} = {v:.3e}" for g, v in result["relative_error"].items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ================================================================================================
# Calibration to measured losses (`gearloss calibrate --data FILE`)
# ================================================================================================
#
# The model is fitted to measured losses of the user's transmission by weighted (robust) least
# squares over the logarithms of the chosen parameters (positive, spanning decades):
#
#     r_i(x) = sqrt(w_i) * (P_model,i(exp x) - P_meas,i)                    [W]
#
# solved with ``scipy.optimize.least_squares`` (trust-region reflective, the parameters' declared
# bounds). A robust loss (``soft_l1``, ``huber``, ``cauchy``) is applied in a second pass whose
# scale ``f_scale`` is 1.4826 · MAD of the first (linear) pass's residuals. The covariance of the
# log-parameters is the Gauss-Newton one, C = s² (JᵀJ)⁻¹ with s² = 2·cost/(m − p) (Bates & Watts
# 1988, Nonlinear Regression Analysis, §2.3; J is the (robust-weighted) Jacobian at the optimum),
# and the 95 % intervals are x ± t(0.975, m − p) · sqrt(C_jj), exponentiated (asymmetric in the
# parameters). The data can separate the parameters only if J has full column rank; its condition
# number (singular values of J with columns of unit norm) is reported and above
# :data:`IDENTIFIABILITY_CONDITION` (or with fewer points than parameters) the fit is flagged
# non-identifiable: the intervals along the poorly determined direction are then meaningless.
#
# Calibration always runs on the paper's load-dependent scope (mesh and bearing losses): the
# load-independent drag losses have their own data (the transmission file's drag section) and are
# not what the three global EHL parameters describe. A measured loss that includes drag losses
# should have them subtracted, or be fitted with ``scope="total"`` explicitly (the model's drag
# losses are then part of the prediction but not fitted).

#: Condition number of the column-normalised Jacobian above which the data cannot separate the
#: parameters (an assumption: with cond(J) = 1e3, a relative change of 1e-3 of the residual
#: vector's norm moves the estimate by the order of its own size along the weak direction).
IDENTIFIABILITY_CONDITION = 1.0e3
#: Base model of a calibration: the ``ehl`` physics with its literature defaults and the options
#: the bundled calibration holds fixed.
DEFAULT_BASE_MODEL = "ehl-uncalibrated"
ROBUST_LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
CSV_REQUIRED = ("gear", "input_speed_rpm", "input_torque_nm", "oil_temp_c")
#: The paper's two totals as a dataset of ``gearloss calibrate --data`` (bundled CSV).
PAPER_TWO_POINT_CSV = "paper_two_point.csv"


class CalibrationError(ValueError):
    """Calibration data or options that cannot be used (the message says why)."""


@dataclass
class CalibrationData:
    """Measured operating points and losses, SI, arrays of shape (m,).

    ``loss`` is the measured load-dependent loss P_in − P_out (W); when only the output torque was
    measured and not the output speed, the output speed is the kinematic one (input speed / ratio)
    and is filled in by :func:`measured_loss`.
    """

    gear: np.ndarray
    input_speed: np.ndarray  #: rad/s
    input_torque: np.ndarray  #: N·m
    oil_temperature_c: np.ndarray  #: °C
    loss: np.ndarray | None = None  #: W, measured loss (None: from the output torque)
    output_torque: np.ndarray | None = None  #: N·m
    output_speed: np.ndarray | None = None  #: rad/s (None: kinematic)
    weight: np.ndarray | None = None  #: -, relative weights (default 1)
    source: str = ""
    sha256: str = ""

    def __len__(self) -> int:
        return int(self.gear.size)

    def subset(self, idx) -> "CalibrationData":
        def take(a):
            return None if a is None else np.asarray(a)[idx]
        return CalibrationData(self.gear[idx], self.input_speed[idx], self.input_torque[idx],
                               self.oil_temperature_c[idx], take(self.loss),
                               take(self.output_torque), take(self.output_speed),
                               take(self.weight), self.source, self.sha256)


def file_sha256(path) -> str:
    import hashlib

    h = hashlib.sha256()
    p = Path(path)
    files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
    for q in files:
        with open(q, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def read_calibration_csv(path) -> CalibrationData:
    """Read a CSV with columns ``gear, input_speed_rpm, input_torque_nm, oil_temp_c`` and either
    ``output_torque_nm`` or ``loss_w``; optional ``weight`` and ``output_speed_rpm``. Gears as in
    the transmission file (``R`` or ``-1`` for reverse)."""
    import csv


    path = Path(path)
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.lstrip().startswith("#")))
    if not rows:
        raise CalibrationError(f"{path}: no data rows")
    cols = set(rows[0])
    missing = [c for c in CSV_REQUIRED if c not in cols]
    if missing:
        raise CalibrationError(f"{path}: missing column(s) {', '.join(missing)} (needed: "
                               f"{', '.join(CSV_REQUIRED)} and output_torque_nm or loss_w)")
    if "loss_w" not in cols and "output_torque_nm" not in cols:
        raise CalibrationError(f"{path}: needs a column loss_w or output_torque_nm")

    def col(name, scale=1.0):
        if name not in cols:
            return None
        out = np.empty(len(rows))
        for i, r in enumerate(rows):
            try:
                out[i] = float(r[name]) * scale
            except (TypeError, ValueError):
                raise CalibrationError(f"{path}: row {i + 2}: {name} = {r[name]!r} is not a "
                                       f"number") from None
        if not np.all(np.isfinite(out)):
            raise CalibrationError(f"{path}: column {name} has non-finite values")
        return out

    try:
        gear = np.array([parse_gear(r["gear"]) for r in rows], dtype=int)
    except ValueError as exc:
        raise CalibrationError(f"{path}: {exc}") from None
    w = col("weight")
    if w is not None and np.any(w < 0):
        raise CalibrationError(f"{path}: negative weight")
    loss = col("loss_w")
    return CalibrationData(gear, col("input_speed_rpm", RPM), col("input_torque_nm"),
                           col("oil_temp_c"), loss,
                           None if loss is not None else col("output_torque_nm"),
                           col("output_speed_rpm", RPM), w, str(path), file_sha256(path))


#: Readers of other data formats: pairs ``(accepts(path) -> bool, read(path, **options) -> data)``.
#: gearloss_ros registers the bag reader (the core never imports ROS packages).
DATA_READERS: list = []


def read_calibration_data(path, **options) -> CalibrationData:
    """A CSV, or any format a registered reader accepts (a bag, with gearloss_ros)."""
    p = Path(path)
    if not p.exists():
        raise CalibrationError(f"{p}: no such file or directory")
    for accepts, read in DATA_READERS:
        if accepts(p):
            return read(p, **options)
    if p.is_dir() or p.suffix == ".mcap":
        raise CalibrationError(f"{p}: reading bags needs gearloss_ros (pip install "
                               f"'gearloss[bags]')")
    return read_calibration_csv(p)


def measured_loss(data: CalibrationData, tm: TransmissionModel) -> np.ndarray:
    """P_in − P_out of the data (W); the output speed is the kinematic one where not measured."""
    if data.loss is not None:
        return np.asarray(data.loss, float)
    w_out = data.output_speed
    if w_out is None:
        ratio = np.array([tm.ratio(int(g)) for g in data.gear])
        w_out = data.input_speed / ratio
    return data.input_speed * data.input_torque - w_out * data.output_torque


def calibratable_parameters(model: str = DEFAULT_BASE_MODEL) -> dict[str, tuple[float, float]]:
    """The parameters (with bounds) a model declares for calibration."""

    get_loss_model("none")  # registers the models
    factory = LOSS_MODELS.get(model)
    cls = factory if isinstance(factory, type) else type(get_loss_model(model))
    return dict(getattr(cls, "CALIBRATABLE_PARAMETERS", {}))


class _Predictor:
    """Predicted losses of the data's points for parameter values; one TransmissionModel (its
    cached gear trains), a fresh loss model per evaluation."""

    def __init__(self, data: CalibrationData, model: str, fixed: dict, transmission, scope):

        self.data, self.model, self.fixed = data, model, dict(fixed)
        self.get = get_loss_model
        self.tm = TransmissionModel(transmission, model, scope=scope, **fixed)
        self.evaluations = 0

    def __call__(self, params: dict, idx=None) -> np.ndarray:
        d = self.data if idx is None else self.data.subset(idx)
        lm = self.get(self.model, **self.fixed, **params)
        self.tm.loss_model = lm
        if hasattr(self.tm, "exact"):  # the exact evaluator holds the model it solves with
            self.tm.exact.loss_model = lm
        sol = self.tm.solve_samples(d.gear, d.input_speed, d.input_torque, d.oil_temperature_c,
                                    raise_on_nonconvergence=False)
        self.evaluations += 1
        out = sol.scatter(lambda r: r.total_loss)
        bad = ~np.isfinite(out)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise CalibrationError(
                f"{int(bad.sum())} data point(s) outside the model's validity (first: gear "
                f"{int(d.gear[i])}, {d.input_speed[i] / RPM:.0f} rpm, {d.input_torque[i]:.1f} "
                f"N·m, {d.oil_temperature_c[i]:.1f} °C: "
                f"{sol.reason[i] if sol.reason is not None else 'invalid'})")
        return out


def _solve(pred, names, x0, lo, hi, y, sw, loss, f_scale, idx=None, prior=0.0, anchor=None):
    def resid(x):
        r = sw * (pred(dict(zip(names, np.exp(x))), idx) - y)
        if prior > 0:
            r = np.concatenate([r, prior * (x - anchor)])
        return r

    x0 = np.clip(x0, lo + 1e-12, hi - 1e-12)
    return scipy.optimize.least_squares(resid, x0, bounds=(lo, hi), loss=loss, f_scale=f_scale,
                                        diff_step=1e-4, x_scale=1.0, xtol=1e-6, ftol=1e-8,
                                        max_nfev=40 * (len(names) + 1))


def calibrate_to_data(data: CalibrationData, params=None, *, model: str = DEFAULT_BASE_MODEL,
                      fixed: dict | None = None, start: dict | None = None,
                      bounds: dict | None = None, transmission=None, loss: str = "soft_l1",
                      f_scale: float | None = None, kfold: int = 0, bootstrap: int = 0,
                      prior_weight: float = 0.0, seed: int = 0,
                      scope: str = "load-dependent") -> dict:
    """Fit model parameters to measured losses.

    Parameters
    ----------
    data : CalibrationData
    params : sequence of str, optional
        Parameters to fit; default the model's ``CALIBRATION_PARAMETERS``. Each must be declared
        in the model's ``CALIBRATABLE_PARAMETERS`` (with its bounds) unless ``bounds`` gives it.
    model : str
        Registered base model (default ``"ehl-uncalibrated"``: literature defaults).
    fixed : dict, optional
        Model options held fixed (default :data:`DEFAULT_FIXED` and the stored calibration's
        values of the calibration parameters that are not fitted).
    start : dict, optional
        Starting values (default: the stored calibration, else :data:`DEFAULT_START`).
    loss : {"linear", "soft_l1", "huber", "cauchy", "arctan"}
        Robust loss of ``scipy.optimize.least_squares``.
    f_scale : float, optional
        Robust scale, W (default 1.4826 · MAD of the linear pass's residuals).
    kfold : int
        k-fold cross-validation (refits on k−1 folds, error on the held-out fold); 0: none.
    bootstrap : int
        Number of case-resampling bootstrap refits for percentile intervals; 0: none.
    prior_weight : float
        Weight of a penalty on the log-distance from ``start`` (the regularisation anchors of
        :func:`fit`); 0: none, the data alone.
    scope : {"load-dependent", "total"}
        Default the paper's load-dependent scope (see the module notes); "total" only if asked.

    Returns
    -------
    dict
        ``parameters``, ``intervals`` (95 %, Jacobian), ``standard_errors_log``,
        ``correlation``, ``condition_number``, ``identifiable``, ``warnings``, ``statistics``
        (rms, dof, robust scale, evaluations), ``per_gear`` residuals, ``kfold`` (when asked),
        ``bootstrap_intervals`` (when asked), ``measured_w``, ``predicted_w``, the setup.
    """
    declared = calibratable_parameters(model)
    stored = load_calibration().get("parameters", {}) if model in ("ehl", "ehl-uncalibrated") \
        else {}
    names = list(params) if params else list(DEFAULT_START)
    if fixed is None:  # the stored calibration's other parameters stay as they are
        fixed = {**DEFAULT_FIXED, **{k: v for k, v in stored.items() if k not in names}}
    fixed = dict(fixed)
    if not names:
        raise CalibrationError("no parameters to fit")
    bounds = {**declared, **(bounds or {})}
    unknown = [n for n in names if n not in bounds]
    if unknown:
        raise CalibrationError(f"not a calibratable parameter of {model!r}: "
                               f"{', '.join(unknown)}; known: {', '.join(sorted(declared))}")
    if len(set(names)) != len(names):
        raise CalibrationError("a parameter is named twice in --params")
    if loss not in ROBUST_LOSSES:
        raise CalibrationError(f"loss must be one of {ROBUST_LOSSES}, got {loss!r}")
    if len(data) == 0:
        raise CalibrationError("no data points")
    start = {**DEFAULT_START, **stored, **(start or {})}
    for n in names:
        if n not in start:
            from ..losses.registry import get_loss_model
            start[n] = float(getattr(get_loss_model(model, **fixed), n))
    pred = _Predictor(data, model, fixed, transmission, scope)
    y = measured_loss(data, pred.tm)
    w = np.ones(len(data)) if data.weight is None else np.asarray(data.weight, float)
    sw = np.sqrt(w)
    lo = np.log([bounds[n][0] for n in names])
    hi = np.log([bounds[n][1] for n in names])
    x0 = np.log([start[n] for n in names])
    m, p = len(data), len(names)

    def run(idx=None, x_init=x0, scale=None):
        yy, ss = (y, sw) if idx is None else (y[idx], sw[idx])
        sol = _solve(pred, names, x_init, lo, hi, yy, ss, "linear", 1.0, idx, prior_weight, x0)
        if loss != "linear":
            r = sol.fun[:yy.size]
            fs = scale or max(1.4826 * float(np.median(np.abs(r - np.median(r)))), 1e-3)
            sol = _solve(pred, names, sol.x, lo, hi, yy, ss, loss, fs, idx, prior_weight, x0)
            sol.f_scale = fs
        else:
            sol.f_scale = None
        return sol

    sol = run(scale=f_scale)
    values = dict(zip(names, map(float, np.exp(sol.x))))
    predicted = pred(values)
    resid = predicted - y
    J = np.asarray(sol.jac)[:m]
    dof = m - p
    norms = np.linalg.norm(J, axis=0)
    sv = np.linalg.svd(J / np.where(norms > 0, norms, 1.0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if p <= m and sv.size == p and sv[-1] > 0 else math.inf
    warnings = []
    if m < p:
        warnings.append(f"underdetermined: {p} parameters, {m} data points: the data fix at "
                        f"most {m} combinations of them; the others stay where the start "
                        f"(and the regularisation, prior weight {prior_weight:g}) leave them")
    if not cond < IDENTIFIABILITY_CONDITION:
        warnings.append(f"not identifiable: condition number of the Jacobian {cond:.3g} > "
                        f"{IDENTIFIABILITY_CONDITION:g}: the data cannot separate "
                        f"{', '.join(names)}; intervals along the weak direction are not "
                        f"meaningful")
    cost = 2.0 * float(sol.cost)
    if dof > 0 and math.isfinite(cond):
        s2 = cost / dof
        cov = s2 * np.linalg.pinv(J.T @ J)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        tq = float(scipy.stats.t.ppf(0.975, dof))
        intervals = {n: (float(np.exp(sol.x[j] - tq * se[j])), float(np.exp(sol.x[j] + tq * se[j])))
                     for j, n in enumerate(names)}
        d = np.where(se > 0, se, np.nan)
        corr = cov / np.outer(d, d)
    else:
        se = np.full(p, math.inf)
        intervals = {n: (math.nan, math.nan) for n in names}
        corr = np.full((p, p), math.nan)
    at_bound = [n for j, n in enumerate(names) if sol.active_mask[j] != 0]
    if at_bound:
        warnings.append(f"at a bound: {', '.join(at_bound)} (the interval is not reliable)")
    per_gear = {}
    for g in np.unique(data.gear):
        k = data.gear == g
        per_gear[int(g)] = {"points": int(k.sum()),
                            "mean_residual_w": float(resid[k].mean()),
                            "rms_residual_w": float(np.sqrt(np.mean(resid[k] ** 2))),
                            "mean_relative_residual": float(np.mean(resid[k] / np.where(
                                y[k] != 0, np.abs(y[k]), np.nan)))}
    out: dict[str, Any] = {"parameters": values, "intervals": intervals, "confidence": 0.95,
           "standard_errors_log": dict(zip(names, map(float, se))),
           "correlation": {n: [float(v) for v in corr[j]] for j, n in enumerate(names)},
           "condition_number": cond, "identifiable": cond < IDENTIFIABILITY_CONDITION,
           "warnings": warnings, "per_gear": per_gear,
           "statistics": {"points": m, "parameters": p, "dof": dof,
                          "rms_residual_w": float(np.sqrt(np.mean(resid ** 2))),
                          "weighted_sse_w2": float(np.sum(w * resid ** 2)),
                          "robust_loss": loss, "robust_scale_w": sol.f_scale,
                          "evaluations": pred.evaluations, "optimizer_status": int(sol.status),
                          "optimizer_message": str(sol.message)},
           "measured_w": y, "predicted_w": predicted, "gear": data.gear.copy(),
           "model": model, "fixed": fixed, "start": {n: start[n] for n in names},
           "bounds": {n: tuple(bounds[n]) for n in names}, "scope": scope,
           "prior_weight": prior_weight, "data_file": data.source, "data_sha256": data.sha256}
    rng = np.random.default_rng(seed)
    if kfold:
        if not 2 <= kfold <= m:
            raise CalibrationError(f"k-fold needs 2 <= k <= {m} (points), got {kfold}")
        folds = np.array_split(rng.permutation(m), kfold)
        err = np.empty(m)
        for f in folds:
            train = np.setdiff1d(np.arange(m), f)
            fs = run(train, sol.x, sol.f_scale)
            err[f] = pred(dict(zip(names, np.exp(fs.x))), f) - y[f]
        out["kfold"] = {"k": kfold, "rms_error_w": float(np.sqrt(np.mean(err ** 2))),
                        "mean_abs_error_w": float(np.mean(np.abs(err))),
                        "fit_rms_w": out["statistics"]["rms_residual_w"]}
    if bootstrap:
        xs = []
        for _ in range(int(bootstrap)):
            idx = rng.integers(0, m, m)
            xs.append(run(idx, sol.x, sol.f_scale).x)
        xs = np.exp(np.array(xs))
        out["bootstrap_intervals"] = {n: (float(np.percentile(xs[:, j], 2.5)),
                                          float(np.percentile(xs[:, j], 97.5)))
                                      for j, n in enumerate(names)}
        out["bootstrap_samples"] = int(bootstrap)
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        return '"none"'
    raise TypeError(f"cannot write {v!r} to TOML")


def calibration_toml(res: dict) -> str:
    """The calibration file's text (TOML): data hash, parameters, intervals, fit statistics."""
    lines = ["# gearloss calibration to measured losses (gearloss calibrate --data).",
             "# Load with `--calibration FILE` (CLI, analyzer), node parameter calibration_file,",
             "# or gearloss_core.analysis.calibration.model_from_calibration(FILE).",
             "", "[calibration]",
             f"date = {_toml_value(date.today().isoformat())}",
             f"data_file = {_toml_value(Path(res['data_file']).name if res['data_file'] else '')}",
             f"data_sha256 = {_toml_value(res['data_sha256'])}",
             f"model = {_toml_value(res['model'])}",
             f"scope = {_toml_value(res['scope'])}",
             f"confidence = {_toml_value(res['confidence'])}",
             f"condition_number = {_toml_value(res['condition_number'])}",
             f"identifiable = {_toml_value(bool(res['identifiable']))}",
             f"warnings = {_toml_value(list(res['warnings']))}",
             f"prior_weight = {_toml_value(float(res['prior_weight']))}",
             "", "[parameters]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in res["parameters"].items()]
    lines += ["", "[fixed]  # model options held fixed during the fit (part of the calibration)"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in res["fixed"].items()]
    lines += ["", "[intervals]  # 95 % confidence intervals from the Jacobian (nan: undetermined)"]
    lines += [f"{k} = {_toml_value(list(v))}" for k, v in res["intervals"].items()]
    if "bootstrap_intervals" in res:
        lines += ["", f"[bootstrap_intervals]  # 95 % percentile, {res['bootstrap_samples']} "
                      f"case-resampling refits"]
        lines += [f"{k} = {_toml_value(list(v))}" for k, v in res["bootstrap_intervals"].items()]
    lines += ["", "[correlation]  # rows in the order of [parameters]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in res["correlation"].items()]
    lines += ["", "[statistics]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in res["statistics"].items()]
    if "kfold" in res:
        lines += ["", "[kfold]"] + [f"{k} = {_toml_value(v)}" for k, v in res["kfold"].items()]
    for g, d in res["per_gear"].items():
        lines += ["", f"[per_gear.{_toml_value(str(g))}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d.items()]
    return "\n".join(lines) + "\n"


def write_calibration_file(res: dict, path) -> Path:
    """Write the calibration file atomically (a temporary sibling renamed at the end)."""
    import os

    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_text(calibration_toml(res), encoding="utf-8")
    os.replace(tmp, path)
    return path


def load_calibration_file(path) -> dict:
    """Read a calibration file written by :func:`write_calibration_file` (checked)."""
    path = Path(path)
    try:
        cal = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{path}: not a calibration file: {exc}") from None
    if "calibration" not in cal or "parameters" not in cal:
        raise CalibrationError(f"{path}: not a calibration file (no [calibration] and "
                               f"[parameters] tables)")
    return cal


def model_parameters_from_calibration(path) -> tuple[str, dict]:
    """(loss model name, its keyword parameters) of a calibration file."""
    cal = load_calibration_file(path)
    return cal["calibration"].get("model", DEFAULT_BASE_MODEL), {**cal.get("fixed", {}),
                                                                  **cal["parameters"]}


def model_from_calibration(path, transmission=None, **kw) -> TransmissionModel:
    """A :class:`TransmissionModel` with the loss model of a calibration file."""
    name, params = model_parameters_from_calibration(path)
    return TransmissionModel(transmission, name, **kw, **params)


def plot_calibration(res: dict, path) -> Path:
    """Measured vs predicted loss per point, coloured by gear, with the 1:1 line."""

    require("matplotlib", "the calibration plot")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y, p, g = res["measured_w"], res["predicted_w"], res["gear"]
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for gg in np.unique(g):
        k = g == gg
        ax.plot(y[k], p[k], "o", ms=4, label=f"gear {gear_label(int(gg))}")
    lim = [min(y.min(), p.min()), max(y.max(), p.max())]
    ax.plot(lim, lim, "k-", lw=0.8, label="1:1")
    ax.set_xlabel("measured loss, W")
    ax.set_ylabel("predicted loss, W")
    ax.set_title("calibration: " + ", ".join(f"{k} {v:.4g}" for k, v in
                                           res["parameters"].items()), fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
