"""Benchmark: offline analysis of the full 1800 s WLTC class 3b bag end to end, with the loss table
and with the exact solver, as a ratio to real time with the time breakdown; and replay through
the live node at 1x.

    .venv/bin/python benchmarks/bench_analyze.py [--bag DIR] [--model NAME] [--repeats N]
                                                 [--no-exact] [--replay-start S]
                                                 [--replay-duration D] [--no-replay]

* analysis: ``gearloss_ros.analyze.analyze`` — everything ``gearloss analyze`` does (read and
  check the bag, pair, evaluate, write the /losses bag, summary, plot; the CSV with ``--csv``)
  into a temporary directory, a fresh model per run (the table is loaded from the cache inside
  the timed run, as the CLI does; it is built once beforehand if missing). For each evaluator
  (``table``, then ``exact``) and output set (the default outputs: bag, summary, plot; with
  ``--csv``; the default outputs with the output worker forced, and without it; ``--no-plot``;
  all but the first table only) the median of ``--repeats`` runs (default 3) of the wall time and of
  each part of the breakdown (``summary.json`` ``timings_s``; the plot and CSV times are the
  output worker's, overlapping serialize and write); ratio = cycle duration / median wall time.
  Only samples with a valid loss count as answered. The cycle energies of the table and exact
  runs are compared in the same run.
* replay: ``gearloss_ros.monitor_node`` (use_sim_time) and ``gearloss-replay --rate 1`` as child
  processes on an isolated DDS domain (localhost only); this process counts ``losses`` and reports
  the achieved rate vs the recorded shaft rate and the samples dropped. A window of the cycle
  (default 300 s from 1478 s, the Extra High phase) keeps it short; ``--replay-duration 1800
  --replay-start 0`` plays all of it.

The full WLTC bag is generated into the temporary directory if ``bags/generated/wltc3b_full`` is
missing (needs the ``wltp`` package at ``.venv/gen-tools``, see bags/README.md). Nothing is written
outside the temporary directory (and the loss-table cache).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FULL = REPO / "bags" / "generated" / "wltc3b_full"


def find_or_make_bag(tmp: Path) -> Path:
    if (FULL / "metadata.yaml").is_file():
        return FULL
    print("generating the full WLTC bag (bags/generated/ missing) into the temp dir ...", flush=True)
    out = tmp / "bags"
    subprocess.run([sys.executable, str(REPO / "bags" / "make_bags.py"), "--cycle", "wltc",
                    "--full", "--no-csv", "--wltp-path", str(REPO / ".venv" / "gen-tools"),
                    "--out", str(out)], check=True)
    return next(p.parent for p in out.rglob("metadata.yaml"))


#: output sets of the analysis benchmark: (label, analyze() options)
OUTPUTS = (("default outputs", {}), ("--csv", {"write_csv": True}),
           ("default outputs, output worker", {"parallel_outputs": True}),
           ("default outputs, no output worker", {"parallel_outputs": False}),
           ("--no-plot", {"plot": False}))


def bench_analysis(bag: Path, tmp: Path, model_name: str | None, evaluator: str,
                   outputs: dict, repeats: int) -> dict:
    import shutil
    import statistics

    from gearloss_core import cli
    from gearloss_core.chain import TransmissionModel
    from gearloss_ros import analyze as an

    name = model_name or cli.DEFAULT_LOSS_MODEL
    TransmissionModel(None, name, evaluator=evaluator).evaluator   # build the table if missing
    walls, parts, sm = [], [], {}
    for r in range(repeats):
        out = tmp / f"analysis-{evaluator}-{r}"
        model = TransmissionModel(None, name, evaluator=evaluator)
        t0 = time.perf_counter()
        sm = an.analyze(bag, out, model=model, progress=False, **outputs)
        walls.append(time.perf_counter() - t0)
        parts.append(sm["timings_s"])
        shutil.rmtree(out)
    wall = statistics.median(walls)
    return {"model": name, "evaluator": evaluator, "duration_s": sm["duration_s"],
            "wall_s": wall, "walls_s": walls, "samples": sm["samples"],
            "valid": sm["valid_samples"], "evaluator_counts": sm["evaluator_counts"],
            "x_real_time": sm["duration_s"] / wall,
            "timings_s": {k: statistics.median(p[k] for p in parts) for k in an.TIMING_KEYS},
            "in_worker": sm["timings_in_worker"],
            "energy_loss_j": sm["energy_loss_j"],
            "balance_rel": (sm["energy_in_j"] - sm["energy_out_j"] - sm["energy_loss_j"])
            / sm["energy_loss_j"]}


def print_analysis(label: str, a: dict) -> None:
    t = a["timings_s"]
    parts = ", ".join(f"{k} {t[k]:.2f}" for k in t if k != "total")
    print(f"analysis {a['evaluator']:5} ({label}): {a['duration_s']:.0f} s of cycle, "
          f"{a['samples']} samples ({a['valid']} with losses: {a['evaluator_counts']}) in "
          f"{a['wall_s']:.2f} s wall (median of {len(a['walls_s'])}: "
          + ", ".join(f"{w:.2f}" for w in a["walls_s"]) + f") -> {a['x_real_time']:.0f} x real "
          f"time; breakdown s (medians): {parts}"
          + (f" ({', '.join(a['in_worker'])} in the output worker)" if a["in_worker"] else "")
          + f"; energy balance {a['balance_rel']:.1e} rel",
          flush=True)


def bench_replay(bag: Path, start: float, duration: float, model_name: str | None) -> dict | None:
    from gearloss_ros import bagio
    from gearloss_ros.demo import replay_into_live_node

    inp = bagio.read_inputs(bag, start_s=start, duration_s=duration)
    expected = set(inp.shaft_stamp.tolist())
    with tempfile.TemporaryDirectory(prefix="bench-replay-") as logs:
        got = replay_into_live_node(bag, start, duration, Path(logs), model_name)
    if got is None:
        return None
    times = sorted(v[4] for v in got.values())
    span = (inp.shaft_stamp[-1] - inp.shaft_stamp[0]) / 1e9
    recorded = (len(expected) - 1) / span
    achieved = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else float("nan")
    return {"window": (start, duration), "shaft_samples": len(expected),
            "losses": len(set(got) & expected), "dropped": len(expected - set(got)),
            "recorded_hz": recorded, "achieved_hz": achieved}


def main() -> int:
    import os

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=Path, default=None)
    ap.add_argument("--model", default=None, help="loss model (default: the CLI default, ehl)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per configuration (median)")
    ap.add_argument("--no-exact", action="store_true", help="skip the exact-solver runs")
    ap.add_argument("--replay-start", type=float, default=1478.0)
    ap.add_argument("--replay-duration", type=float, default=300.0)
    ap.add_argument("--no-replay", action="store_true")
    ap.add_argument("--no-analysis", action="store_true")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} CPUs (shared with other work: load average "
          f"{os.getloadavg()[0]:.2f} at start)", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-analyze-") as tmp:
        tmp = Path(tmp)
        bag = args.bag or find_or_make_bag(tmp)
        if not args.no_analysis:
            results = {}
            for label, opts in OUTPUTS:
                results[("table", label)] = a = bench_analysis(bag, tmp, args.model, "table",
                                                               opts, args.repeats)
                print_analysis(label, a)
            if not args.no_exact:
                label = OUTPUTS[0][0]
                results[("exact", label)] = a = bench_analysis(bag, tmp, args.model, "exact",
                                                               {}, args.repeats)
                print_analysis(label, a)
                t, e = results[("table", label)], a
                print(f"table vs exact in this run: {e['wall_s'] / t['wall_s']:.1f}x faster end "
                      f"to end; cycle loss energy {t['energy_loss_j'] / 1e3:.2f} vs "
                      f"{e['energy_loss_j'] / 1e3:.2f} kJ "
                      f"({100 * (t['energy_loss_j'] / e['energy_loss_j'] - 1):+.3f} %)")
            print(f"load average at the end {os.getloadavg()[0]:.2f}", flush=True)
        if not args.no_replay:
            r = bench_replay(bag, args.replay_start, args.replay_duration, args.model)
            if r:
                print(f"replay through the node at 1x ({r['window'][1]:g} s from "
                      f"{r['window'][0]:g} s): achieved {r['achieved_hz']:.2f} Hz vs recorded "
                      f"{r['recorded_hz']:.2f} Hz (ratio {r['achieved_hz'] / r['recorded_hz']:.3f}); "
                      f"{r['losses']}/{r['shaft_samples']} samples answered, {r['dropped']} dropped "
                      f"({100 * r['dropped'] / r['shaft_samples']:.2f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
