"""``gearloss analyze --evaluator table|exact`` and its bulk output path (issue 9).

* table vs exact on a bundled bag: per-sample total loss within the issue's bounds, cycle
  energy per component within 0.5 %, the evaluator recorded in the bag, the CSV and summary;
* the /losses bag read back with rosbags, field by field, against an independent source: the
  exact run against ``loss_fields`` of a direct ``TransmissionModel.solve`` of each message's
  inputs (another result type, another mapping), the table run against the table evaluator's
  arrays; and the bulk CDR bytes against rosbags' own serializer;
* the columnar bag reader against the message-by-message rosbags reader, the numpy CSV writer
  against C's ``%.9g`` and the csv module;
* ``--timings``; an overridden roughness makes the exact solver answer;
* regressions: a gallery transmission with named range gears (ford_aod, "M1") crashed the
  analyzer; the per-kind mesh losses of a compound (Ravigneaux) stage missed its meshes.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gearloss_core import cli
from gearloss_core.chain import TransmissionModel
from gearloss_ros import analyze as an
from gearloss_ros import bagio, csv_columns
from gearloss_ros.loss_message import loss_fields
from ros_helpers import assert_fields_equal
from test_analyze_validity import EPOCH, MS, make_bag, regular

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
WINDOW = dict(start_s=0.0, duration_s=40.0)   # highway: on-ramp, shifts 1..8, coasting


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _f(x):
    return float(x) if x != "" else math.nan


def _messages(bag_dir):
    from rosbags.highlevel import AnyReader

    ts = bagio.typestore()
    with AnyReader([Path(bag_dir)], default_typestore=ts) as r:
        return [(t, raw, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]


def _plain(m):
    if dataclasses.is_dataclass(m):
        return {f.name: _plain(getattr(m, f.name)) for f in dataclasses.fields(m)}
    if isinstance(m, (list, tuple)):
        return [_plain(x) for x in m]
    if isinstance(m, np.ndarray):
        return [float(x) for x in m]
    return m


@pytest.fixture(scope="module")
def runs(tmp_path_factory, table_model):
    """The highway window analysed with the table (the session's build) and the exact solver."""
    tmp = tmp_path_factory.mktemp("ev")
    exact = TransmissionModel(None, "ehl")
    out = {}
    for name, model in (("table", table_model), ("exact", exact)):
        sm = an.analyze(BAGS / "highway", tmp / name, model=model, plot=False, write_csv=True,
                        **WINDOW)
        out[name] = (tmp / name, sm)
    return out


def test_evaluator_recorded_in_bag_csv_and_summary(runs):
    for name, (d, sm) in runs.items():
        rows = _csv(d / "losses.csv")
        msgs = _messages(d / "losses")
        assert len(rows) == len(msgs) == sm["samples"]
        assert sm["evaluator"] == name
        counts = {e: sum(r["evaluator"] == e for r in rows) for e in ("table", "exact")}
        assert counts == sm["evaluator_counts"]
        assert sum(counts.values()) == sm["valid_samples"] > 1000
        for r, (_, _, m) in zip(rows, msgs):
            assert m.evaluator == r["evaluator"]
            assert (r["evaluator"] != "") == (r["valid"] == "1") == m.valid
        if name == "exact":
            assert counts["table"] == 0
        else:  # the window lies inside the table's domain
            assert counts["table"] >= 0.95 * sm["valid_samples"]
        meta = (d / "losses" / "metadata.yaml").read_text()
        assert f"gearloss.evaluator: {name}" in meta


def test_table_vs_exact_per_sample_and_cycle_energies(runs):
    """The issue's bounds: |T| >= 5 N·m max 1.5 % of the total loss, below max 8 % or 2 W;
    cycle energies per component within 0.5 %."""
    (dt_, st), (de, se) = runs["table"], runs["exact"]
    rt = {r["stamp_ns"]: r for r in _csv(dt_ / "losses.csv")}
    re_ = {r["stamp_ns"]: r for r in _csv(de / "losses.csv")}
    assert rt.keys() == re_.keys()
    both = [k for k in rt if rt[k]["valid"] == re_[k]["valid"] == "1"]
    assert len(both) > 1000
    torque = np.array([float(re_[k]["input_torque_nm"]) for k in both])
    lt = np.array([float(rt[k]["total_loss"]) for k in both])
    le = np.array([float(re_[k]["total_loss"]) for k in both])
    err = np.abs(lt - le)
    big = np.abs(torque) >= 5.0
    assert big.sum() > 500 and (~big).sum() > 10   # both regimes are exercised
    zero = le == 0.0   # at standstill no power flows: exactly zero in both
    assert np.all(lt[zero] == 0.0)
    assert np.max(err[big & ~zero] / le[big & ~zero]) <= 0.015
    assert np.all(err[~big] <= np.maximum(0.08 * np.abs(le[~big]), 2.0))
    # cycle energies, component by component, against the exact run
    def comps(sm):
        out = {"loss": sm["energy_loss_j"], "mesh": sm["energy_mesh_j"],
               "bearings": sm["energy_bearings_j"], "in": sm["energy_in_j"],
               "out": sm["energy_out_j"], "load_independent": sm["energy_load_independent_j"]}
        for s, d in sm["energy_per_stage_j"].items():
            out.update({f"{s}.{k}": v for k, v in d.items()})
        for k, d in sm["energy_per_mesh_kind_j"].items():
            out.update({f"{k}.{p}": v for p, v in d.items()})
        out.update({f"drag.{k}": v for k, v in sm["energy_drag_per_element_j"].items()})
        return out

    ct, ce = comps(st), comps(se)
    assert ct.keys() == ce.keys()
    total = ce["loss"]
    for k in ce:
        # a component is compared with itself; one below 0.1 % of the total loss (e.g. an
        # unloaded stage, exactly 0 in both) is compared with 0.5 % of its 0.1 % share
        scale = max(abs(ce[k]), 1e-3 * total)
        assert abs(ct[k] - ce[k]) <= 0.005 * scale, (k, ct[k], ce[k])
    for sm in (st, se):  # the energy balance holds in both runs
        assert abs(sm["energy_in_j"] - sm["energy_out_j"] - sm["energy_loss_j"]) \
            <= 1e-9 * sm["energy_in_j"]


def test_exact_bag_fields_equal_a_direct_solve(runs):
    """Every field of every 7th valid message of the exact run against ``loss_fields`` of a
    single-point solve of its inputs (PowerFlowResult path, not the evaluators' arrays)."""
    d, _ = runs["exact"]
    model = TransmissionModel(None, "ehl")
    checked = 0
    for _, _, m in _messages(d / "losses")[::7]:
        if not m.valid:
            assert m.evaluator == "" and math.isnan(m.total_loss)
            continue
        res = model.solve(int(m.gear), m.input_speed, m.input_torque,
                          oil_temperature_c=m.oil_temperature)
        want = loss_fields(res, 0)
        got = _plain(m)
        assert_fields_equal(got, want, abs_tol=1e-9)
        assert got["evaluator"] == "exact"
        checked += 1
    assert checked > 100


def test_table_bag_fields_equal_the_evaluator_arrays(runs, table_model):
    """The table run's messages against the table evaluator's own arrays for the same inputs
    (evaluated here, outside the analyzer), mapped by hand: totals, per-stage and per-kind
    sums of the component columns, output torque, open-element drag."""
    d, _ = runs["table"]
    msgs = [m for _, _, m in _messages(d / "losses") if m.valid]
    g = np.array([m.gear for m in msgs])
    w = np.array([m.input_speed for m in msgs])
    t = np.array([m.input_torque for m in msgs])
    c = np.array([m.oil_temperature for m in msgs])
    res = table_model.evaluate(g, w, t, c)
    lay = res.layout
    for i, m in enumerate(msgs):
        assert m.evaluator == res.evaluator[i]
        comps = dict(zip(lay.components, res.components[i]))
        assert m.total_loss == pytest.approx(sum(comps.values()), rel=1e-12, abs=1e-12)
        assert m.output_torque == pytest.approx(res.output_torque[i], rel=1e-12, abs=1e-12)
        assert m.input_power - m.output_power == pytest.approx(m.total_loss, rel=1e-9,
                                                               abs=1e-9)
        for st in m.stages:
            mine = {k: v for k, v in comps.items() if k.split(".")[0] == st.name}
            assert st.total_w == pytest.approx(sum(mine.values()), rel=1e-12, abs=1e-12)
            sp = sum(v for k, v in mine.items() if k.split(".")[1].split(":")[0] in
                     ("sun_planet", "planet_planet") and k.endswith(".sliding"))
            assert st.sun_planet.sliding_w == pytest.approx(sp, rel=1e-12, abs=1e-12)
            assert st.planet_bearings.total_w == comps[f"{st.name}.bearings"]
        for e, loss in zip(m.open_elements, m.open_element_loss):
            assert loss == comps[f"spin.elements.{e}"]


def test_bulk_cdr_bytes_equal_rosbags_serializer(runs):
    ts = bagio.typestore()
    for name, (d, _) in runs.items():
        layouts = set()
        for _, raw, m in _messages(d / "losses"):
            assert bytes(ts.serialize_cdr(m, bagio.LOSS_TYPE)) == bytes(raw)
            layouts.add((m.valid, m.status, m.evaluator, tuple(m.open_elements)))
        assert len(layouts) >= 4, layouts   # several groups: invalid, valid, open elements


def test_columnar_reader_equals_rosbags_reader():
    for bag, kw in (("urban", {}), ("highway", dict(start_s=20.0, duration_s=2.5)),
                    ("wltc3b_xhigh_excerpt", {"output_joint": "absent"})):
        a = bagio.read_inputs(BAGS / bag, columnar=True, **kw)
        b = bagio.read_inputs(BAGS / bag, columnar=False, **kw)
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), f.name
            else:
                assert x == y, f.name


def test_csv_writer_matches_printf_and_csv_module(tmp_path):
    rng = np.random.default_rng(9)
    x = np.concatenate([rng.normal(size=20000) * 10.0 ** rng.integers(-12, 14, 20000),
                        [0.0, -0.0, 1.0, 1e9, 999999999.5, 9.9999999995e-5, 1e-4, 0.1, np.inf,
                         -np.inf, np.nan, 1e300, -5e-320, 1e8, 5e-324, 1.7e308]])
    n = x.size
    stamps = rng.integers(-10**18, 10**18, n)
    secs = rng.uniform(0, 2000, n)
    text = rng.choice(np.array(["ok", "stale gear (age 0.6 s > 0.5 s)", 'a "quote", comma', ""],
                               dtype=object), n)
    p = tmp_path / "x.csv"
    csv_columns.write_csv(p, [("x", "g9", x), ("stamp", "int", stamps), ("t", "f6", secs),
                              ("text", "text", text)])
    buf = io.StringIO()
    wr = csv.writer(buf)
    wr.writerow(["x", "stamp", "t", "text"])
    for i in range(n):
        wr.writerow(["" if np.isnan(x[i]) else "%.9g" % x[i], int(stamps[i]),
                     "%.6f" % secs[i], text[i]])
    got = p.read_bytes().decode()
    want = buf.getvalue()
    bad = [(a, b) for a, b in zip(got.splitlines(), want.splitlines()) if a != b]
    # %.6f of a binary fraction can round a tie differently from round(x * 1e6): allow a
    # last-digit difference there only
    assert all(a.split(",")[:2] == b.split(",")[:2] for a, b in bad), bad[:3]
    assert len(bad) <= n * 1e-3, bad[:3]
    assert got.count("\r\n") == want.count("\r\n") == n + 1


def test_timings_printed_and_in_summary(tmp_path, capsys):
    out = tmp_path / "o"
    rc = cli.main(["analyze", str(BAGS / "highway"), "--out", str(out), "--start", "20",
                   "--duration", "2.5", "--no-plot", "--timings"])
    text = capsys.readouterr().out
    assert rc == 0
    line = next(ln for ln in text.splitlines() if ln.startswith("timings:"))
    sm = json.loads((out / "summary.json").read_text())
    t = sm["timings_s"]
    for k in an.TIMING_KEYS:
        assert k in t and t[k] >= 0.0, k
        assert k in line
    assert sm["timings_in_worker"] == []      # nothing for the output worker to do
    assert sum(v for k, v in t.items() if k != "total") <= t["total"] + 1e-9
    assert t["total"] <= sm["wall_time_s"] + 1e-9
    assert t["plot"] < 0.01 and t["csv"] < 0.01 and t["wait"] < 0.01   # --no-plot, no --csv


def test_roughness_option_makes_the_exact_solver_answer(tmp_path):
    """A configuration the table was not built for (overridden roughness: another cache key,
    not the standard configuration) is answered by the exact solver, labelled so."""
    out = tmp_path / "o"
    rc = cli.main(["analyze", str(BAGS / "highway"), "--out", str(out), "--start", "20",
                   "--duration", "1.0", "--no-plot", "--evaluator", "table",
                   "--roughness-um", "sun=0.3"])
    assert rc == 0
    sm = json.loads((out / "summary.json").read_text())
    assert sm["evaluator"] == "table" and sm["valid_samples"] > 10
    assert sm["evaluator_counts"] == {"exact": sm["valid_samples"], "table": 0}


# ------------------------------------------------------------------ regressions
def _gallery_bag(path, gears):
    """0.6 s per gear of ``gears`` at 200 rad/s, 100 N·m, 60 °C (make_bag's helper)."""
    shaft = regular(60 * len(gears), 10)
    gear = []
    for k, g in enumerate(gears):
        t0 = EPOCH - 50 * MS + k * 600 * MS
        gear += [(t, t, g, False) for t in range(t0, t0 + 600 * MS, 100 * MS)]
    return make_bag(path, shaft, gear=gear)


def test_named_range_gears_do_not_crash_the_analyzer(tmp_path):
    """ford_aod has a named range "M1" besides 1..4 and R: the pairing compared gear numbers
    with int('M1') and crashed. Its numbered gears get losses equal to a direct solve; a gear
    number it does not have is an unknown gear."""
    bag = _gallery_bag(tmp_path / "aod", [1, 2, 3, 4, 6])
    out = tmp_path / "o"
    rc = cli.main(["analyze", str(bag), "--out", str(out), "--transmission", "ford_aod",
                   "--evaluator", "exact", "--no-plot", "--csv"])
    assert rc == 0
    rows = _csv(out / "losses.csv")
    model = TransmissionModel("ford_aod", "ehl")
    seen = set()
    for r in rows:
        if r["gear"] == "6":
            assert r["valid"] == "0" and r["status_code"] == "7", r   # STATUS_UNKNOWN_GEAR
            assert "unknown gear 6" in r["status"]
            continue
        if r["valid"] != "1":
            continue
        seen.add(r["gear"])
        ref = model.solve(int(r["gear"]), float(r["input_speed_rad_s"]),
                          float(r["input_torque_nm"]),
                          oil_temperature_c=float(r["oil_temperature_c"]))
        assert float(r["total_loss"]) == pytest.approx(float(ref.total_loss[0]), rel=1e-8)
    assert seen == {"1", "2", "3", "4"}
    # the table evaluator's gear check too (a mixed list made np.isin match nothing)
    from gearloss_core.evaluation.evaluators import TableEvaluator

    got = TableEvaluator(model.exact, None).evaluate([2, 2], [200.0, 300.0], [100.0, 50.0], 60.0)
    assert got.valid.all() and set(got.evaluator) == {"exact"}


def test_compound_stage_mesh_kinds_are_summed(tmp_path):
    """zf6hp26's Ravigneaux stage RAV has two sun-planet meshes (keys ``sun_planet:a-b``) and a
    planet-planet mesh: the analyzer's per-kind columns took only the mesh keyed by the bare
    kind. Against a hand sum over the stage's meshes of a direct solve, by MeshResult.kind."""
    bag = _gallery_bag(tmp_path / "zf6", [2])
    out = tmp_path / "o"
    rc = cli.main(["analyze", str(bag), "--out", str(out), "--transmission", "zf6hp26",
                   "--evaluator", "exact", "--no-plot", "--csv"])
    assert rc == 0
    rows = [r for r in _csv(out / "losses.csv") if r["valid"] == "1"]
    assert len(rows) > 30
    model = TransmissionModel("zf6hp26", "ehl")
    r = rows[len(rows) // 2]
    res = model.solve(2, float(r["input_speed_rad_s"]), float(r["input_torque_nm"]),
                      oil_temperature_c=float(r["oil_temperature_c"]))
    rav = next(st for st in res.stages if st.name == "RAV")
    assert sum(m.kind == "sun_planet" for m in rav.meshes.values()) == 2
    for kind, kinds in (("sun_planet", ("sun_planet", "planet_planet")),
                        ("ring_planet", ("ring_planet",))):
        for part in ("sliding", "rolling"):
            hand = 0.0
            for m in rav.meshes.values():
                if m.kind in kinds:
                    hand += float(getattr(m, f"{part}_w")[0])
            assert hand > 0
            assert float(r[f"RAV_{kind}_{part}_w"]) == pytest.approx(hand, rel=1e-8), (kind, part)
    # the stage's parts add up to its total (they did not: the short sun-planet was missing)
    parts = sum(float(r[f"RAV_{k}_{p}_w"]) for k in an.MESH_KINDS for p in an.PARTS)
    assert parts + float(r["RAV_bearings_w"]) == pytest.approx(float(r["RAV_total_w"]),
                                                               rel=1e-8)


def _library_mcap(path, topics, rows, custom_meta: dict):
    """The reference: the same bag written message by message with the mcap library's Writer
    (as bagio.write_bag did before it assembled records in bulk)."""
    from mcap.writer import CompressionType, Writer

    ts = bagio.typestore()
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=1 << 20, compression=CompressionType.ZSTD, enable_crcs=True,
                   enable_data_crcs=True)
        w.start(profile="ros2", library="gearloss")
        schema, chan = {}, {}
        for t, (mt, md) in topics.items():
            if mt not in schema:
                schema[mt] = w.register_schema(mt, "ros2msg",
                                               ts.generate_msgdef(mt, ros_version=2)[0].encode())
            chan[t] = w.register_channel(t, "cdr", schema[mt], md)
        for seq, (t, log_time, data) in enumerate(rows):
            w.add_message(chan[t], log_time=log_time, data=data, publish_time=log_time,
                          sequence=seq)
        w.add_metadata("rosbag2", custom_meta)
        w.finish()


def test_bulk_mcap_writer_equals_the_mcap_library(tmp_path):
    from mcap.reader import make_reader

    rep = bagio.check_integrity(BAGS / "urban", collect=True)
    rows = list(rep.messages)
    topics = {t: (mt, [bagio.qos()]) for t, mt in bagio.INPUT_TOPICS.items()}
    bagio.write_bag(tmp_path / "bulk", topics, iter(rows), custom={"k": "v"})
    got = (tmp_path / "bulk" / "bulk.mcap").read_bytes()
    with open(tmp_path / "bulk" / "bulk.mcap", "rb") as fh:   # the metadata record as written
        meta = next(m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2")
        fh.seek(0)
        channels = make_reader(fh).get_summary().channels
    ref_topics = {c.topic: (bagio.INPUT_TOPICS[c.topic], dict(c.metadata))
                  for c in sorted(channels.values(), key=lambda c: c.id)}
    _library_mcap(tmp_path / "ref.mcap", ref_topics, rows, dict(meta.metadata))
    want = (tmp_path / "ref.mcap").read_bytes()
    assert len(got) == len(want) and got == want


def test_columnar_decode_splits_layouts_and_equals_rosbags():
    """Messages of equal length but other names, other array lengths, empty arrays: each
    decoded column equals rosbags' message-by-message decoding."""
    from gearloss_ros import cdr_columns

    ts = bagio.typestore()
    T = ts.types
    cases = [(["a"], 1), (["b"], 1), (["a"], 1), (["xy", "z"], 2), ([], 0), (["ab"], 1)]
    msgs = [T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=i, nanosec=7 * i), frame_id="f"), name=names, position=np.zeros(0),
        velocity=np.arange(n, dtype=float) + i, effort=-np.arange(n, dtype=float))
        for i, (names, n) in enumerate(cases)]
    datas = [bytes(ts.serialize_cdr(m, "sensor_msgs/msg/JointState")) for m in msgs]
    seen = []
    for idx, col in cdr_columns.decode(ts, "sensor_msgs/msg/JointState", datas):
        for r, i in enumerate(idx):
            ref = ts.deserialize_cdr(datas[i], "sensor_msgs/msg/JointState")
            assert col["name"] == list(ref.name)
            assert col["header"]["stamp"]["sec"][r] == ref.header.stamp.sec
            assert col["header"]["stamp"]["nanosec"][r] == ref.header.stamp.nanosec
            assert col["velocity"][r].tolist() == ref.velocity.tolist()
            assert col["effort"][r].tolist() == ref.effort.tolist()
            assert col["position"].shape == (idx.size, 0)
            seen.append(int(i))
    assert sorted(seen) == list(range(len(cases)))
