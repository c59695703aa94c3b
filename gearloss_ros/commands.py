"""The ``gearloss analyze`` subcommand (one bag, or a fleet of bags) and the bag reader of
``gearloss calibrate``: the entry point of group ``gearloss.commands`` that the core's CLI loads
(the core never imports this package). Importing it registers ``analyze`` and, through
:mod:`gearloss_ros.fleet` and :mod:`gearloss_ros.calibration_bag`, ``gearloss fleet`` and the
bag reader.

The work is done by :mod:`gearloss_ros.analyze` (one bag) and :mod:`gearloss_ros.fleet` (many);
this module only parses options and dispatches, so those two do not import each other.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from gearloss_core import cli

from . import analyze as an
from . import bagio, fleet
from . import calibration_bag  # noqa: F401  registers the bag reader of `gearloss calibrate`


def _role_values(items, option: str) -> dict:
    """["gear=/tcu/gear", ...] -> {"gear": "/tcu/gear"}; a malformed item is a BagError."""
    out = {}
    for item in items or []:
        role, sep, value = str(item).partition("=")
        if not sep or not role or not value:
            raise bagio.BagError(f"{option} expects ROLE=VALUE, got {item!r}")
        out[role.strip()] = value.strip()
    return out


def cmd_analyze(args) -> int:
    bags = args.bag
    one = Path(bags[0])
    many = (len(bags) > 1 or args.workers is not None or args.scheduler is not None
            or (not one.exists() and any(c in bags[0] for c in "*?["))
            or fleet.fleet_list_file(one)
            or (one.is_dir() and not (one / "metadata.yaml").exists()
                and any((q / "metadata.yaml").is_file() for q in one.iterdir())))
    if many:  # a fleet: several bags, a glob, a list file or a directory of bags
        if args.workers is None:
            args.workers = 2
        return fleet.cmd_analyze_many(args, fleet.expand_bags(bags))
    args.bag = bags[0]
    model = cli.build_model(args, evaluator=args.evaluator)
    progress = (not args.quiet) and sys.stderr.isatty()
    timeouts = an.Timeouts(gear_timeout_s=args.gear_timeout_s,
                        oil_temperature_timeout_s=args.oil_temperature_timeout_s)
    if args.max_gap_s is not None and not (math.isfinite(args.max_gap_s) and args.max_gap_s > 0):
        raise ValueError(f"--max-gap-s must be a positive number of seconds, got {args.max_gap_s}")
    sm = an.analyze(args.bag, args.out, model=model, joint_name=args.joint_name, sync=args.sync,
                 topics=_role_values(args.topic, "--topic"),
                 types=_role_values(args.type, "--type"), torque_timeout_s=args.torque_timeout_s,
                 start_s=args.start, duration_s=args.duration, plot=not args.no_plot,
                 progress=progress, chunk=args.chunk, timeouts=timeouts,
                 limits=an.limits_from_args(args, model), max_gap_s=args.max_gap_s,
                 default_oil_temperature_c=args.default_oil_temp_c, force=args.force,
                 output_joint=args.output_joint, health_params=an.health_params_from_args(args),
                 write_csv=args.csv)
    print(an.format_summary(sm))
    if args.timings:
        print(an.format_timings(sm))
    print(f"-> {Path(args.out)}/ (losses/, summary.json" + ("" if args.no_plot else ", cycle.png")
          + (", losses.csv" if args.csv else "") + ")")
    return 0


def _positive_int(text: str) -> int:
    v = int(text)
    if v < 1:
        raise ValueError(f"expected a positive integer, got {text}")
    return v


def register(sub, add_common) -> None:
    p = sub.add_parser("analyze", help="offline loss analysis of a drive-cycle bag (rosbag2 MCAP)")
    p.add_argument("bag", nargs="+",
                   help="rosbag2 directory (or .mcap file) with /input_shaft, /gear, "
                        "/oil_temperature; several bags, globs, a directory of bags or a list "
                        "file (.txt) make a fleet analysis (DIR/fleet.parquet, DIR/bags/)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="fleet: Dask local-cluster worker processes on 127.0.0.1 (default 2; "
                        "0 = serial in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="fleet: an existing Dask scheduler (e.g. tcp://127.0.0.1:8786)")
    p.add_argument("--out", required=True, help="output directory (losses/, summary.json, "
                                                "cycle.png; losses.csv with --csv)")
    p.add_argument("--joint-name", default="input_shaft",
                   help="JointState joint whose velocity/effort are the input speed/torque")
    p.add_argument("--topic", action="append", default=[], metavar="ROLE=NAME",
                   help="topic of an input role (input_shaft, input_speed, input_torque, gear, "
                        "oil_temperature); repeatable; defaults /input_shaft, /gear, "
                        "/oil_temperature")
    p.add_argument("--type", action="append", default=[], metavar="ROLE=TYPE",
                   help="message type of an input role, e.g. gear=std_msgs/msg/Int8 or "
                        "input_shaft=std_msgs/msg/Float64 (speed and torque on two topics); "
                        "repeatable; defaults as the node's")
    p.add_argument("--torque-timeout-s", type=float, default=0.1, metavar="S",
                   help="with Float64 speed and torque: a torque older than this before its "
                        "speed sample is stale, s")
    p.add_argument("--sync", choices=["stamp", "receive"], default="stamp",
                   help="latest gear/temperature by header stamp (default) or by bag receive time")
    p.add_argument("--start", type=float, default=None, metavar="S",
                   help="start S seconds after the bag's first message")
    p.add_argument("--duration", type=float, default=None, metavar="D",
                   help="analyse only D seconds of bag time")
    to = an.Timeouts()
    p.add_argument("--gear-timeout-s", type=float, default=to.gear_timeout_s, metavar="S",
                   help="a gear state older than this (sample time minus its stamp) is stale: "
                        f"no loss (default {to.gear_timeout_s:g}, the node's gear_timeout_s)")
    p.add_argument("--oil-temperature-timeout-s", type=float,
                   default=to.oil_temperature_timeout_s, metavar="S",
                   help="the same for the oil temperature (default "
                        f"{to.oil_temperature_timeout_s:g}, the node's temperature_timeout_s)")
    p.add_argument("--default-oil-temp-c", type=float, default=None, metavar="C",
                   help="compute samples whose oil temperature is missing or stale at C degC "
                        "(status says so; the node's use_default_oil_temperature); default: "
                        "such samples get no loss")
    p.add_argument("--max-input-speed-rpm", type=float, default=None, metavar="RPM",
                   help="narrow the transmission's input speed limit")
    p.add_argument("--max-input-torque-nm", type=float, default=None, metavar="NM",
                   help="narrow the transmission's input torque limit (|T|)")
    p.add_argument("--min-oil-temp-c", type=float, default=None, metavar="C",
                   help="narrow the lubricant's valid temperature domain (lower end)")
    p.add_argument("--max-oil-temp-c", type=float, default=None, metavar="C",
                   help="narrow the lubricant's valid temperature domain (upper end)")
    p.add_argument("--max-gap-s", type=float, default=None, metavar="S",
                   help="a hold longer than S seconds is a gap in the stream and not integrated "
                        f"(default {an.MAX_GAP_PERIODS:g} median sample periods)")
    p.add_argument("--force", action="store_true",
                   help="replace a previous result in --out (never a directory that is not "
                        "one, never an input)")
    p.add_argument("--chunk", type=_positive_int, default=an.DEFAULT_CHUNK,
                   help=f"points per vectorised solve (default {an.DEFAULT_CHUNK})")
    p.add_argument("--evaluator", choices=("table", "exact"), default="table",
                   help="how losses are computed: 'table' (default) interpolates the cached loss "
                        "table (built on first use; the exact solver answers outside its domain "
                        "and when the model's parameters differ from the table's, e.g. with "
                        "--roughness-um), 'exact' solves the power flow for every sample; each "
                        "sample says which one answered (bag field, CSV column, summary counts)")
    p.add_argument("--timings", action="store_true",
                   help="print the time breakdown (read, solve, health, serialize, write, csv, "
                        "plot, other, wait, total; always in summary.json under timings_s)")
    p.add_argument("--no-plot", action="store_true", help="do not write cycle.png")
    csv_choice = p.add_mutually_exclusive_group()
    csv_choice.add_argument("--csv", action="store_true",
                            help="also write losses.csv, the time series as text (the losses/ "
                                 "bag holds the same values; the CSV is the slowest output of "
                                 "a long cycle, 78 MB and seconds for the 1800 s WLTC)")
    csv_choice.add_argument("--no-csv", action="store_true",
                            help="no losses.csv: the default (kept for scripts that pass it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    an.add_health_options(p)
    add_common(p)
    p.set_defaults(func=cmd_analyze)


cli._EXTRA_COMMANDS.append(register)
