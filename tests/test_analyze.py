"""``gearloss analyze``: outputs, energy bookkeeping, latest-value pairing, the /losses bag (rosbags and
mcap readers), and clear one-line errors for bad bags."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gearloss_core import cli
from gearloss_core.chain import TransmissionModel
from gearloss_ros import analyze as an
from gearloss_ros import bagio
from gearloss_ros.loss_message import loss_fields

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
EPOCH = 1_767_225_600 * 10**9
SLICE = ["--start", "20", "--duration", "2.5"]  # highway: gears 7/8, a shift, all flags


def run_cli(argv, capsys):
    rc = cli.main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def highway_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("an") / "out"
    rc = cli.main(["analyze", str(BAGS / "highway"), "--out", str(out), *SLICE, "--csv"])
    assert rc == 0
    return out


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _f(x):
    return float(x) if x != "" else float("nan")


def test_outputs_exist_and_summary_keys(highway_run):
    out = highway_run
    assert sorted(p.name for p in out.iterdir()) == [".gearloss-output.json", "cycle.png",
                                                     "losses", "losses.csv", "summary.json"]
    sm = json.loads((out / "summary.json").read_text())
    for k in ("duration_s", "samples", "valid_samples", "energy_in_j", "energy_out_j",
              "energy_loss_j", "energy_per_stage_j", "energy_per_mesh_kind_j",
              "energy_bearings_j", "time_per_gear_s", "wall_time_s", "loss_model", "bag"):
        assert k in sm, k
    assert sm["loss_model"] == cli.DEFAULT_LOSS_MODEL
    assert sm["bag"] == str(BAGS / "highway")  # as given, not resolved
    assert sm["samples"] == len(_csv(out / "losses.csv"))
    assert 0 < sm["valid_samples"] < sm["samples"]  # the slice has a shift and a start gap
    assert abs(sm["duration_s"] - 2.5) < 0.05
    assert abs(sum(sm["time_per_gear_s"].values()) - sm["duration_s"]) < 1e-9
    assert (out / "cycle.png").stat().st_size > 10_000


def test_csv_is_opt_in(tmp_path, capsys):
    """The default outputs: the bag, the summary and the plot; losses.csv only with --csv
    (--no-csv, the default, is accepted; both at once are refused)."""
    default = [".gearloss-output.json", "cycle.png", "losses", "summary.json"]
    for extra in ([], ["--no-csv"]):
        out = tmp_path / f"o{len(extra)}"
        rc, text, err = run_cli(["analyze", str(BAGS / "highway"), "--out", str(out), *SLICE,
                                 *extra], capsys)
        assert rc == 0, err
        assert sorted(p.name for p in out.iterdir()) == default
        assert "losses.csv" not in text.splitlines()[-1]
    with pytest.raises(SystemExit) as exc:
        cli.main(["analyze", str(BAGS / "highway"), "--out", str(tmp_path / "x"), "--csv",
                  "--no-csv"])
    assert exc.value.code == 2 and "not allowed with" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_energy_balance_and_components(highway_run):
    sm = json.loads((highway_run / "summary.json").read_text())
    e_in, e_out, e_loss = sm["energy_in_j"], sm["energy_out_j"], sm["energy_loss_j"]
    assert e_loss > 0
    assert abs((e_in - e_out) - e_loss) <= 1e-6 * e_loss
    stages = sm["energy_per_stage_j"]
    e_dep, e_ind = sm["energy_load_dependent_j"], sm["energy_load_independent_j"]
    assert sm["scope"] == "total" and e_ind > 0
    assert abs(e_dep + e_ind - e_loss) <= 1e-9 * e_loss
    assert abs(sm["energy_clutch_drag_j"] + sm["energy_bearing_no_load_j"] + sm["energy_seals_j"]
               - e_ind) <= 1e-9 * e_loss
    assert abs(sum(sm["energy_drag_per_element_j"].values()) - sm["energy_clutch_drag_j"]) \
        <= 1e-9 * e_loss
    assert abs(sum(s["total_j"] for s in stages.values()) - e_dep) <= 1e-9 * e_loss
    for s in stages.values():
        parts = s["bearings_j"] + sum(s[f"{k}_{p}_j"] for k in an.MESH_KINDS for p in an.PARTS)
        assert abs(parts - s["total_j"]) <= 1e-9 * e_loss + 1e-12
    kinds = sm["energy_per_mesh_kind_j"]
    mesh = sum(kinds[k][p] for k in an.MESH_KINDS for p in an.PARTS)
    assert abs(mesh - sm["energy_mesh_j"]) <= 1e-9 * e_loss
    assert abs(mesh + sm["energy_bearings_j"] - e_dep) <= 1e-9 * e_loss
    assert abs(sm["energy_sliding_j"] + sm["energy_rolling_j"] - mesh) <= 1e-9 * e_loss


def test_energy_counts_only_valid_samples_with_documented_rule(highway_run):
    rows = _csv(highway_run / "losses.csv")
    sm = json.loads((highway_run / "summary.json").read_text())
    stamps = np.array([int(r["stamp_ns"]) for r in rows])
    # the documented rule by hand: hold to the next stamp; longer than 5 median periods = a gap,
    # held one period; the last sample one period
    d = np.diff(stamps) / 1e9
    period = np.median(d[d > 0])
    dt = np.append(np.where(d > 5 * period, period, d), period)
    assert np.all(d > 0)
    np.testing.assert_allclose([float(r["hold_s"]) for r in rows], dt, rtol=1e-8)
    counted = np.array([r["counted"] == "1" for r in rows])
    valid = np.array([r["valid"] == "1" for r in rows])
    assert np.array_equal(counted, valid)  # every valid sample converged here
    for col, key in (("input_power", "energy_in_j"), ("output_power", "energy_out_j"),
                     ("total_loss", "energy_loss_j")):
        p = np.array([_f(r[col]) for r in rows])
        assert np.all(np.isnan(p[~valid])) and np.all(np.isfinite(p[valid]))
        # CSV values are printed with 9 significant digits
        assert np.sum(p[valid] * dt[valid]) == pytest.approx(sm[key], rel=1e-7)
    statuses = {r["status"] for r in rows if r["valid"] == "0"}
    assert statuses <= {"no gear received", "no oil_temperature received", "shift in progress",
                        "neutral/park"}
    assert "shift in progress" in statuses


def test_hold_intervals_cap_gaps():
    st = np.array([0, 10, 20, 30, 500, 510], dtype=np.int64) * 10**6
    dt, period, (n_gaps, lost, limit) = an.hold_intervals(st)
    assert period == pytest.approx(0.01)
    assert dt == pytest.approx([0.01] * 6)           # the 470 ms gap: held one period
    assert (n_gaps, lost, limit) == (1, pytest.approx(0.46), pytest.approx(an.MAX_GAP_PERIODS * 0.01))
    dt, _, (n_gaps, lost, _) = an.hold_intervals(st, max_gap_s=1.0)   # a stated limit
    assert n_gaps == 0 and dt == pytest.approx([0.01, 0.01, 0.01, 0.47, 0.01, 0.01])
    dt, _, _ = an.hold_intervals(st, integrable=np.array([1, 1, 0, 1, 1, 1], bool))
    # sample 1 holds until sample 3 (20 ms); the median of 10, 20, 470, 10 ms is 15 ms; the
    # 470 ms hold is a gap (> 75 ms): one period
    assert dt == pytest.approx([0.01, 0.02, 0.0, 0.015, 0.01, 0.015])


def _read_losses(path):
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([path], default_typestore=bagio.typestore()) as r:
        conns = [c for c in r.connections]
        assert [(c.topic, c.msgtype) for c in conns] == [(bagio.LOSS_TOPIC, bagio.LOSS_TYPE)]
        for c, t, raw in r.messages(connections=conns):
            out.append((t, r.deserialize(raw, c.msgtype)))
    return out


def test_losses_bag_rosbags_matches_csv_and_core(highway_run):
    rows = _csv(highway_run / "losses.csv")
    msgs = _read_losses(highway_run / "losses")
    assert len(msgs) == len(rows)
    model = TransmissionModel(None, cli.DEFAULT_LOSS_MODEL)
    checked = 0
    for (t, m), r in zip(msgs, rows):
        assert bagio.stamp_ns(m.header) == int(r["stamp_ns"]) == t
        assert m.valid == (r["valid"] == "1")
        assert m.status == r["status"]
        assert len(m.stages) == 4
        if not m.valid:
            assert np.isnan(m.total_loss)
            continue
        assert m.total_loss == pytest.approx(float(r["total_loss"]), rel=1e-8)
        assert m.stages[1].sun_planet.sliding_w == pytest.approx(
            _f(r["RS2_sun_planet_sliding_w"]), rel=1e-8, abs=1e-9)
        assert m.input_power - m.output_power == pytest.approx(m.total_loss, rel=1e-6)
        assert m.evaluator == r["evaluator"] in ("table", "exact")   # the default: table
        if checked < 3:  # the message equals a direct single-point core solve of its inputs
            res = model.solve(int(m.gear), m.input_speed, m.input_torque,
                              oil_temperature_c=m.oil_temperature)
            ref = loss_fields(res, 0)
            # the table reproduces the exact solver to its error bound (issue 9: 1.5 % of the
            # total loss), the exact evaluator to the solver's tolerance
            tol = 1e-6 if m.evaluator == "exact" else 0.015 * ref["total_loss"]
            # (a loss error dP moves the output torque by dP / output speed)
            for k, err in (("output_speed", 0.0), ("total_loss", tol),
                           ("output_torque", tol / abs(ref["output_speed"]))):
                assert getattr(m, k) == pytest.approx(ref[k], rel=1e-6,
                                                      abs=0 if m.evaluator == "exact" else err), k
            for st, rs in zip(m.stages, ref["stages"]):
                assert st.planet_bearings.total_w == pytest.approx(
                    rs["planet_bearings"]["total_w"], rel=1e-6, abs=max(1e-9, tol))
                assert st.ring_planet.rolling_w == pytest.approx(
                    rs["ring_planet"]["rolling_w"], rel=1e-6, abs=max(1e-9, tol))
            checked += 1
    assert checked == 3


def test_losses_bag_mcap_library(highway_run):
    from mcap.reader import make_reader

    files = list((highway_run / "losses").glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        chans = list(summary.channels.values())
        assert [c.topic for c in chans] == ["/losses"]
        schema = summary.schemas[chans[0].schema_id]
        assert schema.name == bagio.LOSS_TYPE and schema.encoding == "ros2msg"
        assert b"StageLoss[] stages" in schema.data
        n = sum(1 for _ in reader.iter_messages())
    assert n == len(_csv(highway_run / "losses.csv"))


# ------------------------------------------------------------------ synthetic bags
def _write_bag(path: Path, topics: dict):
    """topics: name -> (msgtype, [(recv_ns, msg), ...])."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = bagio.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, mt, typestore=ts) for t, (mt, _) in topics.items()}
        rows = sorted((recv, t, m) for t, (_, lst) in topics.items() for recv, m in lst)
        for recv, t, m in rows:
            w.write(conns[t], recv, ts.serialize_cdr(m, topics[t][0]))


def _synthetic(path: Path, *, gear_type="gearloss_msgs/msg/GearState", skip=(), joint="input_shaft"):
    T = bagio.typestore().types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]

    def hdr(ns):
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")

    ms = 10**6
    shaft = [(EPOCH + k * 10 * ms + 2 * ms, T["sensor_msgs/msg/JointState"](
        header=hdr(EPOCH + k * 10 * ms), name=[joint], position=np.array([0.0]),
        velocity=np.array([200.0]), effort=np.array([100.0]))) for k in range(100)]
    # gear: none before 95 ms; N until 300 ms, 3 from 300 ms, shifting 3->4 at 600-700 ms, then 4
    plan = [(95, 0, False), (300, 3, False), (600, 4, True), (700, 4, False)]
    if gear_type == "std_msgs/msg/String":
        gear = [(EPOCH + t * ms + ms, T["std_msgs/msg/String"](data=str(g))) for t, g, _ in plan]
    else:
        gear = [(EPOCH + t * ms + 1 * ms, T["gearloss_msgs/msg/GearState"](
            header=hdr(EPOCH + t * ms), gear=g, shift_in_progress=s)) for t, g, s in plan]
    temp = [(EPOCH + t * ms + ms, T["sensor_msgs/msg/Temperature"](
        header=hdr(EPOCH + t * ms), temperature=v, variance=0.0))
        for t, v in ((45, 60.0), (505, 70.0))]
    topics = {"/input_shaft": ("sensor_msgs/msg/JointState", shaft),
              "/gear": (gear_type, gear),
              "/oil_temperature": ("sensor_msgs/msg/Temperature", temp)}
    for s in skip:
        topics.pop(s)
    _write_bag(path, topics)
    return path


def test_latest_value_pairing_by_stamp(tmp_path, capsys):
    bag = _synthetic(tmp_path / "syn")
    rc, out, err = run_cli(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none",
                            "--no-plot", "--csv"], capsys)
    assert rc == 0, err
    rows = _csv(tmp_path / "o" / "losses.csv")
    assert len(rows) == 100
    by_ms = {round(float(r["time_s"]) * 1000): r for r in rows}
    assert by_ms[0]["status"] == by_ms[40]["status"] == "no gear received"
    assert by_ms[90]["status"] == "no gear received"        # gear stamped 95 ms comes later
    assert by_ms[100]["status"] == "neutral/park"
    assert by_ms[290]["status"] == "neutral/park"
    assert by_ms[300]["status"] == "ok" and by_ms[300]["gear"] == "3"  # stamp <= sample stamp
    assert by_ms[300]["oil_temperature_c"] == "60"
    assert by_ms[500]["oil_temperature_c"] == "60" and by_ms[510]["oil_temperature_c"] == "70"
    assert by_ms[600]["status"] == "shift in progress" and by_ms[690]["valid"] == "0"
    assert by_ms[700]["status"] == "ok" and by_ms[700]["gear"] == "4"
    sm = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert sm["valid_samples"] == 60 and sm["samples"] == 100
    assert sm["time_per_gear_s"] == pytest.approx(
        {"no gear state": 0.1, "N": 0.2, "3": 0.3, "shifting": 0.1, "4": 0.3})
    assert sm["energy_in_j"] == pytest.approx(60 * 0.01 * 200 * 100)  # lossless model
    msgs = _read_losses(tmp_path / "o" / "losses")
    assert [m.status for _, m in msgs] == [r["status"] for r in rows]


def test_pairing_by_receive_time(tmp_path, capsys):
    bag = _synthetic(tmp_path / "syn")
    rc, out, err = run_cli(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none",
                            "--no-plot", "--sync", "receive", "--csv"], capsys)
    assert rc == 0, err
    by_ms = {round(float(r["time_s"]) * 1000): r for r in _csv(tmp_path / "o" / "losses.csv")}
    # the 3rd-gear message (stamp 300 ms) is received at 301 ms, after the sample of 300 ms (302 ms)?
    # no: samples are received 2 ms after their stamp, gear 1 ms after -> 3rd gear is seen
    assert by_ms[300]["gear"] == "3"
    assert by_ms[290]["status"] == "neutral/park"


def test_joint_name_missing_everywhere_is_an_error(tmp_path, capsys):
    bag = _synthetic(tmp_path / "syn", joint="other")
    _expect_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none",
                   "--no-plot"], capsys, "no /input_shaft message names the joint 'input_shaft'",
                  "--joint-name")
    assert not (tmp_path / "o").exists()


def _expect_error(argv, capsys, *needles):
    rc, out, err = run_cli(argv, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gearloss: error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def test_error_missing_topic(tmp_path, capsys):
    bag = _synthetic(tmp_path / "nogear", skip=("/gear",))
    _expect_error(["analyze", str(bag), "--out", str(tmp_path / "o")], capsys,
                  "topic /gear missing")
    assert not (tmp_path / "o").exists()


def test_error_wrong_type(tmp_path, capsys):
    bag = _synthetic(tmp_path / "strgear", gear_type="std_msgs/msg/String")
    _expect_error(["analyze", str(bag), "--out", str(tmp_path / "o")], capsys,
                  "/gear", "std_msgs/msg/String", "gearloss_msgs/msg/GearState")


def test_error_truncated_bag(tmp_path, capsys):
    import shutil

    bag = tmp_path / "urban"
    shutil.copytree(BAGS / "urban", bag)
    f = next(bag.glob("*.mcap"))
    os.truncate(f, f.stat().st_size // 3)
    _expect_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none"], capsys,
                  "corrupt or truncated")


@pytest.mark.parametrize("offset,size", [(8, 64), (1000, 64), (100_000, 2000)])
def test_error_corrupted_bytes(tmp_path, capsys, offset, size):
    """Overwritten bytes in the header, an index, a compressed chunk: an error, never a silent
    analysis of fewer messages (rosbags alone reads some of these without complaint)."""
    import shutil

    bag = tmp_path / "urban"
    shutil.copytree(BAGS / "urban", bag)
    f = next(bag.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    at = len(data) // 2 if offset < 0 else offset
    data[at:at + size] = bytes([0x5A]) * size
    f.write_bytes(bytes(data))
    _expect_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none"], capsys,
                  str(bag), "corrupt")


@pytest.mark.parametrize("what", ["missing", "file", "dir"])
def test_error_not_a_bag(tmp_path, capsys, what):
    p = tmp_path / "x"
    if what == "file":
        p = tmp_path / "notes.txt"
        p.write_text("hello")
    elif what == "dir":
        p.mkdir()
    _expect_error(["analyze", str(p), "--out", str(tmp_path / "o")], capsys, str(p))


def test_console_script_no_traceback_and_writes_only_out(tmp_path):
    """Real process: the error path has no traceback; a run writes nothing outside --out, no
    progress text when stderr is not a TTY."""
    exe = Path(sys.executable).with_name("gearloss")
    bad = subprocess.run([str(exe), "analyze", str(tmp_path / "nope"), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().count("\n") == 0
    work = tmp_path / "work"
    work.mkdir()
    bag = _synthetic(tmp_path / "syn")
    before = sorted(p.name for p in tmp_path.iterdir())
    bag_before = sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in bag.iterdir())
    ok = subprocess.run([str(exe), "analyze", str(bag), "--out", "out", "--model", "none"],
                        capture_output=True, text=True, cwd=work)
    assert ok.returncode == 0, ok.stderr
    assert ok.stderr == ""
    assert "where the energy went" in ok.stdout and "cycle efficiency" in ok.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert sorted(p.name for p in work.iterdir()) == ["out"]
    assert sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in bag.iterdir()) \
        == bag_before


def test_progress_bar_on_tty_only():
    import io

    buf = io.StringIO()
    old = sys.stderr
    sys.stderr = buf
    try:
        p = an.Progress(10, enabled=True)
        p.update(10)
        p.close()
        q = an.Progress(10, enabled=False)
        q.update(10)
        q.close()
    finally:
        sys.stderr = old
    text = buf.getvalue()
    assert text.count("100.0%") == 1 and text.endswith("\n")


def test_analyze_module_never_imports_rclpy():
    code = ("import sys, gearloss_ros.analyze, gearloss_ros.bagio; "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


def test_near_zero_torque_window_converges(tmp_path, capsys):
    """urban ~14 s: input torque ~0.4-0.7 N·m in 4th, drag losses above the input power. The
    power flow keeps the lossless driving gears (paper assumption (i)) and converges there."""
    out = tmp_path / "o"
    rc, text, err = run_cli(["analyze", str(BAGS / "urban"), "--out", str(out), "--start", "13.5",
                             "--duration", "1.0", "--no-plot", "--csv"], capsys)
    assert rc == 0, err
    rows = _csv(out / "losses.csv")
    assert rows and not [r for r in rows if r["status"] == an.SOLVER_FAILED]


def test_non_converged_samples_are_invalid_like_the_node(tmp_path, capsys):
    """Samples the solver cannot converge (forced here: one iteration allowed) get no loss and
    are not counted in the energies, as in the live node."""
    from gearloss_core.chain import TransmissionModel

    out = tmp_path / "o"
    model = TransmissionModel(None, "ehl", max_iterations=1)
    an.analyze(BAGS / "urban", out, model=model, start_s=13.5, duration_s=1.0, plot=False,
               write_csv=True)
    rows = _csv(out / "losses.csv")
    failed = [r for r in rows if r["status"] == an.SOLVER_FAILED]
    assert failed
    sm = json.loads((out / "summary.json").read_text())
    assert sm["not_converged_samples"] == len(failed)
    assert all(r["valid"] == "0" and r["total_loss"] == "" for r in failed)
    assert sm["valid_samples"] == sum(r["valid"] == "1" for r in rows)
    msgs = {bagio.stamp_ns(m.header): m for _, m in _read_losses(out / "losses")}
    for r in failed:
        m = msgs[int(r["stamp_ns"])]
        assert not m.valid and m.status == an.SOLVER_FAILED and np.isnan(m.total_loss)
        assert m.status_code == m.STATUS_NOT_CONVERGED
        assert m.oil_temperature == pytest.approx(float(r["oil_temperature_c"]))
    codes = {m.status_code for m in msgs.values()}
    assert codes <= {2, 3, 4, 5, 6, 7, 8}  # nothing converges in one iteration
    e = sm["energy_loss_j"]
    assert abs(sm["energy_in_j"] - sm["energy_out_j"] - e) <= 1e-6 * e


def test_loss_allocation_option(tmp_path, capsys, highway_run):
    """--loss-allocation paper: recorded in summary.json and the losses bag metadata; totals
    differ from the default allocation's by a fraction of a percent."""
    out = tmp_path / "o"
    rc, text, err = run_cli(["analyze", str(BAGS / "highway"), "--out", str(out), *SLICE,
                             "--no-plot", "--loss-allocation", "paper"], capsys)
    assert rc == 0, err
    sm = json.loads((out / "summary.json").read_text())
    ref = json.loads((highway_run / "summary.json").read_text())
    assert (sm["loss_allocation"], ref["loss_allocation"]) == ("paper", "carrier")
    assert sm["energy_loss_j"] != ref["energy_loss_j"]
    assert abs(sm["energy_loss_j"] / ref["energy_loss_j"] - 1) < 0.01
    with pytest.raises(SystemExit) as exc:  # argparse: usage message, exit code 2
        cli.main(["analyze", str(BAGS / "highway"), "--out", str(tmp_path / "x"),
                  "--loss-allocation", "ground"])
    assert exc.value.code == 2 and "invalid choice: 'ground'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
