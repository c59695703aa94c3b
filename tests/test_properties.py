"""Property-based tests (hypothesis) of the validity contract.

* the library over random operating points, NaN/inf/extremes included: only the documented
  exception (OperatingPointError) for scalar calls, never an exception for array calls, the
  verdict of check_samples per point, energy balance and a defined-or-NaN efficiency on every
  valid point, and each valid point equal to the same point solved alone;
* the TOML loader over random mutations of the bundled file: it loads, or raises one
  TransmissionError that names the file and the problem.

Example counts are modest (CI has two cores); the seed is derandomised so runs are repeatable.
"""

import math
import re
from importlib import resources

import numpy as np
import pytest

from hypothesis import HealthCheck, given, settings  # the dev extra (`make setup` installs it)
from hypothesis import strategies as st

from gearloss_core.chain import TransmissionModel
from gearloss_core.gearbox.transmission import Transmission, TransmissionError, load_transmission
from gearloss_core.gearbox.validity import OperatingPointError, Status, check_samples

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])

MODEL = TransmissionModel()  # the default (ehl) model with the bundled file's limits
KNOWN = sorted(MODEL.transmission.gears)

extreme = st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e-9, -1e-9, 1e300, -1e300, math.inf,
                           -math.inf, math.nan, 5e-324, 1.7976931348623157e308])
speeds = st.one_of(st.floats(0.0, 800.0), st.floats(-1e4, 1e4), extreme)
torques = st.one_of(st.floats(-720.0, 720.0), st.floats(-1e5, 1e5), extreme)
temps = st.one_of(st.floats(-50.0, 160.0), st.floats(-1e3, 1e3), extreme)
gears = st.sampled_from(KNOWN + [0, 9, -3])


def _balance_ok(res, i):
    pin, pout, loss = res.input_power[i], res.output_power[i], res.total_loss[i]
    return abs(pin - pout - loss) <= 1e-7 * max(abs(pin), abs(pout), 1.0)


@settings(max_examples=40, **SETTINGS)
@given(gear=gears, points=st.lists(st.tuples(speeds, torques, temps), min_size=1, max_size=5))
def test_array_calls_never_raise_and_keep_valid_points_intact(gear, points):
    w, t, c = (np.array(v, dtype=float) for v in zip(*points))
    res = MODEL.solve(gear, w, t, oil_temperature_c=c)
    verdict = check_samples(MODEL.limits, np.full(w.size, gear), w, t, c, KNOWN)
    assert len(res) == w.size
    assert res.status.dtype == np.uint8
    for i in range(w.size):
        if not verdict.valid[i]:
            assert res.status[i] == verdict.status[i] and res.reason[i] == verdict.reason[i]
            assert math.isnan(res.total_loss[i]) and math.isnan(res.efficiency[i])
            continue
        assert res.status[i] in (Status.OK, Status.NOT_CONVERGED)
        assert res.total_loss[i] >= 0 and _balance_ok(res, i)
        eff = res.efficiency[i]
        assert math.isnan(eff) or 0.0 <= eff <= 1.0
        alone = MODEL.solve(gear, w[i], t[i], oil_temperature_c=c[i],
                            raise_on_nonconvergence=False)
        assert alone.total_loss[0] == pytest.approx(res.total_loss[i], rel=1e-9, abs=1e-9)


@settings(max_examples=40, **SETTINGS)
@given(gear=gears, w=speeds, t=torques, c=temps, by_output=st.booleans())
def test_scalar_calls_raise_only_the_documented_exception(gear, w, t, c, by_output):
    kw = dict(output_torque=t) if by_output else dict(input_torque=t)
    try:
        res = MODEL.solve(gear, w, oil_temperature_c=c, **kw)
    except OperatingPointError as exc:
        assert str(exc) and "\n" not in str(exc)
        assert exc.status != Status.OK
        return
    assert res.status[0] == Status.OK and _balance_ok(res, 0)
    eff = res.efficiency[0]
    assert math.isnan(eff) or 0.0 <= eff <= 1.0


# ------------------------------------------------------------------ TOML loader
BUNDLED = resources.files("gearloss_core").joinpath("data", "zf8hp70.toml").read_text()
LINES = BUNDLED.splitlines()
#: `key = value` inside tables and inline tables (value up to the next comma, brace or EOL)
FIELD = re.compile(r"(\b[A-Za-z_][A-Za-z0-9_]*\s*=\s*)([^,}\n#]+)")
FIELDS = list(FIELD.finditer(BUNDLED))

toml_values = st.one_of(
    st.integers(-10**20, 10**20).map(str), st.floats(allow_nan=True).map(
        lambda v: "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if math.isinf(v) else repr(v)),
    st.sampled_from(['"x"', "true", "false", "[]", "[1, 2]", '["s1"]', "{}", "{ teeth = 5 }",
                     "0", "-1", "1e400", '"R"', '"brake"', "[[1]]", "1979-05-27", "'", "["]),
)


@st.composite
def mutated_file(draw):
    text = BUNDLED
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["value", "drop_line", "dup_line", "bytes"]))
        if kind == "value":
            m = FIELDS[draw(st.integers(0, len(FIELDS) - 1))]
            text = text[:m.start(2)] + draw(toml_values) + " " + text[m.end(2):] \
                if len(text) == len(BUNDLED) else text
        elif kind in ("drop_line", "dup_line"):
            lines = text.splitlines()
            i = draw(st.integers(0, len(lines) - 1))
            lines = lines[:i] + lines[i + 1:] if kind == "drop_line" else \
                lines[:i] + [lines[i]] + lines[i:]
            text = "\n".join(lines) + "\n"
        else:
            i = draw(st.integers(0, len(text) - 1))
            text = text[:i] + draw(st.sampled_from(["=", "[", "]", "\"", "\x00", "{", "}"])) \
                + text[i:]
    return text


@settings(max_examples=60, **SETTINGS)
@given(text=mutated_file())
def test_loader_loads_or_names_the_problem(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("toml") / "mutant.toml"
    path.write_text(text, encoding="utf-8")
    try:
        trans = load_transmission(path)
    except TransmissionError as exc:
        msg = str(exc)
        assert msg.startswith(f"{path}: ") and len(msg) > len(str(path)) + 4
        assert "\n" not in msg.strip() or "not valid TOML" in msg
        return
    assert isinstance(trans, Transmission) and trans.gears
    assert trans.limits.max_input_torque > 0 and trans.limits.max_input_speed > 0
