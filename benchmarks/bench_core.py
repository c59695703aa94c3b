"""Core performance, each figure a ratio measured in one run (medians of repeats):

1. one converged exact point per forward gear, this checkout vs the previous solver (commit
   80e258d, run from a temporary ``git worktree`` in a child process with the same timing
   script, benchmarks/time_solver_settings.py; removed afterwards). Like for like: both sides
   with the previous solver's model, loss allocation "paper" and scope "load-dependent" (the
   paper's); per-point means over the same gears. This checkout's defaults (allocation
   "carrier", scope "total": with the load-independent losses) are timed separately, labelled.
2. one point from the loss table (``TableEvaluator.evaluate_point``) vs the exact solver
   (``TransmissionModel.solve``), same gears, point and settings (paper/load-dependent, then the
   defaults); and vectorised (``evaluate``).
3. an 8 × 32 × 32 map (all forward gears, paper/load-dependent): previous exact, exact, table.
4. the vectorised mesh loss vs a per-contact-point loop that calls the same numpy physics
   functions on scalars (benchmarks/naive_loop.py: a numpy-scalar loop, not plain ``math``).

The loss table comes from the user's cache (built and timed here if missing).
Run: ``make benchmark`` (or ``.venv/bin/python benchmarks/bench_core.py``). The machine may be
shared: compare ratios, not absolute times.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from naive_loop import mesh_loss_loop  # noqa: E402
from time_solver import median_time  # noqa: E402

from gearloss_core.evaluation import tablecache  # noqa: E402
from gearloss_core.chain import TransmissionModel  # noqa: E402

RPM = math.pi / 30
PREVIOUS = "80e258d"  #: the solver before issue 9
REPEAT, MAP_REPEAT = 30, 3


#: (loss allocation, scope) of the like-for-like comparison: the previous solver's model
PAPER = ("paper", "load-dependent")
DEFAULTS = ("carrier", "total")  #: this checkout's defaults (DEFAULT_LOSS_ALLOCATION, scope)


def time_checkout(path: Path, settings=PAPER, map_repeat: int = MAP_REPEAT) -> dict:
    env = dict(os.environ, PYTHONPATH=str(path))
    out = subprocess.run([sys.executable, str(HERE / "time_solver_settings.py"), str(REPEAT),
                          str(map_repeat), *settings], env=env, cwd=path, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def previous_solver() -> dict | None:
    with tempfile.TemporaryDirectory(prefix="gearloss-prev-") as tmp:
        wt = Path(tmp) / "wt"
        r = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt),
                            PREVIOUS], capture_output=True, text=True)
        if r.returncode:
            print(f"   (previous solver unavailable: {r.stderr.strip()})")
            return None
        try:
            return time_checkout(wt)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                           capture_output=True)


def table_model(settings) -> TransmissionModel:
    allocation, scope = settings
    model = TransmissionModel(None, "ehl", evaluator="table", loss_allocation=allocation,
                              scope=scope)
    path = tablecache.table_path(model)
    built = not path.is_file()
    t0 = time.perf_counter()
    table = model.evaluator.table
    t_build = time.perf_counter() - t0
    print(f"loss table, allocation {allocation!r}, scope {scope!r}: {path} "
          f"({path.stat().st_size / 1e6:.1f} MB)"
          + (f": built here in {t_build:.0f} s" if built else ""))
    print(table.describe())
    return model


def table_vs_exact(model, gears, label: str) -> None:
    """One point from the table vs the exact solve of the same model (same settings)."""
    print(f"   {label}:")
    ev = model.evaluator
    tab_pts = {g: median_time(lambda: ev.evaluate_point(g, 2250 * RPM, 150.0, 90.0), REPEAT)
               for g in gears}
    assert all(ev.evaluate_point(g, 2250 * RPM, 150.0, 90.0).evaluator == "table"
               for g in gears)
    ex_pts = {g: median_time(lambda: model.solve(g, 2250 * RPM, 150.0, oil_temperature_c=90.0),
                             REPEAT) for g in gears}
    for g in gears:
        print(f"     G{g}: table {tab_pts[g] * 1e6:7.1f} µs, exact {ex_pts[g] * 1e3:6.2f} ms "
              f"({ex_pts[g] / tab_pts[g]:5.0f}×)")
    mt, me = np.mean(list(tab_pts.values())), np.mean(list(ex_pts.values()))
    print(f"     mean over forward gears: table {mt * 1e6:.1f} µs, exact {me * 1e3:.2f} ms: "
          f"{me / mt:.0f}×")


def main() -> int:
    model = table_model(PAPER)
    defaults = table_model(DEFAULTS)
    gears = list(model.transmission.forward_gears)

    print(f"\n1) one converged exact point (150 N·m, 2250 rpm, 90 °C), median of {REPEAT}, "
          f"previous solver ({PREVIOUS}) and this one in child processes of this run; like for "
          f"like: allocation {PAPER[0]!r}, scope {PAPER[1]!r} on both sides:")
    old = previous_solver()
    new = time_checkout(ROOT)
    now_defaults = time_checkout(ROOT, DEFAULTS, map_repeat=0)
    print(f"   {'gear':>4} {'previous ms':>12} {'now ms':>8} {'speed-up':>9} "
          f"{'now, defaults ms':>17}")
    for g in gears:
        o = old["point_s"][str(g)] if old else float("nan")
        n = new["point_s"][str(g)]
        d = now_defaults["point_s"][str(g)]
        print(f"   G{g:>3} {o * 1e3:12.2f} {n * 1e3:8.2f} {o / n:9.1f} {d * 1e3:17.2f}")
    new_pts = [new["point_s"][str(g)] for g in gears]
    old_pts = [old["point_s"][str(g)] for g in gears] if old else [float("nan")] * len(gears)
    def_pts = [now_defaults["point_s"][str(g)] for g in gears]
    print(f"   like for like, median over forward gears: previous "
          f"{statistics.median(old_pts) * 1e3:.2f} ms, now {statistics.median(new_pts) * 1e3:.2f}"
          f" ms; mean {np.mean(old_pts) * 1e3:.2f} -> {np.mean(new_pts) * 1e3:.2f} ms = "
          f"{np.mean(old_pts) / np.mean(new_pts):.1f}× faster")
    print(f"   this checkout's defaults (allocation {DEFAULTS[0]!r}, scope {DEFAULTS[1]!r}, "
          f"with the load-independent losses; not comparable with the previous solver): "
          f"median {statistics.median(def_pts) * 1e3:.2f} ms, mean {np.mean(def_pts) * 1e3:.2f}"
          f" ms")

    print(f"\n2) one point from the table vs exact (same gears, same point, same settings, "
          f"median of {REPEAT}):")
    table_vs_exact(model, gears, f"allocation {PAPER[0]!r}, scope {PAPER[1]!r}")
    table_vs_exact(defaults, gears, f"defaults: allocation {DEFAULTS[0]!r}, scope "
                                    f"{DEFAULTS[1]!r}")
    ev = model.evaluator
    rng = np.random.default_rng(0)
    n = 1000
    w, t, c = rng.uniform(500, 5000, n) * RPM, rng.uniform(20, 450, n), rng.uniform(40, 110, n)
    g_arr = rng.choice(gears, n)
    t_vec = median_time(lambda: ev.evaluate(g_arr, w, t, c), 10)
    print(f"   vectorised table ({PAPER[0]!r}, {PAPER[1]!r}), {n} samples over all forward "
          f"gears: {t_vec / n * 1e6:.2f} µs per sample")

    print(f"\n3) 8 gears × 32 × 32 map (750–4500 rpm × 75–450 N·m, 90 °C; allocation "
          f"{PAPER[0]!r}, scope {PAPER[1]!r}), median of {MAP_REPEAT}:")
    speeds, torques = np.linspace(750, 4500, 32) * RPM, np.linspace(75, 450, 32)
    t_tab = median_time(lambda: [model.loss_map(g, speeds, torques) for g in gears], MAP_REPEAT,
                        warmup=1)
    prev_map = old["map_s"] if old else float("nan")
    print(f"   previous exact {prev_map:.2f} s, exact {new['map_s']:.2f} s "
          f"({prev_map / new['map_s']:.1f}×), table {t_tab * 1e3:.1f} ms "
          f"({new['map_s'] / t_tab:.0f}× the exact map)")

    print("\n4) mesh losses of G5 (8 meshes) at 16 points: vectorised vs per-contact loop "
          "(numpy functions called on scalars)")
    res = model.solve(5, np.linspace(1000, 4000, 16) * RPM, np.linspace(100, 400, 16))
    meshes = [(st, m) for st in model.transmission.stages for m in st.meshes]
    from gearloss_core.losses.lossmodel import MeshOperatingState

    states = []
    for st, mesh in meshes:
        mr = res.stages[model.transmission.stages.index(st)].meshes[mesh.kind]
        states.append((mesh, MeshOperatingState(mr.relative_speed_a, mr.relative_speed_a,
                                                mr.torque_a, mr.tangential_force,
                                                res.oil_temperature_c)))
    lm = model.loss_model
    t_vec = median_time(lambda: [lm.mesh_loss(m, s) for m, s in states], 20)

    def loop():
        for m, s in states:
            for i in range(s.omega_a.size):
                mesh_loss_loop(lm, m, float(s.omega_a[i]), float(s.tangential_force[i]),
                               float(s.oil_temperature_c[i]))

    t_loop = median_time(loop, 1, warmup=0)
    print(f"   vectorised {t_vec * 1e3:.2f} ms, loop {t_loop:.2f} s: speed-up {t_loop / t_vec:.0f}×")
    return 0


if __name__ == "__main__":
    sys.exit(main())
