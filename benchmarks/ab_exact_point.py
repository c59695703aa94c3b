"""A/B timing of one converged exact point per forward gear and of the 8 × 32 × 32 map, for two
checkouts in one run, alternating (needs two checkouts, so ``make benchmark``, which runs
``bench_*.py``, does not run it).

    PYTHONPATH=. .venv/bin/python benchmarks/ab_exact_point.py --baseline /path/to/old/checkout \\
        [--rounds 3] [--repeat 15] [--map-repeat 0] [--settings paper load-dependent]

Each round runs this checkout's benchmarks/time_solver_settings.py once per checkout (the same
timing script on both sides, the checkout first on ``sys.path``: like for like), the order of
the two alternating between rounds. Per gear, the figure is the median over rounds of the
child's median of repeats; "median over gears" is the median of those. The machine may be
shared: compare the ratios, not the absolute times.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run_child(checkout: str, repeat: int, map_repeat: int, settings: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=checkout)
    out = subprocess.run([sys.executable, str(HERE / "time_solver_settings.py"), str(repeat),
                          str(map_repeat), *settings], env=env, cwd=checkout,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", required=True, help="checkout of the previous code")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--map-repeat", type=int, default=0, help="0: no map")
    ap.add_argument("--settings", nargs=2, default=["paper", "load-dependent"],
                    metavar=("ALLOCATION", "SCOPE"))
    args = ap.parse_args()
    sides = {"baseline": args.baseline, "now": str(HERE.parent)}
    runs: dict[str, list[dict]] = {k: [] for k in sides}
    for r in range(args.rounds):
        for name, checkout in (sides.items() if r % 2 == 0 else reversed(sides.items())):
            runs[name].append(run_child(checkout, args.repeat, args.map_repeat, args.settings))
    print(f"settings {args.settings[0]}/{args.settings[1]}: {args.rounds} rounds × "
          f"{args.repeat} repeats, alternating; load average {os.getloadavg()[0]:.1f}")
    gears = list(runs["now"][0]["point_s"])
    per_gear = {name: {g: statistics.median(run["point_s"][g] for run in runs[name])
                       for g in gears} for name in sides}
    for g in gears:
        b, n = per_gear["baseline"][g], per_gear["now"][g]
        print(f"  G{g}: baseline {b * 1e3:.3f} ms, now {n * 1e3:.3f} ms, ratio {b / n:.2f}")
    med = {name: statistics.median(per_gear[name].values()) for name in sides}
    print(f"  median over gears: baseline {med['baseline'] * 1e3:.3f} ms, now "
          f"{med['now'] * 1e3:.3f} ms, ratio {med['baseline'] / med['now']:.2f}")
    if args.map_repeat:
        maps = {name: statistics.median(run["map_s"] for run in runs[name]) for name in sides}
        print(f"  8 × 32 × 32 map: baseline {maps['baseline']:.3f} s, now {maps['now']:.3f} s, "
              f"ratio {maps['baseline'] / maps['now']:.2f}")


if __name__ == "__main__":
    main()
