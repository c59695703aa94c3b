"""Health residual: measured loss against the model, and a change detector on it.

When the output shaft is measured too (speed and torque), the measured loss is
``P_meas = ω_in·T_in − ω_out·T_out`` and its residual against the model's predicted loss
``r = P_meas − P_model``. A healthy transmission that the model describes has r ≈ 0 within the
measurement uncertainty; a stage whose friction rises (wear, a starved bearing, a wrong oil) makes
r grow. The detector is a two-sided CUSUM (Page 1954, Biometrika 41, "Continuous inspection
schemes") on the residual standardised by its propagated measurement uncertainty::

    σ_T,j = u_T·|T_j| + T_0                        (each torque sensor, j = in, out)
    σ_i²  = (ω_in·σ_T,in)² + (ω_out·σ_T,out)² + (u_ω·P_in)² + (u_ω·P_out)² + (u_M·P_model)²
    z_i  = r_i / σ_i
    S⁺_i = max(0, S⁺_{i−1} + z_i − k),   S⁻_i = max(0, S⁻_{i−1} − z_i − k)

(first-order propagation of independent errors of the four measurements, GUM, JCGM 100:2008,
Eq. 10; a torque sensor's uncertainty as its data sheet states it, "u_T % of reading + T_0",
added linearly; u_ω relative speed errors; u_M a relative model uncertainty). The status is ``OK`` while max(S⁺, S⁻) < ``warn_threshold``, ``WARN`` below
``error_threshold``, ``ERROR`` above; S⁺ is excess loss (degradation), S⁻ a loss below the model
(a sensor or model fault). With z ~ N(0, 1) (healthy, uncertainty stated correctly) the CUSUM's
in-control average run length for the defaults k = 0.1 and h = 100 is about 3·10^10 samples
(Siegmund's approximation, ARL₀ ≈ (e^{2kh'} − 2kh' − 1)/(2k²), h' = h + 1.166; 10 years at
100 Hz); a shift of δσ (δ > k) is detected after about h/(δ − k) samples. The small allowance is
deliberate: a torque sensor of 1 % of reading makes the per-sample σ of the loss several times
the loss itself, so a degradation shifts z by a fraction of σ and is found by accumulation.

The reported ``relative_residual`` is the exponentially weighted mean of r over the mean of
|P_model| with time constant ``smoothing_time_s`` (a ratio of smoothed quantities, so that it
stays finite where the predicted loss passes zero).

Samples without a model loss (NaN: neutral, shift, outside the limits) or with a speed below
``min_speed`` leave the detector's state
unchanged. The same class runs in the live node (one sample at a time) and in the analyzer (a
whole series): same samples, same verdicts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = ("OK", "WARN", "ERROR")


@dataclass(frozen=True)
class HealthParams:
    """Detector parameters (all assumptions, documented defaults).

    torque_uncertainty_pct : 1σ uncertainty of each torque measurement, % of reading (1 %: a
        typical strain-gauge torque shaft or an engine-map torque estimate).
    torque_floor_nm : absolute 1σ part of the torque uncertainty, N·m.
    speed_uncertainty_pct : 1σ uncertainty of each speed measurement, % of reading.
    model_uncertainty_pct : 1σ relative uncertainty of the predicted loss, % (what the model
        cannot know of the user's unit: a healthy unit within it is not an alarm).
    allowance : CUSUM allowance k, in σ per sample.
    warn_threshold, error_threshold : CUSUM decision intervals h, in σ.
    smoothing_time_s : time constant of the smoothed relative residual, s.
    min_speed : samples with an input or output speed below this (rad/s) are not used: speed
        pick-ups read 0 below their detection threshold (about 3 rad/s for inductive sensors),
        which would make the output power vanish and the measured loss the whole input power.
    """

    torque_uncertainty_pct: float = 1.0
    torque_floor_nm: float = 0.8
    speed_uncertainty_pct: float = 0.2
    model_uncertainty_pct: float = 5.0
    allowance: float = 0.1
    warn_threshold: float = 100.0
    error_threshold: float = 300.0
    smoothing_time_s: float = 5.0
    min_speed: float = 5.0

    def __post_init__(self):
        for name in ("torque_uncertainty_pct", "torque_floor_nm", "speed_uncertainty_pct",
                     "model_uncertainty_pct", "allowance", "min_speed"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        if not 0 < self.warn_threshold < self.error_threshold < math.inf:
            raise ValueError("thresholds must satisfy 0 < warn_threshold < error_threshold, got "
                             f"{self.warn_threshold}, {self.error_threshold}")
        if not (math.isfinite(self.smoothing_time_s) and self.smoothing_time_s > 0):
            raise ValueError(f"smoothing_time_s must be > 0, got {self.smoothing_time_s}")


def residual_sigma(p: HealthParams, w_in, t_in, w_out, t_out, p_model):
    """Propagated 1σ uncertainty of the measured-minus-model loss, W (module notes)."""
    ut, uw, um = (p.torque_uncertainty_pct / 100, p.speed_uncertainty_pct / 100,
                  p.model_uncertainty_pct / 100)
    p_in, p_out = w_in * t_in, w_out * t_out
    s_in = ut * np.abs(t_in) + p.torque_floor_nm
    s_out = ut * np.abs(t_out) + p.torque_floor_nm
    var = ((w_in * s_in) ** 2 + (w_out * s_out) ** 2 + (uw * p_in) ** 2 + (uw * p_out) ** 2
           + (um * p_model) ** 2)
    return np.sqrt(var)


@dataclass
class HealthSeries:
    """Per-sample detector output, arrays of shape (n,)."""

    measured_loss: np.ndarray  #: W, P_in − P_out
    residual: np.ndarray  #: W, measured − model (NaN: no model loss)
    sigma: np.ndarray  #: W, propagated 1σ of the residual
    relative_residual: np.ndarray  #: -, smoothed residual / smoothed |model loss|
    cusum_high: np.ndarray  #: σ, S⁺ (excess loss)
    cusum_low: np.ndarray  #: σ, S⁻ (loss below the model)
    level: np.ndarray  #: uint8, OK / WARN / ERROR
    since_s: np.ndarray  #: s, time at which the current level was entered

    def first_time(self, time_s, level: int = WARN) -> float | None:
        """Time of the first sample at ``level`` or above, or None."""
        k = np.flatnonzero(self.level >= level)
        return float(np.asarray(time_s)[k[0]]) if k.size else None

    def alarms(self, level: int = WARN) -> int:
        """Number of transitions from below ``level`` to it or above (alarm episodes)."""
        up = self.level >= level
        return int(np.count_nonzero(up[1:] & ~up[:-1]) + (1 if up.size and up[0] else 0))


class HealthDetector:
    """Two-sided CUSUM on the standardised loss residual (module notes). :meth:`update` takes
    one sample or arrays (processed in order) and returns the :class:`HealthSeries` of them."""

    def __init__(self, params: HealthParams | None = None):
        self.params = params or HealthParams()
        self.s_high = 0.0
        self.s_low = 0.0
        self.level = OK
        self.since_s: float | None = None
        self.ewma_residual = 0.0
        self.ewma_model = 0.0
        self._weight = 0.0  #: EWMA normalisation (bias correction at the start)
        self._last_t: float | None = None
        self.relative_residual = math.nan
        self.last_residual = math.nan

    def update(self, time_s, w_in, t_in, w_out, t_out, p_model) -> HealthSeries:
        a = [np.atleast_1d(np.asarray(x, dtype=float)) for x in
             (time_s, w_in, t_in, w_out, t_out, p_model)]
        t, w_in, t_in, w_out, t_out, pm = np.broadcast_arrays(*a)
        p = self.params
        meas = w_in * t_in - w_out * t_out
        res = meas - pm
        sig = residual_sigma(p, w_in, t_in, w_out, t_out, pm)
        slow = (np.abs(w_in) < p.min_speed) | (np.abs(w_out) < p.min_speed)
        res = np.where(slow, np.nan, res)
        # Only the usable samples change the state; one that is not reports the state of the
        # last usable one. The two recursions (CUSUM, EWMA) run over the usable samples on
        # Python floats — the same IEEE operations in the same order as one sample at a time
        # (math.exp, Python max), so a series gives the bits the node computes sample by
        # sample; everything without a recursion (z, dt, the level and its start) is numpy.
        use = np.isfinite(res) & np.isfinite(sig) & (sig > 0)
        idx = np.flatnonzero(use)
        m = idx.size
        tu = t[idx]
        # the state before this call: what samples before the first usable one report
        start = (self.relative_residual, self.s_high, self.s_low,
                 math.nan if self.since_s is None else self.since_s, self.level)
        if m:
            prev = np.empty(m)
            prev[1:] = tu[:-1]
            prev[0] = tu[0] if self._last_t is None else self._last_t
            neg_dt = -np.maximum(tu - prev, 0.0)
            k = p.allowance
            hi, lo, er, em = [], [], [], []
            s_high, s_low = self.s_high, self.s_low
            ewma_r, ewma_m, weight = self.ewma_residual, self.ewma_model, self._weight
            for z, d, r, a_pm in zip((res[idx] / sig[idx]).tolist(),
                                  map(math.exp, (neg_dt / p.smoothing_time_s).tolist()),
                                  res[idx].tolist(), np.abs(pm[idx]).tolist()):
                s_high = s_high + z - k      # max(0, .) of the notes, as Python's max(0.0, .)
                s_high = s_high if s_high > 0.0 else 0.0
                s_low = s_low - z - k
                s_low = s_low if s_low > 0.0 else 0.0
                if weight:
                    ewma_r = d * ewma_r + (1 - d) * r
                    ewma_m = d * ewma_m + (1 - d) * a_pm
                else:
                    ewma_r, ewma_m, weight = r, a_pm, 1.0
                hi.append(s_high)
                lo.append(s_low)
                er.append(ewma_r)
                em.append(ewma_m)
            hi_a, lo_a, em_a = np.array(hi), np.array(lo), np.array(em)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel_a = np.where(em_a > 0, np.array(er) / em_a, np.nan)
            s = np.maximum(hi_a, lo_a)
            lev_a = np.where(s >= p.error_threshold, ERROR,
                             np.where(s >= p.warn_threshold, WARN, OK)).astype(np.uint8)
            before = np.empty(m, np.uint8)
            before[0], before[1:] = self.level, lev_a[:-1]
            change = lev_a != before
            if self.since_s is None:
                change[0] = True
            last_change = np.maximum.accumulate(np.where(change, np.arange(m), -1))
            since_a = np.where(last_change >= 0, tu[np.maximum(last_change, 0)], start[3])
            self.s_high, self.s_low = s_high, s_low
            self.ewma_residual, self.ewma_model, self._weight = ewma_r, ewma_m, weight
            self._last_t = float(tu[-1])
            self.relative_residual = float(rel_a[-1])
            self.last_residual = float(res[idx[-1]])
            self.level = int(lev_a[-1])
            self.since_s = float(since_a[-1]) if last_change[-1] >= 0 else self.since_s
        else:
            hi_a = lo_a = rel_a = since_a = np.empty(0)
            lev_a = np.empty(0, np.uint8)
        row = np.cumsum(use)   # 0: the start state, j: the state after the j-th usable sample

        def held(before, after, dtype=float):
            return np.concatenate([np.array([before], dtype=dtype), after.astype(dtype)])[row]

        out = {"rel": held(start[0], rel_a), "hi": held(start[1], hi_a),
               "lo": held(start[2], lo_a), "since": held(start[3], since_a)}
        level = held(start[4], lev_a, np.uint8)
        return HealthSeries(meas, res, sig, out["rel"], out["hi"], out["lo"], level,
                            out["since"])


def detect(time_s, w_in, t_in, w_out, t_out, p_model,
           params: HealthParams | None = None) -> HealthSeries:
    """Run a fresh :class:`HealthDetector` over a whole series."""
    return HealthDetector(params).update(time_s, w_in, t_in, w_out, t_out, p_model)
