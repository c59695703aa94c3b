"""The validity contract: operating limits, sample checks, status codes and the efficiency rule.

One module decides whether an operating point can be given a loss, so that the library, the CLI,
the offline analyzer and the live node give the same sample the same verdict (status code and
reason text, word for word).

Contract
--------
* **Limits** (:class:`OperatingLimits`): input speed in ``[min_input_speed, max_input_speed]``
  (rad/s), input torque magnitude ≤ ``max_input_torque`` (N·m, drive and coast), oil temperature
  in ``[min_oil_temperature_c, max_oil_temperature_c]`` (°C). Speed and torque limits come from
  the ``[limits]`` table of the transmission file, the temperature domain from the lubricant model
  (:attr:`gearloss_core.gearbox.lubricant.Lubricant.min_temperature_c` / ``max_temperature_c``, where its
  viscosity fit is valid); see :meth:`OperatingLimits.for_transmission`.
* **Scalar calls** with bad input raise :class:`OperatingPointError` (a ``ValueError``) whose
  message names the quantity, the value and the limit. **Array calls** never raise for bad
  elements: those get NaN results, ``valid`` False, a :class:`Status` code and a reason; the valid
  elements are computed as if alone.
* **Order of checks** (the first failing check decides; the node's order): speed or torque not
  finite, speed range, torque range, gear missing/stale/ahead (if gear ages are given), neutral,
  shift in progress, unknown gear, oil temperature missing/stale/ahead (if ages are given; the
  default temperature replaces it when one is configured), oil temperature not finite,
  oil temperature range.
* **Efficiency** (:func:`efficiency`): ``P_out/P_in`` in drive (``P_in > 0``), ``P_in/P_out`` in
  coast (``P_in < 0``: the output drives the input, e.g. engine braking; with the sign convention
  of :class:`~gearloss_core.evaluation.powerflow.PowerFlowResult` both powers are then negative and the ratio
  is again "power delivered / power supplied"). It is NaN — the sample stays valid, efficiency
  is simply undefined — when ``|P_in| < min_power_for_efficiency`` or when the loss exceeds the
  power entering the transmission (the two ends have opposite power signs: both feed power in).
  Never a number like −3e10 %.

Status codes equal ``gearloss_msgs/GearTrainLoss.STATUS_*`` (msg_defs); no code was added by this
module (an undefined efficiency is a valid sample with status OK, not a new code).

Timeouts (:class:`Timeouts`) are the staleness limits of the gear and oil-temperature streams,
shared by the node's parameter defaults and the analyzer's options.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Iterable, Sequence

import numpy as np

from ..units import KELVIN, RPM


class OperatingPointError(ValueError):
    """An operating point outside the validity contract (scalar calls only).

    Attributes ``quantity``, ``value``, ``limit`` (text, e.g. ``"[0, 785.4] rad/s"``) and ``status``
    (a :class:`Status`) describe the first check that failed.
    """

    def __init__(self, message: str, *, quantity: str = "", value=None, limit: str = "",
                 status: "Status | int | None" = None):
        super().__init__(message)
        self.quantity = quantity
        self.value = value
        self.limit = limit
        self.status = Status(status) if status is not None else Status.INVALID_INPUT


class Status(enum.IntEnum):
    """Status code of one sample; values equal ``GearTrainLoss.STATUS_*``."""

    OK = 0
    OK_DEFAULT_OIL_TEMPERATURE = 1
    NEUTRAL = 2
    SHIFT_IN_PROGRESS = 3
    NO_GEAR = 4
    NO_OIL_TEMPERATURE = 5
    INVALID_INPUT = 6
    UNKNOWN_GEAR = 7
    NOT_CONVERGED = 8
    ERROR = 9


# ------------------------------------------------------------------------------------------------
# Status texts (the same reasons, word for word, in the node, the analyzer, the CLI and library)
# ------------------------------------------------------------------------------------------------
OK_TEXT = "ok"
NEUTRAL = "neutral/park"
SHIFTING = "shift in progress"
SPEED_TORQUE_NOT_FINITE = "input speed or torque not finite"
OIL_TEMPERATURE_NOT_FINITE = "oil temperature not finite"
NOT_CONVERGED = "solver did not converge"  # the node appends the solver's message
EXCLUDED = "excluded by the caller"


def fmt(x: float) -> str:
    """A number as the status texts print it (6 significant digits)."""
    return f"{x:.6g}"


def not_received(topic: str) -> str:
    return f"no {topic} received"


def joint_missing(joint: str) -> str:
    return f"joint '{joint}' not in input_shaft"


def joint_without_data(joint: str) -> str:
    return f"joint '{joint}' has no velocity or effort"


def unknown_gear(gear: int, known) -> str:
    return f"unknown gear {gear} (known: {sorted(known)})"


def stale(what: str, age_s: float, timeout_s: float) -> str:
    return f"stale {what} (age {age_s:.3g} s > {timeout_s:g} s)"


def ahead(what: str, lead_s: float) -> str:
    return f"{what} stamp {lead_s:.3g} s ahead of the node clock (use_sim_time without /clock?)"


def freshness(what: str, age_s: float | None, timeout_s: float) -> str:
    """'' if a message of age ``age_s`` (clock minus its stamp, s) is fresh, else why not.
    ``None`` or NaN: never received."""
    if age_s is None or math.isnan(age_s):
        return not_received(what)
    if age_s > timeout_s:
        return stale(what, age_s, timeout_s)
    if age_s < -timeout_s:
        return ahead(what, -age_s)
    return ""


def default_oil_temperature_note(temperature_c: float, why: str) -> str:
    return f"ok: default oil temperature {temperature_c:g} degC ({why})"


def _kelvin_hint(value: float) -> str:
    # 233..473 K are -40..200 °C: a value there above the °C domain was most likely given in K.
    if 233.0 <= value <= 473.0:
        return f" (a Kelvin value? {value:g} K = {value - KELVIN:.6g} degC)"
    return ""


def speed_out_of_range(speed: float, lo: float, hi: float) -> str:
    with np.errstate(over="ignore"):
        rpm = np.float64(speed) / RPM
    return (f"input speed {fmt(speed)} rad/s ({fmt(rpm)} rpm) outside "
            f"[{lo:g}, {hi:g}] rad/s ([{lo / RPM:.6g}, {hi / RPM:.6g}] rpm)")


def torque_out_of_range(torque: float, limit: float) -> str:
    return f"input torque {fmt(torque)} N*m outside [{-limit:g}, {limit:g}] N*m"


def oil_temperature_out_of_range(t: float, lo: float, hi: float) -> str:
    return (f"oil temperature {fmt(t)} degC outside the lubricant's valid domain "
            f"[{lo:g}, {hi:g}] degC" + (_kelvin_hint(t) if t > hi else ""))


# ------------------------------------------------------------------------------------------------
# Limits and timeouts
# ------------------------------------------------------------------------------------------------

#: Default input speed limit, rad/s: 7500 rpm. An assumption (no rating was found): above the
#: red line of the petrol engines such transmissions are paired with. Files override it.
DEFAULT_MAX_INPUT_SPEED = 7500.0 * RPM
#: Default input torque magnitude limit, N·m (the bundled 8HP70's rating, see its file).
DEFAULT_MAX_INPUT_TORQUE = 700.0
#: Below this input power magnitude the efficiency is undefined (NaN), W. An assumption: 1 W is
#: far below any operating point of interest and far above the rounding noise of P_out/P_in.
DEFAULT_MIN_POWER_FOR_EFFICIENCY = 1.0


@dataclass(frozen=True)
class OperatingLimits:
    """Where the model gives a loss.

    Parameters
    ----------
    max_input_speed : float, default 785.4 (7500 rpm)
        Highest valid input speed, rad/s.
    max_input_torque : float, default 700
        Highest valid input torque magnitude (drive and coast), N·m.
    min_oil_temperature_c, max_oil_temperature_c : float, default -40, 150
        Valid oil temperature domain, °C (the paper ATF's Walther fit, see
        :class:`~gearloss_core.gearbox.lubricant.Lubricant`).
    min_power_for_efficiency : float, default 1.0
        Efficiency is NaN when ``|P_in|`` is below this, W.
    min_input_speed : float, default 0
        Lowest valid input speed, rad/s: the input (turbine) shaft turns one way; reverse is a
        gear, a negative reading a sign or sensor problem.
    """

    max_input_speed: float = DEFAULT_MAX_INPUT_SPEED
    max_input_torque: float = DEFAULT_MAX_INPUT_TORQUE
    min_oil_temperature_c: float = -40.0
    max_oil_temperature_c: float = 150.0
    min_power_for_efficiency: float = DEFAULT_MIN_POWER_FOR_EFFICIENCY
    min_input_speed: float = 0.0

    def __post_init__(self):
        for name in ("max_input_speed", "max_input_torque", "min_oil_temperature_c",
                     "max_oil_temperature_c", "min_power_for_efficiency", "min_input_speed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"OperatingLimits.{name} must be a finite number, got {v!r}")
        if not self.max_input_speed > 0 or not self.max_input_torque > 0:
            raise ValueError("OperatingLimits: max_input_speed and max_input_torque must be > 0")
        if not self.min_input_speed < self.max_input_speed:
            raise ValueError(f"OperatingLimits: min_input_speed ({self.min_input_speed}) must be "
                             f"below max_input_speed ({self.max_input_speed})")
        if not self.min_oil_temperature_c < self.max_oil_temperature_c:
            raise ValueError(f"OperatingLimits: min_oil_temperature_c "
                             f"({self.min_oil_temperature_c}) must be below max_oil_temperature_c "
                             f"({self.max_oil_temperature_c})")
        if self.min_power_for_efficiency < 0:
            raise ValueError("OperatingLimits: min_power_for_efficiency must be >= 0")

    @classmethod
    def for_transmission(cls, transmission, lubricant=None, **overrides) -> "OperatingLimits":
        """Limits of a transmission (its ``[limits]`` table) with a lubricant's temperature domain.

        Parameters
        ----------
        transmission : Transmission
            Supplies ``max_input_speed`` and ``max_input_torque`` (attribute ``limits``).
        lubricant : Lubricant, optional
            Supplies the temperature domain; default the paper ATF.
        **overrides
            Fields to replace (e.g. ``min_power_for_efficiency``).
        """
        from .lubricant import PAPER_ATF

        lub = lubricant if lubricant is not None else PAPER_ATF
        kw = dict(min_oil_temperature_c=lub.min_temperature_c,
                  max_oil_temperature_c=lub.max_temperature_c)
        tl = getattr(transmission, "limits", None)
        if tl is not None:
            kw.update(max_input_speed=tl.max_input_speed, max_input_torque=tl.max_input_torque)
        kw.update(overrides)
        return cls(**kw)

    # ------------------------------------------------------------------ scalar reasons
    def oil_temperature_reason(self, t: float) -> str:
        if not math.isfinite(t):
            return OIL_TEMPERATURE_NOT_FINITE
        if not self.min_oil_temperature_c <= t <= self.max_oil_temperature_c:
            return oil_temperature_out_of_range(t, self.min_oil_temperature_c,
                                                self.max_oil_temperature_c)
        return ""


@dataclass(frozen=True)
class Timeouts:
    """Staleness limits of the slow streams, s: a gear or oil-temperature message older than this
    (clock minus its stamp) is stale, one stamped more than this ahead is refused. The defaults
    are the live node's parameter defaults; the analyzer uses the same."""

    gear_timeout_s: float = 0.5
    oil_temperature_timeout_s: float = 5.0

    def __post_init__(self):
        for name in ("gear_timeout_s", "oil_temperature_timeout_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"Timeouts.{name} must be a positive number of seconds, "
                                 f"got {v!r}")


# ------------------------------------------------------------------------------------------------
# Sample checks
# ------------------------------------------------------------------------------------------------

@dataclass
class SampleVerdict:
    """Verdict over n samples: ``valid`` (bool), ``status`` (uint8 :class:`Status` codes),
    ``reason`` (str, "ok" when valid; a default-temperature note for OK_DEFAULT_OIL_TEMPERATURE)
    and ``oil_temperature_c`` (the temperature to compute with: the measurement, or the default)."""

    valid: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    oil_temperature_c: np.ndarray

    def __len__(self) -> int:
        return self.valid.size

    def counts(self) -> dict[str, int]:
        """Number of samples per status name."""
        codes, n = np.unique(self.status, return_counts=True)
        return {Status(int(c)).name: int(k) for c, k in zip(codes, n)}


def _as1d(x, n: int, dtype) -> np.ndarray:
    a = np.asarray(x, dtype=dtype).ravel()
    if a.size == 1 and n != 1:
        a = np.full(n, a[0], dtype=dtype)
    if a.size != n:
        raise ValueError(f"sample arrays differ in length ({a.size} vs {n})")
    return a


def is_one_of(values: np.ndarray, choices: Sequence[int]) -> np.ndarray:
    """``np.isin(values, choices)``; for a short series by direct comparison (isin's set
    machinery costs more than a one-point check), for a few values in Python (a live node's
    batch of one)."""
    if values.size > 1024:
        return np.isin(values, choices)
    if values.size <= 8:
        return np.array([v in choices for v in values.tolist()], dtype=bool)
    return (values[:, None] == np.asarray(choices, dtype=values.dtype)).any(axis=1)


@lru_cache(maxsize=32)
def _numbered_gears(known_gears: tuple) -> tuple[int, ...]:
    """The gears an integer gear signal can select, sorted (named range gears such as "L" or
    "M1" cannot be), once per set of known gears (a live node passes the same one per sample)."""
    return tuple(sorted(int(k) for k in known_gears if not isinstance(k, str)))


def check_samples(limits: OperatingLimits, gears, speeds, torques, oil_temps_c,
                  known_gears: Iterable[int | str], shifting=None, *, gear_age_s=None,
                  oil_temperature_age_s=None, timeouts: Timeouts | None = None,
                  default_oil_temperature_c: float | None = None) -> SampleVerdict:
    """Verdict of each sample (vectorised; the same sample gets the same verdict everywhere).

    Parameters
    ----------
    limits : OperatingLimits
    gears : array_like of int
        Gear per sample (0 = neutral/park, negative = reverse).
    speeds : array_like
        Input speed, rad/s.
    torques : array_like
        Input torque, N·m.
    oil_temps_c : array_like
        Oil temperature, °C (NaN: not finite).
    known_gears : iterable of int or str
        Gears of the transmission (``Transmission.gears``); its named gears (``"L"``, ``"M1"``)
        are not gears an integer gear signal selects and are ignored.
    shifting : array_like of bool, optional
        Shift in progress.
    gear_age_s, oil_temperature_age_s : array_like, optional
        Age of the gear / temperature message each sample uses (clock minus its stamp, s; NaN =
        never received). Given: staleness is judged with ``timeouts``.
    timeouts : Timeouts, optional
        Default :class:`Timeouts()`.
    default_oil_temperature_c : float, optional
        Given: samples whose temperature is missing or stale (not: not finite, out of range) are
        computed at this temperature with status OK_DEFAULT_OIL_TEMPERATURE.

    Returns
    -------
    SampleVerdict
    """
    g = np.asarray(gears).ravel()
    n = g.size
    g = _as1d(g, n, np.int64)
    w = _as1d(speeds, n, float)
    t = _as1d(torques, n, float)
    temp = _as1d(oil_temps_c, n, float).copy()
    shift = np.zeros(n, bool) if shifting is None else _as1d(shifting, n, bool)
    timeouts = timeouts or Timeouts()
    status = np.full(n, int(Status.OK), dtype=np.uint8)   # (np.full converts an enum slowly)
    reason = np.full(n, OK_TEXT, dtype=object)
    open_ = np.ones(n, dtype=bool)  # no check has failed yet

    def mark(passes, code, text):
        """The samples still open that fail a check (``passes`` False) get its status and
        reason. Most batches pass every check: one ``all()`` each, no mask arithmetic (the
        live node checks batches of one sample, where every numpy call counts)."""
        if passes.all():
            return
        m = open_ & ~passes
        if m.any():
            status[m] = code
            if callable(text):
                for i in np.flatnonzero(m):
                    reason[i] = text(i)
            else:
                reason[m] = text
            open_[m] = False

    # comparisons with NaN are False without a warning: a NaN fails every range check below
    # (and has its own "not finite" reason first)
    mark(np.isfinite(w) & np.isfinite(t), Status.INVALID_INPUT, SPEED_TORQUE_NOT_FINITE)
    mark((w >= limits.min_input_speed) & (w <= limits.max_input_speed), Status.INVALID_INPUT,
         lambda i: speed_out_of_range(float(w[i]), limits.min_input_speed,
                                      limits.max_input_speed))
    mark(np.abs(t) <= limits.max_input_torque, Status.INVALID_INPUT,
         lambda i: torque_out_of_range(float(t[i]), limits.max_input_torque))
    if gear_age_s is not None:
        ga = _as1d(gear_age_s, n, float)
        # NaN (never received) fails the comparison: stale
        mark(np.abs(ga) <= timeouts.gear_timeout_s, Status.NO_GEAR,
             lambda i: freshness("gear", float(ga[i]), timeouts.gear_timeout_s))
    mark(g != 0, Status.NEUTRAL, NEUTRAL)
    mark(~shift, Status.SHIFT_IN_PROGRESS, SHIFTING)
    # named range gears ("L", "M1") cannot be selected by an integer gear signal
    known = _numbered_gears(tuple(known_gears))
    mark(is_one_of(g, known), Status.UNKNOWN_GEAR, lambda i: unknown_gear(int(g[i]), known))
    if oil_temperature_age_s is not None:
        ta = _as1d(oil_temperature_age_s, n, float)
        fresh = np.abs(ta) <= timeouts.oil_temperature_timeout_s   # NaN: never received
        why = lambda i: freshness("oil_temperature", float(ta[i]),  # noqa: E731
                                  timeouts.oil_temperature_timeout_s)
        if default_oil_temperature_c is None:
            mark(fresh, Status.NO_OIL_TEMPERATURE, why)
        elif not fresh.all():
            m = open_ & ~fresh
            for i in np.flatnonzero(m):
                reason[i] = default_oil_temperature_note(default_oil_temperature_c, why(i))
            status[m] = Status.OK_DEFAULT_OIL_TEMPERATURE
            temp[m] = default_oil_temperature_c
    mark(np.isfinite(temp), Status.INVALID_INPUT, OIL_TEMPERATURE_NOT_FINITE)
    mark((temp >= limits.min_oil_temperature_c) & (temp <= limits.max_oil_temperature_c),
         Status.INVALID_INPUT,
         lambda i: oil_temperature_out_of_range(float(temp[i]), limits.min_oil_temperature_c,
                                                limits.max_oil_temperature_c))
    return SampleVerdict(valid=open_, status=status, reason=reason, oil_temperature_c=temp)


def check_point(limits: OperatingLimits, gear: int, speed: float, torque: float,
                oil_temp_c: float, known_gears: Iterable[int], shifting: bool = False) -> None:
    """Scalar :func:`check_samples`: return if the point is valid, else raise
    :class:`OperatingPointError` with the reason."""
    for name, x in (("input speed", speed), ("input torque", torque),
                    ("oil temperature", oil_temp_c)):
        try:
            float(x)
        except (TypeError, ValueError):
            raise OperatingPointError(f"{name} must be a number, got {x!r}",
                                      quantity=name, value=x) from None
    v = check_samples(limits, [gear], [speed], [torque], [oil_temp_c], known_gears, [shifting])
    if v.valid[0]:
        return
    raise point_error(limits, int(v.status[0]), str(v.reason[0]), gear, speed, torque,
                      oil_temp_c)


def point_error(limits: OperatingLimits, status: int, why: str, gear, speed, torque, temp,
                prefix: str = "") -> OperatingPointError:
    """The :class:`OperatingPointError` of a failed verdict (reason ``why``) of one point."""
    quantity, value, limit = _describe_failure(limits, why, gear, speed, torque, temp)
    return OperatingPointError(prefix + why, quantity=quantity, value=value, limit=limit,
                               status=status)


def _describe_failure(limits, why, gear, speed, torque, temp):
    if why.startswith("input speed or torque"):
        return "input speed/torque", (speed, torque), "finite"
    if why.startswith("input speed"):
        return "input speed", speed, f"[{limits.min_input_speed:g}, {limits.max_input_speed:g}] rad/s"
    if why.startswith("input torque"):
        return "input torque", torque, f"|T| <= {limits.max_input_torque:g} N*m"
    if why.startswith("oil temperature"):
        return "oil temperature", temp, (f"[{limits.min_oil_temperature_c:g}, "
                                         f"{limits.max_oil_temperature_c:g}] degC")
    return "gear", gear, "a gear of the transmission"


# ------------------------------------------------------------------------------------------------
# Efficiency
# ------------------------------------------------------------------------------------------------
EFFICIENCY_LOW_POWER = "input power below min_power_for_efficiency"
EFFICIENCY_LOSS_EXCEEDS_POWER = "loss exceeds the transmitted power"
EFFICIENCY_NOT_FINITE = "power not finite"


def efficiency(input_power, output_power, limits: OperatingLimits | float | None = None, *,
               with_reason: bool = False):
    """Efficiency of the transmission from its input and output powers.

    Parameters
    ----------
    input_power : array_like
        P_in = T_in ω_in, W (torque the outside applies to the input member).
    output_power : array_like
        P_out = T_out ω_out, W (power the output member delivers to the load).
    limits : OperatingLimits or float, optional
        ``min_power_for_efficiency`` (W), or limits carrying it; default 1 W.
    with_reason : bool
        Also return an array of reasons ('' where defined).

    Returns
    -------
    numpy.ndarray (and reasons)
        η = P_out/P_in in drive (P_in > 0), η = P_in/P_out in coast (P_in < 0; the output supplies
        the power). NaN when |P_in| < min_power_for_efficiency, when P_in and P_out have opposite
        signs or P_out is zero in coast (the loss exceeds the power transmitted), or when a power
        is not finite.

    Notes
    -----
    With P_in − P_out = P_loss ≥ 0 (energy balance), drive gives η = 1 − P_loss/P_in and coast
    η = 1 − P_loss/|P_out|, both in [0, 1]; η < 0 would mean the loss exceeds the power entering
    the transmission, where no efficiency is defined.
    """
    if limits is None:
        min_power = DEFAULT_MIN_POWER_FOR_EFFICIENCY
    elif isinstance(limits, OperatingLimits):
        min_power = limits.min_power_for_efficiency
    else:
        min_power = float(limits)
    pin = np.asarray(input_power, dtype=float)
    pout = np.asarray(output_power, dtype=float)
    if pin.shape != pout.shape:
        pin, pout = np.broadcast_arrays(pin, pout)
    eff = np.full(pin.shape, np.nan)
    # (comparisons with NaN are False, without a warning)
    finite = np.isfinite(pin) & np.isfinite(pout)
    magnitude = np.abs(pin)
    enough = finite & (magnitude >= min_power) & (magnitude > 0)
    drive = enough & (pin > 0) & (pout >= 0)
    coast = enough & (pin < 0) & (pout < 0)
    np.divide(pout, pin, out=eff, where=drive)
    np.divide(pin, pout, out=eff, where=coast)
    if not with_reason:
        return eff
    reason = np.full(pin.shape, "", dtype=object)
    reason[~finite] = EFFICIENCY_NOT_FINITE
    reason[finite & ~enough] = EFFICIENCY_LOW_POWER
    reason[enough & ~drive & ~coast] = EFFICIENCY_LOSS_EXCEEDS_POWER
    return eff, reason
