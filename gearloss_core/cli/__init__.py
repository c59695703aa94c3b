"""``gearloss`` command line: solve one operating point, the demo, and (added by later modules)
maps, validation and bag analysis. User-facing units: rpm, N·m, °C; SI inside.

Inputs are checked by the validity contract (:mod:`gearloss_core.gearbox.validity`) with the limits of the
transmission file and the lubricant. Every failure — bad input, a file that cannot be read or
written, a missing optional dependency — is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import errno
import json
import math
import sys
from typing import Any


from ..chain import TransmissionModel
from ..extras import MissingExtraError, missing_extra_message
from ..losses.registry import DEFAULT_LOSS_MODEL
from ..outputs import OutputError, os_error_message
from ..evaluation.powerflow import DEFAULT_LOSS_ALLOCATION, LOSS_ALLOCATIONS, ConvergenceError
from ..losses.spinloss import DEFAULT_SCOPE, SCOPES
from ..gearbox.transmission import (TransmissionError, gallery, gear_label, load_transmission,
                           parse_gear)

from ..units import RPM

#: The paper's reference operating point (§3): 150 N·m, 2250 rpm, 90 °C oil.
PAPER_TORQUE_NM = 150.0
PAPER_SPEED_RPM = 2250.0
PAPER_OIL_C = 90.0


def _roughness(values: list[str]) -> dict[str, float]:
    out = {}
    for item in values or []:
        if "=" not in item:
            raise argparse.ArgumentTypeError(f"--roughness-um expects MEMBER=VALUE, got {item!r}")
        key, val = item.split("=", 1)
        try:
            out[key.strip().lower()] = float(val) * 1e-6
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"--roughness-um {item!r}: not a number") from None
    return out


def build_model(args, evaluator: str = "exact") -> TransmissionModel:
    trans = load_transmission(args.transmission)
    rough: dict[str, Any] = _roughness(getattr(args, "roughness_um", None) or [])
    if rough:
        trans = trans.with_roughness(**rough)
    params: dict[str, Any] = {}
    name = args.model or DEFAULT_LOSS_MODEL
    if getattr(args, "calibration", None):
        from ..analysis.calibration import model_parameters_from_calibration

        if args.model:
            raise ValueError("give --model or --calibration, not both (the calibration file "
                             "names its model)")
        name, params = model_parameters_from_calibration(args.calibration)
    return TransmissionModel(trans, name,
                             loss_allocation=getattr(args, "loss_allocation",
                                                     DEFAULT_LOSS_ALLOCATION),
                             scope=getattr(args, "scope", None) or DEFAULT_SCOPE,
                             evaluator=evaluator, cache_dir=getattr(args, "cache_dir", None),
                             **params)


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--transmission", metavar="PATH|NAME", default=None,
                   help="transmission TOML file, or the name of a bundled one (gearloss "
                        "transmissions lists them; default: the bundled 8-speed)")
    p.add_argument("--model", default=None,
                   help=f"loss model name (default: {DEFAULT_LOSS_MODEL}; 'none' = lossless; "
                        "'constant-efficiency' = each mesh passes 99 %% of its carrier-frame "
                        "power)")
    p.add_argument("--calibration", metavar="FILE", default=None,
                   help="loss model and parameters from a calibration file (gearloss calibrate "
                        "--out)")
    p.add_argument("--roughness-um", action="append", metavar="MEMBER=VALUE",
                   help="RMS roughness in um for all gears of a role (sun, planet, ring) or the "
                        "bearings (bearing); repeatable")
    p.add_argument("--loss-allocation", choices=LOSS_ALLOCATIONS, default=DEFAULT_LOSS_ALLOCATION,
                   help="where a mesh loss becomes a loss torque: 'paper' (Eq. 11a: -P/omega on a "
                        "central driving member, absolute speed) or 'carrier' (a couple in the "
                        "stage's carrier frame, -P/(omega - omega_c), reaction on the carrier; "
                        f"the classical basic-efficiency treatment); default "
                        f"{DEFAULT_LOSS_ALLOCATION}")
    p.add_argument("--scope", choices=SCOPES, default=None,
                   help=f"'total' adds the load-independent losses (open-clutch/brake drag, "
                        f"bearing no-load drag, seals) to the mesh and bearing losses; "
                        f"'load-dependent' is the paper's scope (default: {DEFAULT_SCOPE})")


def cmd_solve(args) -> int:
    model = build_model(args)
    gear = parse_gear(args.gear)
    speed = args.speed_rpm * RPM
    if args.output_torque_nm is not None:
        res = model.solve(gear, speed, output_torque=args.output_torque_nm,
                          oil_temperature_c=args.oil_temp_c)
    else:
        res = model.solve(gear, speed, args.torque_nm, oil_temperature_c=args.oil_temp_c)
    d = res.point(0)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(format_point(d))
    return 0


def format_point(d: dict) -> str:
    lines = [
        f"gear {d['gear']}  ratio {d['ratio']:.4f}  model {d['loss_model']}  "
        f"oil {d['oil_temperature_c']:.1f} °C",
        f"input  {d['input']['speed_rad_s'] / RPM:9.1f} rpm {d['input']['torque_nm']:9.2f} N·m "
        f"{d['input']['power_w'] / 1e3:9.3f} kW",
        f"output {d['output']['speed_rad_s'] / RPM:9.1f} rpm {d['output']['torque_nm']:9.2f} N·m "
        f"{d['output']['power_w'] / 1e3:9.3f} kW",
        f"loss {d['total_loss_w']:.1f} W (meshes {d['mesh_loss_w']:.1f} W, bearings "
        f"{d['bearing_loss_w']:.1f} W)  efficiency "
        + (f"{d['efficiency'] * 100:.3f} %" if d['efficiency'] is not None
           else f"n/a ({d.get('efficiency_note') or 'undefined'})")
        + f"  iterations {d['iterations']} converged {d['converged']}",
        f"{'stage':6} {'loaded':6} {'ext sl':>9} {'ext ro':>9} {'ring-pl sl':>10} "
        f"{'ring-pl ro':>10} {'bearings':>9} {'total W':>9}",
    ]
    def summed(st, prefixes):  # a compound stage has several meshes of a kind (kind:a-b keys)
        ms = [v for k, v in st.items() if isinstance(v, dict) and k.startswith(prefixes)]
        return {key: sum(m.get(key) or 0.0 for m in ms) for key in ("sliding_w", "rolling_w")}

    for st in d["stages"]:
        # external meshes (sun-planet, and planet-planet of double/compound stages) together
        sp, rp = summed(st, ("sun_planet", "planet_planet")), summed(st, ("ring_planet",))
        lines.append(f"{st['name']:6} {'yes' if st['loaded'] else 'no':6} "
                     f"{sp.get('sliding_w', 0):9.2f} {sp.get('rolling_w', 0):9.2f} "
                     f"{rp.get('sliding_w', 0):10.2f} {rp.get('rolling_w', 0):10.2f} "
                     f"{st['bearings_w']:9.2f} {st['total_w']:9.2f}")
    lines.extend(_format_load_independent(d))
    if d.get("one_way"):
        lines.append("one-way clutches: " + ", ".join(f"{k} {v}" for k, v in d["one_way"].items()))
    if d.get("freewheeling"):
        lines.append("FREEWHEELING: the gear is held only by one-way clutches that overrun in this "
                     "direction of torque; it transmits no torque (no engine braking)")
    return "\n".join(lines)


def _format_load_independent(d: dict) -> list[str]:
    """Rows of the load-independent parts (scope 'total'); one line for the paper's scope."""
    spin = d.get("load_independent")
    if spin is None:
        return ["load-independent losses not included (scope load-dependent, the paper's)"]
    lines = [f"load-dependent {d['load_dependent_loss_w']:.1f} W, load-independent "
             f"{d['load_independent_loss_w']:.1f} W (clutch/brake drag "
             f"{d['clutch_drag_loss_w']:.1f} W, bearing no-load {d['bearing_no_load_loss_w']:.1f} W, "
             f"seals {d['seal_loss_w']:.1f} W)",
             f"{'part':12} {'kind':16} {'slip rpm':>9} {'torque N·m':>10} {'loss W':>9}"]
    for key in ("elements", "planet_bearings", "support_bearings", "seals"):
        for name, p in spin[key].items():
            if key == "planet_bearings" and p["power_w"] == 0.0:
                continue  # M0 only where the load-dependent model gives none (spinloss)
            lines.append(f"{name:12} {p['kind']:16} {p['relative_speed_rad_s'] / RPM:9.0f} "
                         f"{p['torque_nm']:10.4f} {p['power_w']:9.2f}")
    return lines


def cmd_demo(args) -> int:
    """The paper's operating point in every gear, as a table."""
    model = build_model(args)
    tr = model.transmission
    print(f"{tr.name}\nloss model: {model.loss_model.name}; operating point "
          f"{PAPER_TORQUE_NM:g} N·m, {PAPER_SPEED_RPM:g} rpm input, {PAPER_OIL_C:g} °C oil\n")
    head = (f"{'gear':>4} {'ratio':>8} {'P_in kW':>8} {'P_out kW':>8} {'loss W':>8} "
            f"{'mesh W':>8} {'bear W':>8} {'spin W':>8} {'eff %':>7} {'it':>3}  "
            f"loaded stages (loss W)")
    print(head)
    print("-" * len(head))
    for g in tr.gear_order:
        try:
            res = model.solve(g, PAPER_SPEED_RPM * RPM, PAPER_TORQUE_NM,
                              oil_temperature_c=PAPER_OIL_C)
        except TransmissionError as exc:  # one bad gear does not stop the table
            print(f"{gear_label(g):>4} error: {exc}")
            continue
        loaded = ", ".join(f"{st.name} ({st.total_w[0]:.0f})" for st in res.stages
                           if st.loaded[0]) or "none (direct drive)"
        eff = res.efficiency[0]
        print(f"{gear_label(g):>4} {res.ratio:8.4f} {res.input_power[0] / 1e3:8.2f} "
              f"{res.output_power[0] / 1e3:8.2f} {res.total_loss[0]:8.1f} {res.mesh_loss[0]:8.1f} "
              f"{res.bearing_loss[0]:8.1f} {res.load_independent_loss[0]:8.1f} "
              f"{eff * 100:7.2f} {res.iterations:3d}  {loaded}"
              if math.isfinite(eff) else
              f"{gear_label(g):>4} {res.ratio:8.4f}  efficiency n/a ({res.efficiency_reason[0]})")
    print("\nspin W: load-independent losses (open-clutch/brake drag, bearing no-load, seals; "
          "--scope load-dependent leaves them out, as the paper)")
    return 0


def gear_table(transmission) -> list[dict]:
    """Every gear of a transmission with its engaged elements and its ratio, or the error that
    makes it unusable (each gear on its own: one bad gear does not hide the others)."""
    from ..evaluation.powerflow import GearTrain

    rows = []
    for g in transmission.gear_order:
        row: dict[str, Any] = {"gear": gear_label(g), "elements": list(transmission.gears[g]),
               "ratio": None,
               "error": None, "overrunning": []}
        try:
            train = GearTrain(transmission, g)
            row["ratio"] = train.ratio
            row["overrunning"] = sorted(train.released)
        except TransmissionError as exc:
            row["error"] = str(exc)
        rows.append(row)
    return rows


def cmd_check(args) -> int:
    """List every gear with its ratio or its error; exit status 1 if a gear is bad."""
    trans = load_transmission(args.file)
    rows = gear_table(trans)
    if args.json:
        print(json.dumps({"name": trans.name, "gears": rows}, indent=2))
    else:
        print(f"{trans.name}\n{'gear':>10} {'ratio':>9}  engaged elements / error")
        for r in rows:
            if r["error"] is None:
                note = (f"  ({', '.join(r['overrunning'])} overrunning at zero torque)"
                        if r["overrunning"] else "")
                print(f"{r['gear']:>10} {r['ratio']:9.4f}  {'+'.join(r['elements'])}{note}")
            else:
                print(f"{r['gear']:>10} {'-':>9}  error: {r['error']}")
    return 1 if any(r["error"] for r in rows) else 0


def cmd_transmissions(args) -> int:
    """The bundled transmissions: name, description and source."""
    for name, ref in gallery().items():
        trans = load_transmission(name)
        gears = ", ".join(gear_label(g) for g in trans.gear_order)
        print(f"{name}\n    {trans.name}\n    gears: {gears}\n    source: {trans.source}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gearloss", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("solve", help="power flow and losses at one operating point")
    p.add_argument("--gear", required=True, help="1..N forward, R or -1 reverse, or a named "
                                                 "range of the file (e.g. M1, L)")
    p.add_argument("--speed-rpm", type=float, required=True, help="input speed, rpm")
    tq = p.add_mutually_exclusive_group(required=True)
    tq.add_argument("--torque-nm", type=float, help="input torque, N·m")
    tq.add_argument("--output-torque-nm", type=float,
                    help="output torque delivered to the load, N·m (instead of input torque)")
    p.add_argument("--oil-temp-c", type=float, default=PAPER_OIL_C, help="oil temperature, °C")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_common(p)
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("check", help="every gear of a transmission file with its ratio or its "
                                     "error")
    p.add_argument("file", metavar="FILE|NAME", help="transmission TOML file or bundled name")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("transmissions", help="list the bundled transmissions")
    p.set_defaults(func=cmd_transmissions)

    p = sub.add_parser("demo", help="the paper's operating point in every gear")
    _add_common(p)
    p.set_defaults(func=cmd_demo)
    for extra in _EXTRA_COMMANDS:
        extra(sub, _add_common)
    # every option shows its default (also those of subcommands registered by other packages)
    parser.formatter_class = argparse.ArgumentDefaultsHelpFormatter
    for p in sub.choices.values():
        p.formatter_class = argparse.ArgumentDefaultsHelpFormatter
    return parser


#: Registration hooks of further subcommands: f(subparsers, add_common) (map, validate, analyze).
_EXTRA_COMMANDS: list = []


def error_message(exc: BaseException) -> str | None:
    """The one-line message of an expected failure, or None for a bug (which keeps its
    traceback). Shared by every subcommand (also those registered by other packages)."""
    if isinstance(exc, (MissingExtraError, OutputError, TransmissionError, ConvergenceError,
                        argparse.ArgumentTypeError)):
        return str(exc)
    if isinstance(exc, ModuleNotFoundError):
        return missing_extra_message(exc)
    if isinstance(exc, OSError):
        return os_error_message(exc)
    if isinstance(exc, (ValueError, OverflowError)):  # OperatingPointError is a ValueError
        return str(exc)
    if isinstance(exc, MemoryError):
        return "out of memory (use a smaller input, e.g. fewer map points)"
    return None


def main(argv: list[str] | None = None) -> int:
    _load_extra_commands()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except KeyboardInterrupt:
        print("gearloss: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001  expected failures are one line; bugs keep traces
        msg = error_message(exc)
        if msg is None:
            raise
        if isinstance(exc, OSError) and exc.filename is None and exc.errno in _STREAM_ERRNOS:
            msg = f"stdout: {msg}"  # files are written through outputs.py, which names them
            _discard_stdout()
        print(f"gearloss: error: {msg}", file=sys.stderr)
        return 2
    try:
        sys.stdout.flush()  # stdout on a full disk (ENOSPC) or a closed pipe fails here
    except OSError as exc:
        print(f"gearloss: error: stdout: {os_error_message(exc, '')}", file=sys.stderr)
        _discard_stdout()
        return 2
    return code


#: errno of a failed write to stdout (closed pipe, full disk, I/O error, file size limit)
_STREAM_ERRNOS = (errno.EPIPE, errno.ENOSPC, errno.EIO, errno.EFBIG)


def _discard_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _load_extra_commands() -> None:
    """Import the modules that register further subcommands: the core's own, and those other
    packages declare under the entry-point group ``gearloss.commands`` (e.g. ``analyze`` from
    gearloss_ros, which reads bags) — so that the core never imports them itself."""
    import importlib
    from importlib.metadata import entry_points

    for mod in ("gearloss_core.cli.maps", "gearloss_core.cli.validate", "gearloss_core.cli.table"):
        importlib.import_module(mod)
    for ep in entry_points(group="gearloss.commands"):
        try:
            ep.load()
        except ModuleNotFoundError as exc:  # an optional extra (e.g. rosbags) not installed
            print(f"gearloss: command {ep.name!r} unavailable: "
                  f"{missing_extra_message(exc)}", file=sys.stderr)

