"""Convergence study of the loss-table grid (gearloss_core.evaluation.losstable): table vs exact solver at
random points for a few gears, for a series of grids.

    .venv/bin/python scripts/table_convergence.py [--gears 1,5,-1] [--points 400]

Prints, per grid, the nodes per table, the build time and the errors of the total loss
(|T| >= 5 N·m: max and p99; |T| < 5 N·m: max relative, max absolute) and the largest component
error relative to the point's total.

Study behind ``DEFAULT_GRID`` (gears 5 and R, drive and coast, 600 random points per gear with
5 % near standstill and 10 % at |T| < 5 N·m; 20–120 °C; "uniform/grading" = TableGrid fields):

| grid (uniform × uniform × ln η0, grading) | nodes per table | total, abs(T) ≥ 5: max / p99 | abs(T) < 5 | component |
|---|---|---|---|---|
| 24 × 24 × 9, 0.25 | 33 × 34 × 9 | 1.11 % / 0.50 % | 0.99 % | 0.39 % |
| 24 × 24 × 12, 0.25 | 33 × 34 × 12 | 1.11 % / 0.47 % | 0.96 % | 0.41 % |
| 20 × 20 × 9, 0.20 | 33 × 35 × 9 | 0.76 % / 0.52 % | 0.61 % | 0.31 % |
| 16 × 16 × 9, 0.15 | 37 × 38 × 9 | 0.51 % / 0.44 % | 0.43 % | 0.37 % |

The random points are met from 16 × 16 × 9 / 0.15 on: the error sits near the lower speed and
torque limits, where the losses are power laws (curved in √), so the geometric grading matters
more than the uniform count. The drive-cycle energies are the harder test (a systematic
interpolation bias does not average out over a cycle): with 16 × 16 × 9 the cold urban bag
(20–25 °C) missed by RS4 ring–planet sliding (−0.79 %), with 16 × 16 × 13 by −0.55 %; the default
20 × 20 × 13 / 0.15 (39 × 41 × 13 nodes) gives 0.46 % (urban), 0.26 % (highway) and 0.36 % (WLTC
excerpt) for the worst component, −0.15 % on the totals.

These figures are for the interpolation in √|T_I|. Since the torque coordinate is ln |T_I|
(gearloss_core.evaluation.losstable: the √ coordinate's curvature bias), the same default grid gives, in
scope "total" (the default configuration of tests/test_losstable.py): 2400 random points max
0.99 % / p99 0.22 % (was 1.00 % / 0.35 %); worst bag component urban RS4 sun–planet sliding
−0.39 % (was −0.63 %), highway 0.16 %, WLTC excerpt 0.21 %.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from gearloss_core.chain import TransmissionModel
from gearloss_core.evaluation.losstable import ComponentLayout, LossTable, TableDomain, TableGrid

RPM = math.pi / 30.0


def random_points(rng, n, domain: TableDomain):
    w = rng.uniform(0.0, domain.max_input_speed, n)
    w[: n // 20] = rng.uniform(domain.min_input_speed, 50 * RPM, n // 20)  # near standstill
    t = rng.uniform(-domain.max_coast_torque, domain.max_drive_torque, n)
    t[: n // 10] = rng.uniform(-5.0, 5.0, n // 10)  # near zero torque
    rng.shuffle(t)
    c = rng.uniform(domain.min_oil_temperature_c, domain.max_oil_temperature_c, n)
    return w, t, c


def errors(table: LossTable, model, gears, rng, n):
    layout = ComponentLayout.of(model.transmission)
    out = {"big": [], "small_rel": [], "small_abs": [], "comp": []}
    for g in gears:
        w, t, c = random_points(rng, n, table.domain)
        keep = table.covers(g, w, t, c)
        w, t, c = w[keep], t[keep], c[keep]
        res = model.solve(g, w, t, oil_temperature_c=c, raise_on_nonconvergence=False)
        ex, _ = layout.columns(res)
        tb, _ = table.interpolate(g, w, t, c)
        tot_ex, tot_tb = ex.sum(1), tb.sum(1)
        ok = tot_ex > 0
        rel = np.abs(tot_tb - tot_ex)[ok] / tot_ex[ok]
        big = np.abs(t[ok]) >= 5.0
        out["big"] += list(rel[big])
        out["small_rel"] += list(rel[~big])
        out["small_abs"] += list(np.abs(tot_tb - tot_ex)[ok][~big])
        out["comp"] += list((np.abs(tb - ex).max(1)[ok] / tot_ex[ok]))
    return {k: np.array(v) for k, v in out.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--gears", default="1,5,-1")
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--grids", default="16x16x7,24x24x11,32x32x15")
    ap.add_argument("--grading", type=float, default=0.25)
    args = ap.parse_args()
    gears = [int(g) for g in args.gears.split(",")]
    model = TransmissionModel(None, "ehl")
    for spec in args.grids.split(","):
        nx, ny, nz = (int(v) for v in spec.split("x"))
        grid = TableGrid(nx, ny, nz, args.grading)
        t0 = time.perf_counter()
        table = LossTable.build(model, grid=grid, gears=gears)
        dt = time.perf_counter() - t0
        tab = next(iter(table.tables.values()))
        e = errors(table, model, gears, np.random.default_rng(1), args.points)
        print(f"grid {spec} grading {args.grading}: {tab.x.size}x{tab.y.size}x{tab.z.size} nodes, "
              f"build {dt:.1f} s for {len(table.tables)} tables | total |T|>=5: max "
              f"{e['big'].max() * 100:.3f} % p99 {np.percentile(e['big'], 99) * 100:.3f} % | "
              f"|T|<5: max {e['small_rel'].max() * 100:.2f} % / {e['small_abs'].max():.2f} W | "
              f"component max {e['comp'].max() * 100:.3f} % of total", flush=True)


if __name__ == "__main__":
    main()
