"""Fleet analysis: many bags through the offline analyzer, in parallel on Dask.

``gearloss analyze BAG... --out DIR`` with more than one bag (globs, a directory of bags, or a
list file with one path per line) analyses each bag into ``DIR/bags/<name>/`` (the single-bag
outputs: losses/, summary.json, cycle.png; losses.csv with ``--csv``) and writes
``DIR/fleet.parquet`` (pyarrow) and ``DIR/fleet.csv``: one row per bag with its duration,
energies per component, efficiencies, time per gear, anomalies and health verdict — or its
error: a bag that fails is a row with ``ok`` false and the error text, and does not stop the
others.

Parallel on a Dask local cluster by default (``--workers N`` processes, one thread each, bound to
the loopback interface, no dashboard) or on an existing cluster (``--scheduler ADDRESS``);
``--workers 0`` runs serially in this process. Each bag is one task; every task builds the same
model from the same options, so the table does not depend on where or in which order the bags
ran (wall times, kept in their own columns, aside).

``gearloss fleet summary DIR`` prints the fleet (energy per component, loss per hour and per
bag, worst bags) and plots it (``fleet.png``).
"""

from __future__ import annotations

import glob
import json
import math
import sys
import time
from pathlib import Path

from gearloss_core import cli
from gearloss_core.extras import require
from gearloss_core.outputs import atomic_output_dir, check_output_dir

from . import analyze as an

#: Columns of the fleet table that depend on the machine, not on the data.
TIMING_COLUMNS = ("wall_time_s",)
#: Options of `gearloss analyze` that select the model (rebuilt in every worker).
MODEL_OPTIONS = ("transmission", "model", "calibration", "roughness_um", "loss_allocation",
                 "scope", "evaluator")


def is_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix == ".mcap"


def fleet_list_file(path: Path) -> bool:
    """A list file of a fleet: ``.txt``/``.list`` whose lines (``#`` comments aside) all name
    existing paths (relative to the file); any other file is taken as a bag (and refused)."""
    if not (path.is_file() and path.suffix in (".txt", ".list")):
        return False
    try:
        lines = [ln.split("#", 1)[0].strip() for ln in
                 path.read_text(encoding="utf-8").splitlines()]
    except (OSError, UnicodeDecodeError):
        return False
    lines = [ln for ln in lines if ln]
    return bool(lines) and all((path.parent / ln).exists() for ln in lines)


def expand_bags(items) -> list[Path]:
    """Bags named by paths, globs, directories of bags and list files (``.txt``/``.list``: one
    path per line, ``#`` comments; relative to the list file). In the given order, duplicates
    dropped; a name that matches nothing is an error."""
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if any(c in item for c in "*?[") and not p.exists():
            hits = sorted(Path(h) for h in glob.glob(item))
            if not hits:
                raise ValueError(f"{item}: no bag matches")
            out += [h for h in hits if is_bag(h)] or hits
        elif p.is_file() and p.suffix in (".txt", ".list"):
            for line in p.read_text(encoding="utf-8").splitlines():
                line = line.split("#", 1)[0].strip()
                if line:
                    q = Path(line)
                    out.append(q if q.is_absolute() else p.parent / q)
        elif p.is_dir() and not is_bag(p):
            inner = sorted(q for q in p.iterdir() if is_bag(q))
            if not inner:
                raise ValueError(f"{p}: neither a bag nor a directory of bags")
            out += inner
        else:
            out.append(p)
    seen, uniq = set(), []
    for p in out:
        k = str(p.resolve()) if p.exists() else str(p)
        if k not in seen:
            seen.add(k)
            uniq.append(p)
    if not uniq:
        raise ValueError("no bags given")
    return uniq


def output_names(bags: list[Path]) -> list[str]:
    """A unique output directory name per bag (its name; a numeric prefix on collisions)."""
    names = [b.stem if b.suffix == ".mcap" else b.name for b in bags]
    dup = {n for n in names if names.count(n) > 1}
    return [f"{i:04d}_{n}" if n in dup else n for i, n in enumerate(names)]


_MODEL_CACHE: dict = {}


def _model(options: dict):
    """The model of the options, built once per worker process."""
    key = json.dumps(options, sort_keys=True, default=str)
    if key not in _MODEL_CACHE:
        import argparse

        _MODEL_CACHE[key] = cli.build_model(argparse.Namespace(**options),
                                            evaluator=options.get("evaluator") or "exact")
    return _MODEL_CACHE[key]


def analyze_one(bag: str, out: str, model_options: dict, analyze_options: dict) -> dict:
    """Analyse one bag into ``out``; the fleet row (never raises for a bad bag)."""
    t0 = time.perf_counter()
    row = {"bag": str(bag), "name": Path(out).name, "ok": False, "error": ""}
    try:
        model = _model(model_options)
        opts = dict(analyze_options)
        if opts.get("limits") is not None:
            import dataclasses

            opts["limits"] = dataclasses.replace(model.limits, **opts["limits"])
        sm = an.analyze(bag, out, model=model, plot=False, progress=False, **opts)
        row.update(fleet_row(sm))
        row["ok"] = True
    except Exception as exc:  # noqa: BLE001  a failing bag is a row with its error
        msg = cli.error_message(exc) or f"{type(exc).__name__}: {exc}"
        row["error"] = msg.splitlines()[0][:500] if msg else type(exc).__name__
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def fleet_row(sm: dict) -> dict:
    """The fleet table's columns from one bag's summary."""
    h = sm.get("health", {})
    row = {"duration_s": sm["duration_s"], "samples": sm["samples"],
           "valid_samples": sm["valid_samples"],
           "energy_in_j": sm["energy_in_j"], "energy_out_j": sm["energy_out_j"],
           "energy_loss_j": sm["energy_loss_j"], "energy_mesh_j": sm["energy_mesh_j"],
           "energy_bearings_j": sm["energy_bearings_j"],
           "energy_sliding_j": sm["energy_sliding_j"], "energy_rolling_j": sm["energy_rolling_j"],
           "energy_load_independent_j": sm["energy_load_independent_j"],
           "energy_clutch_drag_j": sm["energy_clutch_drag_j"],
           "energy_bearing_no_load_j": sm["energy_bearing_no_load_j"],
           "energy_seals_j": sm["energy_seals_j"],
           "cycle_efficiency": _num(sm["cycle_efficiency"]),
           "drive_efficiency": _num(sm["drive_efficiency"]),
           "time_per_gear_json": json.dumps(sm["time_per_gear_s"], sort_keys=True),
           "anomalies_json": json.dumps(sm["anomalies"], sort_keys=True, default=float),
           "anomaly_count": int(sum(v for k, v in sm["anomalies"].items()
                                    if isinstance(v, int) and not isinstance(v, bool)
                                    and k != "max_gap_s")),
           "health_verdict": h.get("verdict", "not measured"),
           "health_first_warn_s": _num(h.get("first_warn_s")),
           "health_first_error_s": _num(h.get("first_error_s")),
           "health_alarms": int(h.get("alarms", 0) or 0),
           "health_mean_residual_w": _num(h.get("mean_residual_w"))}
    for name, e in sm["energy_per_stage_j"].items():
        row[f"energy_stage_{name}_j"] = e["total_j"]
    for g, v in sm["time_per_gear_s"].items():
        row[f"time_gear_{g.replace(' ', '_')}_s"] = v
    return row


def _num(v) -> float:
    return math.nan if v is None else float(v)


def run_fleet(bags: list[Path], out, *, model_options: dict, analyze_options: dict | None = None,
              workers: int = 2, scheduler: str | None = None, force: bool = False,
              progress: bool = False) -> list[dict]:
    """Analyse ``bags`` into ``out`` (see the module notes); returns the rows in bag order."""
    analyze_options = dict(analyze_options or {})
    out = Path(out)
    check_output_dir(out, force=force, inputs=bags)
    names = output_names(bags)
    if workers < 0:
        raise ValueError(f"--workers must be >= 0, got {workers}")
    with atomic_output_dir(out, force=force, inputs=bags, command="analyze") as stage:
        (stage / "bags").mkdir()
        targets = [str(stage / "bags" / n) for n in names]
        bar = an.Progress(len(bags), progress, "bags")
        rows: list = [None] * len(bags)
        if scheduler is None and workers == 0:
            for i, (b, t) in enumerate(zip(bags, targets)):
                rows[i] = analyze_one(str(b), t, model_options, analyze_options)
                bar.update(1)
        else:
            distributed = require("distributed", "fleet analysis on Dask")
            cluster = None
            if scheduler is None:
                cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                                   processes=True, host="127.0.0.1",
                                                   dashboard_address=None)
            try:
                with distributed.Client(cluster if cluster is not None else scheduler) as client:
                    futs = [client.submit(analyze_one, str(b), t, model_options,
                                          analyze_options, key=f"gearloss-bag-{i}-{names[i]}",
                                          pure=False)
                            for i, (b, t) in enumerate(zip(bags, targets))]
                    index = {f.key: i for i, f in enumerate(futs)}
                    for fut in distributed.as_completed(futs):
                        i = index[fut.key]
                        try:
                            rows[i] = fut.result()
                        except Exception as exc:  # noqa: BLE001  a lost worker etc.
                            rows[i] = {"bag": str(bags[i]), "name": names[i], "ok": False,
                                       "error": f"task failed: {type(exc).__name__}: {exc}"}
                        bar.update(1)
            finally:
                if cluster is not None:
                    cluster.close()
        bar.close()
        for r in rows:  # per-bag outputs were written inside the staging dir: record final paths
            r["output"] = f"bags/{r['name']}" if r.get("ok") else ""
        write_table(rows, stage)
    return rows


def write_table(rows: list[dict], directory: Path) -> None:
    """fleet.parquet (pyarrow) and fleet.csv: the union of the rows' columns, in a fixed order."""
    pa = require("pyarrow", "the fleet table")
    import pyarrow.parquet as pq

    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    fixed = ["bag", "name", "ok", "error", "output"]
    cols = fixed + sorted(c for c in cols if c not in fixed)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if c in ("ok",):
            data[c] = pa.array([bool(v) for v in vals])
        elif all(v is None or isinstance(v, str) for v in vals):
            data[c] = pa.array(["" if v is None else v for v in vals], pa.string())
        else:
            data[c] = pa.array([math.nan if v is None else float(v) for v in vals], pa.float64())
    table = pa.table(data)
    pq.write_table(table, directory / "fleet.parquet")
    import csv

    with open(directory / "fleet.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])


def read_table(directory) -> list[dict]:
    pq = require("pyarrow.parquet", "the fleet table")
    path = Path(directory) / "fleet.parquet"
    if not path.is_file():
        raise ValueError(f"{directory}: no fleet.parquet (run `gearloss analyze BAG... --out "
                         f"DIR` with several bags first)")
    return pq.read_table(path).to_pylist()


def format_fleet(rows: list[dict], worst: int = 5) -> str:
    ok = [r for r in rows if r["ok"]]
    failed = [r for r in rows if not r["ok"]]
    hours = sum(r["duration_s"] for r in ok) / 3600.0
    lines = [f"{len(rows)} bags: {len(ok)} analysed, {len(failed)} failed; "
             f"{hours * 3600:.1f} s of driving"]
    comps = [("meshes", "energy_mesh_j"), ("planet bearings", "energy_bearings_j"),
             ("clutch/brake drag", "energy_clutch_drag_j"),
             ("bearing no-load", "energy_bearing_no_load_j"), ("seals", "energy_seals_j"),
             ("total", "energy_loss_j")]
    lines.append("energy per component (kJ, and W on average):")
    for label, key in comps:
        e = sum(r[key] for r in ok)
        lines.append(f"  {label:20s} {e / 1e3:10.2f} kJ  {e / (hours * 3600) if hours else 0:8.1f}"
                     f" W")
    lines.append(f"{'bag':28s} {'dur s':>7s} {'loss kJ':>8s} {'loss W':>8s} {'eff %':>7s} "
                 f"health")
    for r in rows:
        if r["ok"]:
            eff = r["cycle_efficiency"]
            lines.append(f"{r['name'][:28]:28s} {r['duration_s']:7.1f} "
                         f"{r['energy_loss_j'] / 1e3:8.2f} "
                         f"{r['energy_loss_j'] / max(r['duration_s'], 1e-9):8.1f} "
                         f"{eff * 100 if math.isfinite(eff) else math.nan:7.2f} "
                         f"{r['health_verdict']}")
        else:
            lines.append(f"{r['name'][:28]:28s} FAILED: {r['error']}")
    by_loss = sorted(ok, key=lambda r: -r["energy_loss_j"] / max(r["duration_s"], 1e-9))
    lines.append("worst bags by mean loss: " + ", ".join(
        f"{r['name']} ({r['energy_loss_j'] / max(r['duration_s'], 1e-9):.0f} W)"
        for r in by_loss[:worst]))
    alarms = [r["name"] for r in ok if r["health_verdict"] in ("WARN", "ERROR")]
    lines.append("health alarms: " + (", ".join(alarms) if alarms else "none"))
    return "\n".join(lines)


def plot_fleet(rows: list[dict], path) -> Path:
    require("matplotlib", "fleet.png")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = [r for r in rows if r["ok"]]
    keys = [("meshes", "energy_mesh_j"), ("planet bearings", "energy_bearings_j"),
            ("drag/seals", "energy_load_independent_j")]
    fig, ax = plt.subplots(figsize=(max(5, 0.5 * len(ok) + 2), 4))
    x = np.arange(len(ok))
    bottom = np.zeros(len(ok))
    for label, k in keys:
        v = np.array([r[k] / max(r["duration_s"], 1e-9) for r in ok])
        ax.bar(x, v, bottom=bottom, label=label)
        bottom += v
    ax.set_xticks(x, [r["name"] for r in ok], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("mean loss, W")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def cmd_fleet_summary(args) -> int:
    rows = read_table(args.dir)
    print(format_fleet(rows))
    if not args.no_plot:
        print(f"plot: {plot_fleet(rows, Path(args.dir) / 'fleet.png')}")
    return 0


def cmd_analyze_many(args, bags: list[Path]) -> int:
    model_options = {k: getattr(args, k, None) for k in MODEL_OPTIONS}
    progress = (not args.quiet) and sys.stderr.isatty()
    timeouts = an.Timeouts(gear_timeout_s=args.gear_timeout_s,
                           oil_temperature_timeout_s=args.oil_temperature_timeout_s)
    lim = an.limits_from_args(args, _model(model_options))
    # the loss table is loaded (or built, once) here, before the workers start
    _model(model_options).evaluator
    base = _model(model_options).limits
    import dataclasses

    narrowed = {k: v for k, v in dataclasses.asdict(lim).items()
                if v != getattr(base, k)}
    opts = dict(joint_name=args.joint_name, sync=args.sync, start_s=args.start,
                duration_s=args.duration, chunk=args.chunk, timeouts=timeouts,
                limits=narrowed or None, max_gap_s=args.max_gap_s,
                default_oil_temperature_c=args.default_oil_temp_c,
                output_joint=args.output_joint, health_params=an.health_params_from_args(args),
                write_csv=getattr(args, "csv", False))
    rows = run_fleet(bags, args.out, model_options=model_options, analyze_options=opts,
                     workers=args.workers, scheduler=args.scheduler, force=args.force,
                     progress=progress)
    print(format_fleet(rows))
    print(f"-> {Path(args.out)}/ (fleet.parquet, fleet.csv, bags/<name>/)")
    return 0 if all(r["ok"] for r in rows) else 1


def register(sub, add_common) -> None:
    p = sub.add_parser("fleet", help="fleet tables written by `gearloss analyze BAG... --out`")
    fsub = p.add_subparsers(dest="fleet_command", required=True)
    s = fsub.add_parser("summary", help="print and plot a fleet table")
    s.add_argument("dir", help="the --out directory of a fleet analysis")
    s.add_argument("--no-plot", action="store_true", help="do not write fleet.png")
    s.set_defaults(func=cmd_fleet_summary)


cli._EXTRA_COMMANDS.append(register)
