"""``gearloss analyze`` against the defects of issue 8: inputs never touched, outputs atomic,
multi-joint streams, duplicated/zero/shuffled stamps and gaps, the node's validity rules, one-line
errors, and a property test over random bag mutations.

Energies are checked against hand arithmetic with the lossless model (P = w T exactly, so the
expected energy is a sum written out here), never against the analyzer's own functions.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gearloss_core import cli
from gearloss_ros import bagio

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
EPOCH = 1_767_225_600 * 10**9
MS = 10**6
W, T = 200.0, 100.0  # rad/s, N*m: 20 kW, well inside the limits


def _hdr(Tt, sec, nsec):
    return Tt["std_msgs/msg/Header"](stamp=Tt["builtin_interfaces/msg/Time"](sec=int(sec),
                                                                            nanosec=int(nsec)),
                                     frame_id="")


def make_bag(path: Path, shaft, *, gear=None, temps=None, compress=True):
    """A drive-cycle bag. ``shaft``: list of (recv_ns, stamp (sec, nsec), joint, w, t) in
    recording order. Default gear 3 every 100 ms and 60 degC every 500 ms over the shaft's span,
    stamped and received at their nominal times."""
    ts = bagio.typestore()
    Tt = ts.types
    rows = []
    for recv, (sec, nsec), joint, w, t in shaft:
        m = Tt["sensor_msgs/msg/JointState"](header=_hdr(Tt, sec, nsec), name=[joint],
                                             position=np.array([0.0]), velocity=np.array([w]),
                                             effort=np.array([t]))
        rows.append((recv, "/input_shaft", ts.serialize_cdr(m, "sensor_msgs/msg/JointState")))
    lo = min(r[0] for r in rows) - 50 * MS
    hi = max(r[0] for r in rows) + 50 * MS
    if gear is None:
        gear = [(t, t, 3, False) for t in range(lo, hi, 100 * MS)]
    if temps is None:
        temps = [(t, t, 60.0) for t in range(lo, hi, 500 * MS)]
    for recv, stamp, g, shift in gear:
        m = Tt["gearloss_msgs/msg/GearState"](header=_hdr(Tt, *divmod(stamp, 10**9)), gear=g,
                                              shift_in_progress=shift)
        rows.append((recv, "/gear", ts.serialize_cdr(m, "gearloss_msgs/msg/GearState")))
    for recv, stamp, v in temps:
        m = Tt["sensor_msgs/msg/Temperature"](header=_hdr(Tt, *divmod(stamp, 10**9)),
                                              temperature=v, variance=0.0)
        rows.append((recv, "/oil_temperature", ts.serialize_cdr(m, "sensor_msgs/msg/Temperature")))
    rows.sort(key=lambda r: r[0])
    topics = {t: (mt, [bagio.qos()]) for t, mt in bagio.INPUT_TOPICS.items()}
    bagio.write_bag(path, topics, ((t, r, d) for r, t, d in rows), compress=compress)
    return path


def regular(n=100, period_ms=10, joint="input_shaft", w=W, t=T, start=EPOCH):
    """n samples every period_ms, received 2 ms after their stamp."""
    return [(start + k * period_ms * MS + 2 * MS, divmod(start + k * period_ms * MS, 10**9),
             joint, w, t) for k in range(n)]


def run(argv, capsys):
    rc = cli.main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def analyze(bag, out, capsys, *extra):
    rc, text, err = run(["analyze", str(bag), "--out", str(out), "--model", "none", "--no-plot",
                         *extra], capsys)
    assert rc == 0, err
    return json.loads((out / "summary.json").read_text())


def one_line_error(argv, capsys, *needles):
    rc, text, err = run(argv, capsys)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("gearloss: error: "), (rc, err)
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# --------------------------------------------------------------------------- defect 2: inputs
@pytest.mark.parametrize("where", ["parent", "same", "inside"])
def test_out_never_contains_or_equals_the_input(tmp_path, capsys, where):
    """Defect 2: `cp -r bags/urban out/run/losses && analyze out/run/losses --out out/run`
    deleted urban.mcap."""
    bag = tmp_path / "out" / "run" / "losses"
    shutil.copytree(BAGS / "urban", bag)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    out = {"parent": bag.parent, "same": bag, "inside": bag / "analysis"}[where]
    one_line_error(["analyze", str(bag), "--out", str(out), "--model", "none"], capsys,
                   "the input", str(bag))
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before


def test_non_empty_out_needs_force_and_a_previous_result(tmp_path, capsys):
    bag = make_bag(tmp_path / "b", regular(50))
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    one_line_error(["analyze", str(bag), "--out", str(out), "--model", "none", "--no-plot"],
                   capsys, "not empty", "--force")
    one_line_error(["analyze", str(bag), "--out", str(out), "--model", "none", "--no-plot",
                    "--force"], capsys, "not a gearloss output")
    assert (out / "notes.txt").read_text() == "mine"
    out2 = tmp_path / "o2"
    first = analyze(bag, out2, capsys)
    again = analyze(bag, out2, capsys, "--force")        # a previous result is replaced
    assert again["energy_in_j"] == first["energy_in_j"]


# --------------------------------------------------------------------------- defect 7: atomic
def test_failed_rerun_keeps_the_old_result_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    """Defect 7: a killed re-run left a new losses/, a truncated CSV and the old summary."""
    from gearloss_ros import analyze as an

    bag = make_bag(tmp_path / "b", regular(80))
    out = tmp_path / "o"
    analyze(bag, out, capsys)
    old = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}

    def boom(*a, **k):
        raise OSError(28, "No space left on device", str(out / "cycle.png"))

    monkeypatch.setattr(an, "plot_cycle", boom)            # fails after losses/ and the CSV
    one_line_error(["analyze", str(bag), "--out", str(out), "--model", "none", "--force"], capsys,
                   "No space left on device")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "o"]   # no staging left
    monkeypatch.undo()
    new = tmp_path / "new"
    one_line_error(["analyze", str(bag), "--out", str(new), "--model", "none", "--start", "1e6"],
                   capsys, "no /input_shaft messages")
    assert not new.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["b", "o"]


def test_killed_run_leaves_nothing_that_looks_complete(tmp_path):
    """SIGKILL in the middle of the run: --out does not exist; only a hidden .incomplete dir."""
    import signal
    import time

    out = tmp_path / "o"
    exe = Path(sys.executable).with_name("gearloss")
    p = subprocess.Popen([str(exe), "analyze", str(BAGS / "urban"), "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(
            x.name.startswith(".o.incomplete") for x in tmp_path.iterdir()):
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not out.exists()
    assert all(x.name.startswith(".o.incomplete") for x in tmp_path.iterdir())


# --------------------------------------------------------------------------- output worker
def _pid_file_plot(pid_file: Path, then):
    """A plot_cycle stand-in that records the process it runs in, then does ``then()``."""
    def plot(*a, **k):
        pid_file.write_text(str(os.getpid()))
        then()
    return plot


def test_output_worker_error_fails_the_run_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    """The plot fails in the worker process: the run fails with its message, nothing is left."""
    from gearloss_ros import analyze as an

    bag = make_bag(tmp_path / "b", regular(80))
    pid = tmp_path / "pid"

    def fail():
        raise ValueError("the plot exploded")

    monkeypatch.setattr(an, "core_free", lambda: True)   # the worker also on a busy machine
    monkeypatch.setattr(an, "plot_cycle", _pid_file_plot(pid, fail))
    one_line_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none",
                    "--csv"], capsys, "the plot exploded")
    assert int(pid.read_text()) != os.getpid()           # it ran in the worker
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "pid"]


def test_output_worker_killed_fails_the_run(tmp_path, capsys, monkeypatch):
    """The worker dies without a word (e.g. killed for memory): a one-line error naming it."""
    import signal

    from gearloss_ros import analyze as an

    bag = make_bag(tmp_path / "b", regular(80))
    pid = tmp_path / "pid"
    monkeypatch.setattr(an, "core_free", lambda: True)
    monkeypatch.setattr(an, "plot_cycle", _pid_file_plot(
        pid, lambda: os.kill(os.getpid(), signal.SIGKILL)))
    one_line_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none"],
                   capsys, "output worker", "plot", f"signal {int(signal.SIGKILL)}")
    assert int(pid.read_text()) != os.getpid()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "pid"]


def test_failure_while_the_worker_runs_stops_it(tmp_path, capsys, monkeypatch):
    """The bag write fails while the worker still plots (a minute): the run fails at once, the
    worker is stopped (no process left writing into a removed directory), nothing is left."""
    import time

    from gearloss_ros import analyze as an

    bag = make_bag(tmp_path / "b", regular(80))
    pid = tmp_path / "pid"
    monkeypatch.setattr(an, "core_free", lambda: True)
    monkeypatch.setattr(an, "plot_cycle", _pid_file_plot(pid, lambda: time.sleep(60)))

    def full_disk(path, *a, **k):
        deadline = time.monotonic() + 30
        while not pid.exists() and time.monotonic() < deadline:  # the worker is plotting
            time.sleep(0.01)
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(bagio, "write_topic", full_disk)
    t0 = time.monotonic()
    one_line_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none"],
                   capsys, "No space left on device")
    assert time.monotonic() - t0 < 30
    child = int(pid.read_text())
    assert child != os.getpid()
    with pytest.raises(ProcessLookupError):   # stopped and reaped
        os.kill(child, 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "pid"]


def test_outputs_from_the_worker_equal_those_written_in_process(tmp_path):
    """cycle.png, losses.csv and the bag: the same bytes from the worker process and from
    this one; summary.json says where they were written."""
    from gearloss_core.chain import TransmissionModel
    from gearloss_ros import analyze as an

    bag = make_bag(tmp_path / "b", regular(300))
    files = {}
    for parallel in (True, False):
        out = tmp_path / f"o{parallel}"
        sm = an.analyze(bag, out, model=TransmissionModel(None, "none"), write_csv=True,
                        parallel_outputs=parallel)
        assert sm["timings_in_worker"] == (["csv", "plot"] if parallel else [])
        files[parallel] = {p: (out / p).read_bytes() for p in
                           ("cycle.png", "losses.csv", "losses/losses.mcap")}
        t = sm["timings_s"]
        mine = [k for k in an.TIMING_KEYS if k != "total" and k not in sm["timings_in_worker"]]
        assert sum(t[k] for k in mine) <= t["total"] + 1e-9
        assert t["csv"] > 0 and t["plot"] > 0
    assert files[True] == files[False]


def test_output_worker_only_when_a_core_is_free(tmp_path, monkeypatch):
    """parallel_outputs None (the CLI's): the worker when the load average leaves a core free,
    else the outputs in this process."""
    from gearloss_core.chain import TransmissionModel
    from gearloss_ros import analyze as an

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    for load, free in ((0.3, True), (1.4, True), (1.6, False), (4.0, False)):
        monkeypatch.setattr(os, "getloadavg", lambda load=load: (load, load, load))
        assert an.core_free() is free, load
    bag = make_bag(tmp_path / "b", regular(50))
    for free in (True, False):
        monkeypatch.setattr(an, "core_free", lambda free=free: free)
        sm = an.analyze(bag, tmp_path / f"o{free}", model=TransmissionModel(None, "none"))
        assert sm["timings_in_worker"] == (["plot"] if free else [])


# --------------------------------------------------------------------------- defect 3: totals
def test_second_joint_in_the_stream_is_ignored(tmp_path, capsys):
    """Defect 3: another joint 1 ms later gave 10x too little energy (same stamps: 0 J)."""
    base = regular(100)
    ref = analyze(make_bag(tmp_path / "ref", base), tmp_path / "o_ref", capsys)
    assert ref["energy_in_j"] == pytest.approx(100 * 0.01 * W * T, rel=1e-12)   # 20 kJ
    later = sorted(base + [(r + MS, (s[0], s[1] + MS), "output_shaft", 50.0, 300.0)
                           for r, s, *_ in base], key=lambda x: x[0])
    same = sorted(base + [(r + MS, s, "output_shaft", 50.0, 300.0) for r, s, *_ in base],
                  key=lambda x: x[0])
    for name, shaft in (("later", later), ("same", same)):
        sm = analyze(make_bag(tmp_path / name, shaft), tmp_path / f"o_{name}", capsys)
        assert sm["energy_in_j"] == pytest.approx(ref["energy_in_j"], rel=1e-12), name
        assert sm["samples"] == 100 and sm["anomalies"]["messages_without_joint"] == 100


def test_duplicated_stamps_count_once(tmp_path, capsys):
    """Defect 3: duplicated stamps gave 0 J."""
    base = regular(100)
    dup = sorted(base + [(r + 500_000, s, j, w, t) for r, s, j, w, t in base],
                 key=lambda x: x[0])
    sm = analyze(make_bag(tmp_path / "d", dup), tmp_path / "o", capsys)
    assert sm["energy_in_j"] == pytest.approx(100 * 0.01 * W * T, rel=1e-12)
    assert sm["anomalies"]["duplicate_samples"] == 100 and sm["valid_samples"] == 100


def test_shuffled_stamps_are_ordered_by_the_sync_time(tmp_path, capsys):
    """Defect 3: shuffled stamps gave -526 007 J over a '0.69 s' cycle."""
    base = regular(100)
    rng = np.random.default_rng(3)
    stamps = [s for _, s, *_ in base]
    perm = rng.permutation(len(base))
    shuffled = [(base[k][0], stamps[perm[k]], "input_shaft", W, T) for k in range(len(base))]
    sm = analyze(make_bag(tmp_path / "s", shuffled), tmp_path / "o", capsys)
    assert sm["energy_in_j"] == pytest.approx(100 * 0.01 * W * T, rel=1e-12)
    assert sm["duration_s"] == pytest.approx(1.0, rel=1e-12)
    assert sm["anomalies"]["out_of_order_samples"] > 0


def test_zero_stamps_are_refused(tmp_path, capsys):
    """Defect 3: all-zero stamps gave 0 J with exit 0. Zero (unset) stamps are invalid samples,
    as in the node; a bag of nothing else is refused with a message (either sync)."""
    zero = [(r, (0, 0), j, w, t) for r, s, j, w, t in regular(100)]
    bag = make_bag(tmp_path / "z", zero)
    for sync in ("stamp", "receive"):
        one_line_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none",
                        "--sync", sync], capsys,
                       "no /input_shaft sample has a usable header stamp", "not set")
    assert not (tmp_path / "o").exists()
    some = regular(100)
    some[5:10] = [(r, (0, 0), j, w, t) for r, s, j, w, t in some[5:10]]
    sm = analyze(make_bag(tmp_path / "z5", some), tmp_path / "o2", capsys)
    assert sm["anomalies"]["zero_stamps"] == 5 and sm["valid_samples"] == 95
    # sample 4 would be held 60 ms to sample 10: more than 5 periods, a gap (held one period)
    assert sm["anomalies"]["gaps"] == 1
    assert sm["energy_in_j"] == pytest.approx(95 * 0.01 * W * T, rel=1e-9)


def test_gap_longer_than_the_limit_is_not_integrated(tmp_path, capsys):
    a = regular(50)
    b = regular(50, start=EPOCH + 2000 * MS)  # a 1.51 s hole after the 50th sample
    bag = make_bag(tmp_path / "g", a + b)
    sm = analyze(bag, tmp_path / "o", capsys)
    assert sm["energy_in_j"] == pytest.approx(100 * 0.01 * W * T, rel=1e-9)
    assert sm["anomalies"]["gaps"] == 1
    assert sm["anomalies"]["gap_time_not_integrated_s"] == pytest.approx(1.51 - 0.01)
    # a stated limit above the hole integrates it (the gear is stale there: 1.5 s > 0.5 s, but
    # the sample before the hole is valid and is held across it)
    sm = analyze(bag, tmp_path / "o2", capsys, "--max-gap-s", "2")
    assert sm["energy_in_j"] == pytest.approx((99 * 0.01 + 1.51) * W * T, rel=1e-9)


# --------------------------------------------------------------------------- defect 10: rules
def test_node_rules_stale_gear_ranges_and_defaults(tmp_path, capsys):
    """Defect 10: the analyzer had no staleness timeout (an hour-old gear state was used) and no
    speed/torque/temperature ranges (1e300 rad/s was valid)."""
    from gearloss_core.gearbox.validity import Timeouts

    shaft = regular(100)
    shaft[10] = shaft[10][:3] + (1e300, T)
    shaft[11] = shaft[11][:3] + (W, 1e5)
    gear = [(EPOCH - 3600 * 10**9, EPOCH - 3600 * 10**9, 3, False)]   # one gear state, 1 h old
    sm = analyze(make_bag(tmp_path / "old", shaft, gear=gear), tmp_path / "o", capsys)
    assert sm["valid_samples"] == 0 and sm["energy_in_j"] == 0.0
    assert any(k.startswith("stale gear (age 3.6e+03 s > 0.5 s)") for k in sm["status_counts"])
    assert sm["rules"]["gear_timeout_s"] == Timeouts().gear_timeout_s
    assert sm["rules"]["oil_temperature_timeout_s"] == Timeouts().oil_temperature_timeout_s
    sm = analyze(make_bag(tmp_path / "ok", shaft), tmp_path / "o2", capsys)
    assert sm["valid_samples"] == 98
    assert any(k.startswith("input speed 1e+300 rad/s") for k in sm["status_counts"])
    assert any(k.startswith("input torque 100000 N*m") for k in sm["status_counts"])
    # an option changes the rule: a 2-hour timeout accepts the old gear state
    sm = analyze(make_bag(tmp_path / "old2", shaft, gear=gear), tmp_path / "o3", capsys,
                 "--gear-timeout-s", "7200")
    assert sm["valid_samples"] == 98
    for bad in (["--max-input-speed-rpm", "1e6"], ["--max-oil-temp-c", "400"]):
        one_line_error(["analyze", str(tmp_path / "ok"), "--out", str(tmp_path / "o4"),
                        "--model", "none", *bad], capsys, "only narrow")


def test_kelvin_temperature_is_invalid_and_default_temperature_option(tmp_path, capsys):
    temps_k = [(EPOCH + t * MS - 50 * MS, EPOCH + t * MS - 50 * MS, 353.15) for t in (0, 500)]
    bag = make_bag(tmp_path / "k", regular(100), temps=temps_k)
    sm = analyze(bag, tmp_path / "o", capsys)
    assert sm["valid_samples"] == 0
    assert any("Kelvin" in k for k in sm["status_counts"]), sm["status_counts"]
    stale = [(EPOCH - 60 * 10**9, EPOCH - 60 * 10**9, 60.0)]         # 60 s old: stale
    bag = make_bag(tmp_path / "s", regular(100), temps=stale)
    sm = analyze(bag, tmp_path / "o2", capsys)
    assert sm["valid_samples"] == 0 and sm["anomalies"]["stale_or_missing_oil_temperature"] == 100
    sm = analyze(bag, tmp_path / "o3", capsys, "--default-oil-temp-c", "90")
    assert sm["valid_samples"] == 100
    assert sm["status_code_counts"] == {"OK_DEFAULT_OIL_TEMPERATURE": 100}


# --------------------------------------------------------------------------- defect 8: errors
def test_out_is_an_existing_file(tmp_path, capsys):
    bag = make_bag(tmp_path / "b", regular(20))
    f = tmp_path / "file"
    f.write_text("x")
    one_line_error(["analyze", str(bag), "--out", str(f), "--model", "none"], capsys,
                   str(f), "not a directory")
    assert f.read_text() == "x"


def test_fifo_as_bag_is_refused_not_read(tmp_path):
    """Defect 8: a FIFO given as the bag blocked forever."""
    exe = Path(sys.executable).with_name("gearloss")
    fifo = tmp_path / "cycle.mcap"
    os.mkfifo(fifo)
    d = tmp_path / "dirbag"
    shutil.copytree(BAGS / "urban", d)
    (d / "urban.mcap").unlink()
    os.mkfifo(d / "urban.mcap")
    for bag in (fifo, d):
        p = subprocess.run([str(exe), "analyze", str(bag), "--out", str(tmp_path / "o")],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and "not a regular file" in p.stderr, p.stderr
        assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


@pytest.mark.parametrize("module, extra", [("rosbags", "gearloss[bags]"),
                                           ("matplotlib", "gearloss[plot]")])
def test_missing_extra_is_named(tmp_path, module, extra):
    code = (f"import sys; sys.modules[{module!r}] = None\n"
            "from gearloss_core import cli\n"
            f"sys.exit(cli.main(['analyze', {str(BAGS / 'highway')!r}, '--out', "
            f"{str(tmp_path / 'o')!r}, '--duration', '0.5']))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert extra in p.stderr and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, \
        p.stderr
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- defect 10: CRCs
def test_flipped_bit_in_a_payload_is_reported(tmp_path, capsys):
    """Defect 10: bags carried no CRCs, a flipped bit changed 303 to 151.5 rad/s undetected."""
    bag = make_bag(tmp_path / "plain", regular(100, w=303.0), compress=False)
    f = next(bag.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    needle = np.float64(303.0).tobytes()
    at = data.index(needle)
    data[at + 6] ^= 0x10          # the exponent's lowest bit: 303 -> 151.5
    assert np.frombuffer(bytes(data[at:at + 8]), np.float64)[0] == 151.5
    f.write_bytes(bytes(data))
    with pytest.raises(bagio.BagError, match="corrupt"):
        bagio.check_integrity(bag)
    line = one_line_error(["analyze", str(bag), "--out", str(tmp_path / "o"), "--model", "none"],
                          capsys, "corrupt", str(bag))
    assert "crc validation failed" in line.lower(), line
    # the bundled (compressed) bags: a flipped bit inside a chunk is reported too
    ub = tmp_path / "urban"
    shutil.copytree(BAGS / "urban", ub)
    f = next(ub.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    data[len(data) // 3] ^= 0x10
    f.write_bytes(bytes(data))
    with pytest.raises(bagio.BagError, match="corrupt"):
        bagio.check_integrity(ub)


def test_losses_bag_has_crcs_hashes_distro_and_given_paths(tmp_path, capsys):
    from mcap.reader import make_reader
    from ruamel.yaml import YAML

    bag = make_bag(tmp_path / "b", regular(30))
    os.chdir(tmp_path)
    try:
        analyze(Path("b"), Path("o"), capsys)
    finally:
        os.chdir(REPO)
    meta = YAML(typ="safe").load((tmp_path / "o" / "losses" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy"
    assert info["custom_data"]["gearloss.source_bag"] == "b"        # as given
    assert info["topics_with_message_count"][0]["topic_metadata"]["type_description_hash"] \
        .startswith("RIHS01_")
    f = next((tmp_path / "o" / "losses").glob("*.mcap"))
    with open(f, "rb") as fh:
        r = make_reader(fh)
        summ = r.get_summary()
        ch = next(iter(summ.channels.values()))
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        assert summ.chunk_indexes
    rep = bagio.check_integrity(tmp_path / "o" / "losses")
    assert rep.has_crcs and rep.counts == {"/losses": 30}
    for name in ("urban", "highway", "wltc3b_xhigh_excerpt"):       # the bundled bags too
        assert bagio.check_integrity(BAGS / name).has_crcs, name
        assert "ros_distro: jazzy" in (BAGS / name / "metadata.yaml").read_text()
    assert (tmp_path / "b").exists() and bag.exists()


# --------------------------------------------------------------------------- property
MUTATIONS = st.lists(st.tuples(
    st.sampled_from(["shuffle", "duplicate", "zero_stamp", "negative_stamp", "other_joint",
                     "drop", "nan", "huge", "stale_gear", "truncate", "flip"]),
    st.integers(0, 10**6)), max_size=4)


def _mutate(tmp_path, mutations):
    shaft = regular(60)
    gear = None
    post = []
    for op, k in mutations:
        i = k % len(shaft)
        r, s, j, w, t = shaft[i]
        if op == "shuffle":
            rng = np.random.default_rng(k)
            stamps = [x[1] for x in shaft]
            perm = rng.permutation(len(shaft))
            shaft = [(x[0], stamps[perm[m]], *x[2:]) for m, x in enumerate(shaft)]
        elif op == "duplicate":
            shaft.insert(i + 1, (r + 1000, s, j, w, t))
        elif op == "zero_stamp":
            shaft[i] = (r, (0, 0), j, w, t)
        elif op == "negative_stamp":
            shaft[i] = (r, (-1, s[1]), j, w, t)
        elif op == "other_joint":
            shaft.insert(i + 1, (r + MS, (s[0], s[1] + MS), "other", 1.0, 1.0))
        elif op == "drop" and len(shaft) > 5:
            del shaft[i:i + 1 + k % 30]
        elif op == "nan":
            shaft[i] = (r, s, j, float("nan"), t)
        elif op == "huge":
            shaft[i] = (r, s, j, 1e300, t)
        elif op == "stale_gear":
            gear = [(EPOCH - 10 * 10**9, EPOCH - 10 * 10**9, 3, False)]
        else:
            post.append((op, k))
    bag = make_bag(tmp_path / "m", shaft, gear=gear)
    f = next(bag.glob("*.mcap"))
    for op, k in post:
        data = bytearray(f.read_bytes())
        if op == "truncate":
            # keep the 8-byte magic and cut somewhere after it (a second truncation of a file
            # already cut to its magic leaves it as it is)
            data = data[:8 + k % max(1, len(data) - 8)]
        else:
            data[k % len(data)] ^= 1 << (k % 8)
        f.write_bytes(bytes(data))
    return bag, shaft, gear


def _expected_energy(shaft, gear):
    """The documented rule written out independently: the joint's samples with usable stamps,
    by stamp; duplicates once (the last recorded); holds to the next stamp, > 5 median periods
    held one period, the last one period; valid = finite, in range, fresh gear (0.5 s)."""
    pts = {}
    for r, (sec, nsec), j, w, t in shaft:
        if j != "input_shaft":
            continue
        if sec < 0 or (sec == 0 and nsec == 0) or not 0 <= nsec < 10**9:
            continue
        pts[sec * 10**9 + nsec] = (w, t)          # a later duplicate replaces the earlier
    times = sorted(pts)
    d = np.diff(np.array(times, dtype=np.int64)) / 1e9
    period = np.median(d)
    hold = np.append(np.where(d > 5 * period, period, d), period)
    e = 0.0
    for tm, h in zip(times, hold):
        w, t = pts[tm]
        ok = np.isfinite(w) and 0 <= w <= 785.4 and abs(t) <= 700
        if gear is not None:
            ok = ok and (tm - gear[-1][1]) / 1e9 <= 0.5
        if ok:
            e += w * t * h
    return e


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(mutations=MUTATIONS)
def test_random_bag_mutations_correct_result_or_one_line_error(tmp_path_factory, mutations):
    """Property: a mutated bag gives the documented result (energy of the valid samples by hand,
    complete outputs) or one error line and no --out at all — never partial outputs."""
    import contextlib
    import io

    tmp = tmp_path_factory.mktemp("mut")
    bag, shaft, gear = _mutate(tmp, mutations)
    out = tmp / "o"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = cli.main(["analyze", str(bag), "--out", str(out), "--model", "none", "--no-plot",
                       "--csv"])
    if rc != 0:
        lines = err.getvalue().strip().splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("gearloss: error: "), \
            err.getvalue()
        assert not out.exists()
        assert sorted(p.name for p in tmp.iterdir()) == ["m"]
        return
    assert sorted(p.name for p in out.iterdir()) == [".gearloss-output.json", "losses",
                                                     "losses.csv", "summary.json"]
    sm = json.loads((out / "summary.json").read_text())
    corrupted = any(op in ("truncate", "flip") for op, _ in mutations)
    if not corrupted:
        assert sm["energy_in_j"] == pytest.approx(_expected_energy(shaft, gear), rel=1e-9,
                                                  abs=1e-6)
    assert sm["energy_in_j"] >= 0.0
    if sm["valid_samples"]:
        assert sm["energy_in_j"] > 0.0      # drive only: never zero or negative
    assert abs(sm["energy_in_j"] - sm["energy_out_j"] - sm["energy_loss_j"]) <= 1e-6 * max(
        1.0, sm["energy_in_j"])
    rows = (out / "losses.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == sm["samples"]
    assert bagio.check_integrity(out / "losses").counts == {"/losses": sm["samples"]}
