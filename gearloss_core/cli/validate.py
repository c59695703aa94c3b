"""``gearloss validate``: every item the paper reports, paper value vs ours, plus cross-checks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import cli
from ..gearbox.transmission import load_transmission


def cmd_validate(args) -> int:
    from ..analysis.validation import per_gear_table, validate

    trans = load_transmission(args.transmission)
    rep = validate(args.model or cli.DEFAULT_LOSS_MODEL, trans,
                   loss_allocation=args.loss_allocation)
    if args.json:
        print(json.dumps(rep.to_dict(), indent=2, default=float))
    else:
        print(rep.table())
        print()
        print("per gear at 150 N·m, 2250 rpm (W; tot40 at 40 °C oil):")
        print(per_gear_table(rep))
        misses = [i.description for i in rep.items if i.agrees is False]
        print(f"\n{sum(i.agrees is True for i in rep.items)} agree, {len(misses)} miss"
              + (": " + "; ".join(misses) if misses else ""))
    return 0


def cmd_calibrate(args) -> int:
    """Fit the model to measured losses (``--data``; default the paper's two totals) and write
    the calibration file; ``--write`` (legacy) stores the regularised two-point fit as the
    ``ehl`` defaults."""
    from importlib import resources

    from ..analysis import calibration as cal

    trans = load_transmission(args.transmission)
    if args.write:
        res = cal.calibrate_default(trans)
        for k, v in res["parameters"].items():
            print(f"{k:28s} {v:.6g}")
        for g, v in res["totals_w"].items():
            print(f"G{g} total {v:.2f} W ({res['relative_error'][g] * 100:+.2f} %)")
        print(f"written: {cal.write_calibration(res)}")
        return 0
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not args.force:
        raise cal.CalibrationError(f"{out} exists (use --force to replace it)")
    if args.data is None:
        data_path = resources.files("gearloss_core").joinpath("data", cal.PAPER_TWO_POINT_CSV)
        print(f"data: the paper's two totals (bundled {cal.PAPER_TWO_POINT_CSV}: G2 465 W, "
              f"G7 129 W at 150 N·m, 2250 rpm, 90 °C)")
    else:
        data_path = args.data
    data = cal.read_calibration_data(data_path, input_joint=args.input_joint,
                                     output_joint=args.output_joint, every=args.every,
                                     transmission=trans)
    names = [n.strip() for n in args.params.split(",") if n.strip()] if args.params else None
    kfold = args.kfold if args.kfold is not None else (5 if len(data) >= 10 else 0)
    res = cal.calibrate_to_data(data, names, model=args.model, transmission=trans,
                                loss=args.loss, f_scale=args.f_scale, kfold=kfold,
                                bootstrap=args.bootstrap, prior_weight=args.prior_weight,
                                seed=args.seed, scope=args.scope)
    if args.json:
        print(json.dumps({k: v for k, v in res.items()
                          if k not in ("measured_w", "predicted_w", "gear")},
                         indent=2, default=_json_default))
    else:
        print(format_calibration(res))
    if out is not None:
        print(f"written: {cal.write_calibration_file(res, out)}")
    if args.plot:
        print(f"plot: {cal.plot_calibration(res, args.plot)}")
    return 0


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def format_calibration(res: dict) -> str:
    st = res["statistics"]
    lines = [f"calibration of {res['model']} (scope {res['scope']}; fixed: "
             + ", ".join(f"{k}={v}" for k, v in res["fixed"].items()) + ")",
             f"{st['points']} points, {st['parameters']} parameters, robust loss "
             f"{st['robust_loss']}, rms residual {st['rms_residual_w']:.3g} W",
             f"{'parameter':26s} {'value':>11s} {'95 % interval (Jacobian)':>28s}"
             + ("  bootstrap" if "bootstrap_intervals" in res else "")]
    for n, v in res["parameters"].items():
        lo, hi = res["intervals"][n]
        row = f"{n:26s} {v:11.5g} [{lo:11.5g}, {hi:11.5g}]"
        if "bootstrap_intervals" in res:
            blo, bhi = res["bootstrap_intervals"][n]
            row += f"  [{blo:.5g}, {bhi:.5g}]"
        lines.append(row)
    names = list(res["parameters"])
    if len(names) > 1:
        lines.append("correlation: " + "; ".join(
            f"{a}/{b} {res['correlation'][a][j]:+.3f}" for i, a in enumerate(names)
            for j, b in enumerate(names) if j > i))
    lines.append(f"condition number of the Jacobian {res['condition_number']:.3g} "
                 f"({'identifiable' if res['identifiable'] else 'NOT identifiable'})")
    lines.append("residuals per gear (predicted - measured):")
    for g, d in res["per_gear"].items():
        lines.append(f"  gear {g:>2}: {d['points']:4d} points, mean {d['mean_residual_w']:+9.3g} W"
                     f" ({d['mean_relative_residual'] * 100:+.2f} %), rms "
                     f"{d['rms_residual_w']:.3g} W")
    if "kfold" in res:
        kf = res["kfold"]
        lines.append(f"{kf['k']}-fold cross-validation: rms error {kf['rms_error_w']:.3g} W on "
                     f"held-out points (fit rms {kf['fit_rms_w']:.3g} W)")
    lines += [f"WARNING: {w}" for w in res["warnings"]]
    return "\n".join(lines)


def cal_losses():
    from ..analysis.calibration import ROBUST_LOSSES

    return ROBUST_LOSSES


def register(sub, add_common) -> None:
    p = sub.add_parser("calibrate", help="fit model parameters to measured losses (CSV or "
                                         "bag) with intervals; writes a calibration file")
    p.add_argument("--data", metavar="FILE", default=None,
                   help="CSV (gear, input_speed_rpm, input_torque_nm, oil_temp_c and loss_w or "
                        "output_torque_nm; optional weight, output_speed_rpm) or a bag with the "
                        "measured input and output shafts; default: the paper's two totals "
                        "(3 parameters, 2 points: underdetermined, and said so)")
    p.add_argument("--params", default=None, metavar="A,B",
                   help="parameters to fit (default boundary_friction,rolling_traction_factor,"
                        "palmgren_f1); the model declares which are calibratable and their bounds")
    p.add_argument("--out", metavar="FILE", default=None, help="write the calibration TOML")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--plot", metavar="PNG", default=None, help="measured-vs-predicted plot")
    p.add_argument("--loss", choices=cal_losses(), default="soft_l1",
                   help="robust loss of scipy.optimize.least_squares (default soft_l1)")
    p.add_argument("--f-scale", type=float, default=None, metavar="W",
                   help="robust scale in W (default 1.4826 MAD of the linear fit's residuals)")
    p.add_argument("--kfold", type=int, default=None, metavar="K",
                   help="k-fold cross-validation (default 5 with >= 10 points, else none)")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="N bootstrap refits for percentile intervals (default none)")
    p.add_argument("--prior-weight", type=float, default=0.0,
                   help="penalty on the log-distance from the start values (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of k-fold and bootstrap")
    p.add_argument("--model", default="ehl-uncalibrated",
                   help="base loss model (default ehl-uncalibrated: literature defaults)")
    p.add_argument("--scope", choices=("load-dependent", "total"), default="load-dependent",
                   help="calibration runs on the paper's load-dependent scope (mesh and bearing "
                        "losses) unless told 'total'")
    p.add_argument("--input-joint", default="input_shaft", help="bag: input-shaft joint")
    p.add_argument("--output-joint", default="output_shaft", help="bag: output-shaft joint")
    p.add_argument("--every", type=int, default=10, metavar="N",
                   help="bag: use every N-th valid sample (default 10)")
    p.add_argument("--json", action="store_true", help="print the fit report as JSON")
    p.add_argument("--transmission", metavar="PATH", default=None,
                   help="transmission data file (TOML; default: the bundled 8-speed)")
    p.add_argument("--write", action="store_true",
                   help="legacy: store the regularised two-point fit as the 'ehl' defaults")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("validate", help="compare with everything the paper reports")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--transmission", metavar="PATH", default=None,
                   help="transmission data file (TOML; default: the bundled 8-speed)")
    p.add_argument("--model", default=None, help="loss model (default: ehl)")
    p.add_argument("--loss-allocation", choices=cli.LOSS_ALLOCATIONS,
                   default=cli.DEFAULT_LOSS_ALLOCATION,
                   help="where mesh losses become loss torques: 'paper' (Eq. 11a) or 'carrier' "
                        f"(carrier-frame couple); default {cli.DEFAULT_LOSS_ALLOCATION}")
    p.set_defaults(func=cmd_validate)


cli._EXTRA_COMMANDS.append(register)
