"""``gearloss map`` (loss maps, paper Fig. 3) and ``gearloss breakdown`` (paper Fig. 4)."""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

import numpy as np

from .. import cli
from ..analysis import exports
from .._version import __version__
from ..chain import LossMap
from ..extras import require
from ..outputs import atomic_output_dir
from ..gearbox.transmission_data import gear_label, parse_gear

from ..units import RPM


#: Default ``--max-points`` of ``gearloss map`` (grid points summed over all gears). Output is
#: streamed (memory does not grow with the grid); the limit bounds the run time (about 0.1–1 ms
#: per point vectorised, model dependent) and refuses a grid typed by mistake.
DEFAULT_MAX_MAP_POINTS = 200_000
#: Points solved per block while streaming a map (bounds the memory of one solve).
MAP_BLOCK_POINTS = 2048


def range_size(text: str) -> int:
    """Number of values of a ``LO:HI:N`` or ``V1,V2,...`` range, without building it."""
    try:
        if ":" in text:
            lo, hi, count = text.split(":")
            n = int(count)
            if n < 1:
                raise ValueError
            return n
        return len(text.split(","))
    except ValueError:
        raise ValueError(f"cannot read range {text!r}: use LO:HI:N or V1,V2,...") from None


def parse_range(text: str) -> np.ndarray:
    """``"750:4500:16"`` -> 16 values from 750 to 4500; ``"750,1500"`` -> those values."""
    n = range_size(text)
    try:
        if ":" in text:
            lo, hi, _ = text.split(":")
            vals = np.linspace(float(lo), float(hi), n)
        else:
            vals = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ValueError(f"cannot read range {text!r}: use LO:HI:N or V1,V2,...") from None
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"range {text!r}: values must be finite numbers")
    return vals


def parse_gears(text: str | None, default: tuple[int, ...], known) -> list[int | str]:
    """Gears of ``--gears`` (default ``default``); every one must exist, none twice."""
    if not text:
        return list(default)
    gears = [parse_gear(g) for g in text.split(",")]
    for g in gears:
        if g not in known:
            raise ValueError(f"--gears: unknown gear {gear_label(g)} "
                             f"(known: {', '.join(gear_label(k) for k in sorted(known))})")
    if len(set(gears)) != len(gears):
        raise ValueError(f"--gears {text!r}: a gear is listed twice")
    return gears


MAP_COLUMNS = ["gear", "input_speed_rpm", "input_torque_nm", "total_loss_w", "mesh_loss_w",
               "bearing_loss_w", "efficiency", "load_independent_loss_w", "clutch_drag_loss_w",
               "status", "reason", "evaluator"]


def write_map_rows(writer, lm) -> None:
    """CSV rows of a (block of a) loss map; points outside the limits are NaN with their status."""
    status = lm.status if lm.status is not None else np.zeros(lm.total_loss.shape, np.uint8)
    reason = lm.result.reason.reshape(lm.total_loss.shape) if lm.result is not None and \
        lm.result.reason is not None else np.full(lm.total_loss.shape, "ok", dtype=object)
    shape = lm.total_loss.shape
    spin = lm.result.load_independent_loss.reshape(shape)
    drag = lm.result.clutch_drag_loss.reshape(shape)
    source = lm.result.evaluator.reshape(shape)
    for i, ws in enumerate(lm.input_speeds):
        for j, tq in enumerate(lm.input_torques):
            writer.writerow([gear_label(lm.gear), f"{ws / RPM:.6g}", f"{tq:.6g}",
                             f"{lm.total_loss[i, j]:.6g}", f"{lm.mesh_loss[i, j]:.6g}",
                             f"{lm.bearing_loss[i, j]:.6g}", f"{lm.efficiency[i, j]:.8g}",
                             f"{spin[i, j]:.6g}", f"{drag[i, j]:.6g}",
                             int(status[i, j]), reason[i, j], source[i, j]])


def _map_gear_streamed(model, gear, speeds, torques, oil_c, writer):
    """Loss map of one gear solved in blocks of speed rows, each written as it is done; returns
    the grid of total loss (for the summary and the plot), the number of NaN points and the
    evaluators that answered."""
    rows = max(1, MAP_BLOCK_POINTS // torques.size)
    total = np.empty((speeds.size, torques.size))
    bad = 0
    used: set[str] = set()
    for a in range(0, speeds.size, rows):
        lm = model.loss_map(gear, speeds[a:a + rows], torques, oil_temperature_c=oil_c)
        write_map_rows(writer, lm)
        total[a:a + rows] = lm.total_loss
        bad += int(np.count_nonzero(lm.status != 0))
        used |= lm.evaluators
    return LossMap(gear=gear, input_speeds=speeds, input_torques=torques, total_loss=total,
                   mesh_loss=None, bearing_loss=None, efficiency=None, result=None), bad, used


def _require_plot(args) -> None:
    if getattr(args, "plot", False):
        require("matplotlib", "--plot")


def cmd_map(args) -> int:
    model = cli.build_model(args, evaluator=args.evaluator)
    trans = model.transmission
    gears = parse_gears(args.gears, trans.forward_gears, trans.gears)
    ns, nt = range_size(args.speeds_rpm), range_size(args.torques_nm)
    points = len(gears) * ns * nt
    if args.max_points < 1:
        raise ValueError("--max-points must be at least 1")
    if points > args.max_points:
        raise ValueError(f"map of {len(gears)} gears x {ns} speeds x {nt} torques = {points:,} "
                         f"points exceeds --max-points {args.max_points:,}; use a coarser grid "
                         "or raise --max-points")
    speeds = parse_range(args.speeds_rpm) * RPM
    torques = parse_range(args.torques_nm)
    why = model.limits.oil_temperature_reason(args.oil_temp_c)  # one value for the whole map
    if why:
        raise ValueError(why)
    _require_plot(args)
    maps = []
    bad = 0
    evaluators: set[str] = set()
    t0 = time.perf_counter()
    with atomic_output_dir(args.out, force=args.force, command="map") as staging:
        for g in gears:
            if args.format == "csv":
                with open(staging / f"map_G{gear_label(g)}.csv", "w", newline="") as fh:
                    writer = csv.writer(fh)
                    writer.writerow(MAP_COLUMNS)
                    lm, nbad, used = _map_gear_streamed(model, g, speeds, torques,
                                                        args.oil_temp_c, writer)
            else:   # the exports need the whole map of the gear (all arrays)
                lm = model.loss_map(g, speeds, torques, oil_temperature_c=args.oil_temp_c)
                nbad, used = int(np.count_nonzero(lm.status != 0)), set(lm.evaluators)
                if args.format == "vtlm":
                    exports.write_vtlm(staging / f"map_G{gear_label(g)}.vtlm", lm, comments=[
                        f"gearloss {__version__}: {trans.name}, gear {gear_label(g)}, loss model "
                        f"{model.loss_model.name}, oil {args.oil_temp_c:g} degC"])
            maps.append(lm)
            bad += nbad
            evaluators |= used
        if args.format == "mat":
            exports.write_mat(staging / "loss_maps.mat", maps, oil_temperature_c=args.oil_temp_c,
                              loss_model=str(model.loss_model.name), transmission=trans.name)
        if args.plot:
            from ..analysis.plots import plot_loss_maps

            plot_loss_maps(maps, staging / "loss_maps.png",
                           title=f"{trans.name} — {model.loss_model.name}, "
                                 f"{args.oil_temp_c:g} °C oil")
    elapsed = time.perf_counter() - t0
    out = Path(args.out)
    used = sorted(evaluators)
    print(f"{len(gears)} gears × {speeds.size} speeds × {torques.size} torques "
          f"({model.loss_model.name}, {args.oil_temp_c:g} °C, evaluator "
          f"{'+'.join(used) or 'none'}) in {elapsed:.2f} s -> {out}/")
    if bad:
        print(f"note: {bad} of {points} points outside the operating limits or not converged: "
              "NaN, see the status and reason columns", file=sys.stderr)
    print(f"{'gear':>4} {'min W':>8} {'max W':>8} {'at max (rpm, N·m)':>20}")
    for lm in maps:
        if not np.isfinite(lm.total_loss).any():
            print(f"{gear_label(lm.gear):>4} {'n/a':>8} {'n/a':>8}")
            continue
        i, j = np.unravel_index(np.nanargmax(lm.total_loss), lm.total_loss.shape)
        print(f"{gear_label(lm.gear):>4} {np.nanmin(lm.total_loss):8.1f} "
              f"{lm.total_loss[i, j]:8.1f} {lm.input_speeds[i] / RPM:10.0f}, "
              f"{lm.input_torques[j]:7.0f}")
    if args.plot:
        print(f"plot: {out / 'loss_maps.png'}")
    return 0


def cmd_breakdown(args) -> int:
    model = cli.build_model(args)
    trans = model.transmission
    gears = parse_gears(args.gears, tuple(g for g in trans.forward_gears
                                          if abs(model.ratio(g) - 1.0) > 1e-9), trans.gears)
    _require_plot(args)
    # every point is solved (and refused, if outside the limits) before anything is written
    results = [model.solve(g, args.speed_rpm * RPM, args.torque_nm,
                           oil_temperature_c=args.oil_temp_c) for g in gears]
    with atomic_output_dir(args.out, force=args.force, command="breakdown") as staging:
        with open(staging / "breakdown.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            names = [st.name for st in results[0].stages]
            elements = sorted(model.transmission.shift_elements)
            w.writerow(["gear", "total_w", "mesh_w", "bearing_w", "external_mesh_w",
                        "internal_mesh_w"] + [f"{n}_w" for n in names]
                       + ["load_dependent_w", "load_independent_w", "clutch_drag_w",
                          "bearing_no_load_w", "seal_w"] + [f"drag_{e}_w" for e in elements])
            for r in results:
                drag = {e: (f"{r.spin.elements[e].power_w[0]:.6g}"
                            if r.spin is not None and e in r.spin.elements else "")
                        for e in elements}  # empty: engaged (or no drag data / paper scope)
                w.writerow([gear_label(r.gear)] + [f"{v:.6g}" for v in (
                    r.total_loss[0], r.mesh_loss[0], r.bearing_loss[0], r.external_mesh_loss[0],
                    r.internal_mesh_loss[0])]
                    + [f"{st.total_w[0]:.6g}" for st in r.stages]
                    + [f"{v:.6g}" for v in (r.load_dependent_loss[0], r.load_independent_loss[0],
                                            r.clutch_drag_loss[0], r.bearing_no_load_loss[0],
                                            r.seal_loss[0])]
                    + [drag[e] for e in elements])
        if args.plot:
            from ..analysis.plots import plot_breakdown

            plot_breakdown(results, staging / "breakdown.png",
                           title=f"{model.loss_model.name}: {args.torque_nm:g} N·m, "
                                 f"{args.speed_rpm:g} rpm, {args.oil_temp_c:g} °C")
    out = Path(args.out)
    print(f"breakdown at {args.torque_nm:g} N·m, {args.speed_rpm:g} rpm, {args.oil_temp_c:g} °C "
          f"-> {out / 'breakdown.csv'}")
    if args.plot:
        print(f"plot: {out / 'breakdown.png'}")
    return 0


def _add_output(p) -> None:
    p.add_argument("--out", required=True,
                   help="output directory: new or empty; written completely or not at all")
    p.add_argument("--force", action="store_true",
                   help="replace a previous result in --out (only a gearloss output directory)")


def register(sub, add_common) -> None:
    p = sub.add_parser("map", help="loss maps over input speed × torque (paper Fig. 3)")
    _add_output(p)
    p.add_argument("--gears", help="comma-separated gears (default: all forward)")
    p.add_argument("--format", choices=("csv", "vtlm", "mat"), default="csv",
                   help="csv: one CSV per gear; vtlm: one VECTO transmission loss map per gear "
                        "(needs negative torques, i.e. motoring points); mat: one MATLAB file "
                        "loss_maps.mat with all gears")
    p.add_argument("--speeds-rpm", default="750:4500:16", help="LO:HI:N or list, rpm")
    p.add_argument("--torques-nm", default="75:450:16", help="LO:HI:N or list, N·m")
    p.add_argument("--oil-temp-c", type=float, default=cli.PAPER_OIL_C,
                   help="oil temperature, °C")
    p.add_argument("--plot", action="store_true", help="also write loss_maps.png")
    p.add_argument("--evaluator", choices=("table", "exact"), default="table",
                   help="loss table (default; built and cached on first use, exact solver "
                        "outside its domain or for overridden parameters) or the exact solver")
    p.add_argument("--cache-dir", default=None,
                   help="loss table cache directory (default $GEARLOSS_CACHE_DIR or "
                        "$XDG_CACHE_HOME/gearloss)")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_MAP_POINTS,
                   help=f"refuse a map of more grid points, summed over gears (default "
                        f"{DEFAULT_MAX_MAP_POINTS})")
    add_common(p)
    p.set_defaults(func=cmd_map)

    p = sub.add_parser("breakdown", help="loss breakdown per gear at one point (paper Fig. 4)")
    _add_output(p)
    p.add_argument("--gears", help="comma-separated gears (default: forward, no direct drive)")
    p.add_argument("--speed-rpm", type=float, default=cli.PAPER_SPEED_RPM,
                   help="input speed, rpm")
    p.add_argument("--torque-nm", type=float, default=cli.PAPER_TORQUE_NM,
                   help="input torque, N·m")
    p.add_argument("--oil-temp-c", type=float, default=cli.PAPER_OIL_C,
                   help="oil temperature, °C")
    p.add_argument("--plot", action="store_true", help="also write breakdown.png")
    add_common(p)
    p.set_defaults(func=cmd_breakdown)


cli._EXTRA_COMMANDS.append(register)
