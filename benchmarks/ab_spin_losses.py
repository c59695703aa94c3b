"""A/B timing of the load-independent (spin) losses in scope "total": table point, table batch,
exact point, spin losses alone — for two checkouts in one run, alternating (needs two
checkouts, so ``make benchmark``, which runs ``bench_*.py``, does not run it).

    PYTHONPATH=. .venv/bin/python benchmarks/ab_spin_losses.py --table PATH.npz \\
        --baseline /path/to/old/checkout [--baseline-table OLD.npz] [--rounds 3]

``--table``: a loss table file (``gearloss table info`` shows where the cache keeps it).
``--baseline-table``: the baseline checkout's table, where its table format differs (format 1
has no drag tabulation; default: ``--table``). Both files must be built from the same physics
(the same transmission, loss model and settings), so that the interpolated load-dependent part
is the same on both sides and only the load-independent evaluation and the per-point overhead
differ (like for like). Each round runs one child process per checkout (this script with
``--child``, the checkout first on ``sys.path``), alternating; every figure is the median over
rounds of the child's median of repeats.

Points (forward gears G1–G8, the defaults: allocation "carrier", scope "total"): single points
at 2250 rpm / 150 N·m / 90 °C (warm) and at 800 rpm / 150 N·m / 20 °C (cold: every gear has
wetted open gaps whose film temperature is iterated), the exact solve of the warm point, and a
batch of 1000 samples (fixed seed) over all forward gears, 500–6000 rpm, ±(5–450) N·m,
20–120 °C. "load-dependent scope": the same table file evaluated without the spin-loss model
(the interpolation and the per-point overhead of that scope; its values are those of the
total-scope table, its time is the scope's). "batch of one": ``evaluate`` with one sample, the
live node's call, for the table and the exact evaluator. Medians over gears are of per-gear
medians; "per point" in the batch is the batch time / 1000.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

GEARS = list(range(1, 9))


def child(table_path: str, repeat: int, cpu_clock: bool = False) -> dict:
    import numpy as np
    from time_solver import median_time   # the benchmarks' timer (this folder is on sys.path)

    if cpu_clock:  # this thread's CPU time: on shared, oversubscribed cores the wall clock
        def median_time(fn, repeat, warmup=2):   # also counts the waits for a core
            for _ in range(warmup):
                fn()
            times = []
            for _ in range(repeat):
                t0 = time.thread_time()
                fn()
                times.append(time.thread_time() - t0)
            return statistics.median(times)

    from gearloss_core.chain import TransmissionModel
    from gearloss_core.units import RPM
    from gearloss_core.evaluation.evaluators import TableEvaluator
    from gearloss_core.evaluation.losstable import LossTable

    model = TransmissionModel(None, "ehl")  # exact, defaults (scope total)
    exact = model.evaluator
    loss_table = LossTable.load(table_path)
    table = TableEvaluator(exact, loss_table)
    paper = TableEvaluator(TransmissionModel(None, "ehl", scope="load-dependent").evaluator,
                           loss_table)
    out: dict = {}
    w = 2250.0 * RPM
    for label, speed, oil in (("warm", w, 90.0), ("cold", 800.0 * RPM, 20.0)):
        out[f"table_point_{label}"] = [median_time(
            lambda g=g: table.evaluate_point(g, speed, 150.0, oil), repeat) for g in GEARS]
        out[f"spin_point_{label}"] = [median_time(
            lambda g=g: exact.spin_columns(g, speed, 150.0, oil), repeat) for g in GEARS]
    out["table_point_load_dependent"] = [median_time(
        lambda g=g: paper.evaluate_point(g, w, 150.0, 90.0), repeat) for g in GEARS]
    out["table_batch_of_one"] = [median_time(
        lambda g=g: table.evaluate([g], [w], [150.0], [90.0]), repeat) for g in GEARS]
    out["exact_batch_of_one"] = [median_time(
        lambda g=g: exact.evaluate([g], [w], [150.0], [90.0]), max(repeat // 10, 5), warmup=1)
        for g in GEARS]
    out["exact_point_warm"] = [median_time(
        lambda g=g: exact.evaluate_point(g, w, 150.0, 90.0), max(repeat // 10, 5), warmup=1)
        for g in GEARS]
    out["table_point_evaluators"] = sorted({table.evaluate_point(g, w, 150.0, 90.0).evaluator
                                            for g in GEARS})
    rng = np.random.default_rng(0)
    n = 1000
    ws = rng.uniform(500.0, 6000.0, n) * RPM
    ts = rng.uniform(5.0, 450.0, n) * rng.choice([-1.0, 1.0], n)
    cs = rng.uniform(20.0, 120.0, n)
    gs = rng.choice(GEARS, n)
    out["table_batch_1000"] = median_time(lambda: table.evaluate(gs, ws, ts, cs),
                                          max(repeat // 20, 5))
    out["spin_batch_1000"] = median_time(
        lambda: [exact.spin_columns(int(g), ws[gs == g], ts[gs == g], cs[gs == g])
                 for g in GEARS], max(repeat // 20, 5))
    res = table.evaluate(gs, ws, ts, cs)
    out["batch_evaluators"] = sorted(set(res.evaluator.tolist()))
    out["batch_valid"] = int(res.valid.sum())
    return out


def run_child(checkout: str, table_path: str, repeat: int, cpu_clock: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=checkout, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", "--table",
                           table_path, "--repeat", str(repeat)]
                          + (["--cpu-clock"] if cpu_clock else []), env=env, cwd=checkout,
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--table", required=True)
    ap.add_argument("--baseline", help="checkout of the previous code (e.g. a git worktree)")
    ap.add_argument("--baseline-table", help="the baseline's table file (default --table)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--cpu-clock", action="store_true",
                    help="time with the thread's CPU time instead of the wall clock (for a "
                         "machine whose cores are oversubscribed)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.table, args.repeat, args.cpu_clock)))
        return
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sides = {"now": (here, args.table)} | ({"baseline": (
        args.baseline, args.baseline_table or args.table)} if args.baseline else {})
    runs: dict[str, list[dict]] = {k: [] for k in sides}
    for r in range(args.rounds):
        for name, (checkout, table) in (sides.items() if r % 2 == 0
                                        else reversed(sides.items())):
            runs[name].append(run_child(checkout, table, args.repeat, args.cpu_clock))
    print(f"{args.rounds} rounds, alternating; load average {os.getloadavg()[0]:.1f}; "
          f"clock: {'thread CPU time' if args.cpu_clock else 'wall'}")

    def per_gear(name, key):  # median over rounds of each gear, then over gears
        by_gear = [statistics.median(run[key][i] for run in runs[name]) for i in range(8)]
        return statistics.median(by_gear), statistics.fmean(by_gear)

    def scalar(name, key):
        return statistics.median(run[key] for run in runs[name])

    rows = [("table point, 2250 rpm, 90 °C (median / mean over G1–G8)", "table_point_warm",
             1e6, "µs"),
            ("table point, 800 rpm, 20 °C", "table_point_cold", 1e6, "µs"),
            ("spin losses alone, one point, 2250 rpm, 90 °C", "spin_point_warm", 1e6, "µs"),
            ("spin losses alone, one point, 800 rpm, 20 °C", "spin_point_cold", 1e6, "µs"),
            ("table point, load-dependent scope, 2250 rpm, 90 °C", "table_point_load_dependent",
             1e6, "µs"),
            ("TableEvaluator.evaluate, batch of one, 2250 rpm, 90 °C", "table_batch_of_one",
             1e6, "µs"),
            ("ExactEvaluator.evaluate, batch of one, 2250 rpm, 90 °C", "exact_batch_of_one",
             1e3, "ms"),
            ("exact point, 2250 rpm, 90 °C", "exact_point_warm", 1e3, "ms")]
    for label, key, scale, unit in rows:
        cells = []
        for name in runs:
            med, mean = per_gear(name, key)
            cells.append(f"{name} {med * scale:.1f} / {mean * scale:.1f} {unit}")
        print(f"{label}: " + "; ".join(cells))
    for label, key in (("table batch of 1000, per point", "table_batch_1000"),
                       ("spin losses alone, batch of 1000, per point", "spin_batch_1000")):
        print(f"{label}: " + "; ".join(f"{name} {scalar(name, key) / 1000 * 1e6:.2f} µs"
                                      for name in runs))
    for name in runs:
        exact_ms = per_gear(name, "exact_point_warm")
        table_us = per_gear(name, "table_point_warm")
        print(f"{name}: exact / table point (means over gears) "
              f"{exact_ms[1] / table_us[1]:.0f}×, (medians) {exact_ms[0] / table_us[0]:.0f}×; "
              f"points answered by {runs[name][0]['table_point_evaluators']}, batch by "
              f"{runs[name][0]['batch_evaluators']}, {runs[name][0]['batch_valid']} valid")


if __name__ == "__main__":
    main()
