"""``gearloss-can``: transmission signals from a CAN bus (or a CAN log) into the node's inputs.

Frames are decoded with ``cantools`` from a DBC file; a small YAML file says which signals feed
which input (``gearloss_ros/can/signals.yaml`` is the sample, with ``gearloss_tcu.dbc``). Each
frame of a mapped message publishes one message, on relative topic names (namespaces and
remapping apply):

* ``input_shaft``      ``sensor_msgs/JointState``: speed (rpm or rad/s -> rad/s) as velocity,
  torque (N·m) as effort, of the joint named in the mapping;
* ``gear``             ``gearloss_msgs/GearState``: the raw gear signal through the mapping's
  value table (raw values not in the table publish nothing), shift flag from a signal;
* ``oil_temperature``  ``sensor_msgs/Temperature``: degC or K -> degC.

Header stamps are the bridge's clock at reception (``--stamp now``, default), or the frame's own
timestamp (``--stamp frame``: a CAN interface whose timestamps are on the ROS clock's epoch).

The bus is any python-can interface (``--interface socketcan --channel can0``, ``virtual``, ...),
or a recorded CAN log (``--log FILE``: candump .log, .asc, .blf, .csv ..., played at its recorded
pace). Optional extra: ``pip install 'gearloss[can]'`` (python-can, cantools, PyYAML).
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from gearloss_core.gearbox.lubricant import KELVIN
from gearloss_core.units import RPM

from . import publishing

EXTRA_HINT = "pip install 'gearloss[can]'"

SPEED_UNITS = {"rpm": RPM, "rad/s": 1.0}
TORQUE_UNITS = {"N*m": 1.0, "Nm": 1.0}
TEMPERATURE_OFFSETS = {"degC": 0.0, "K": -KELVIN}
DEFAULT_MAPPING = Path(__file__).resolve().parent / "can" / "signals.yaml"


class MappingError(ValueError):
    """A signal mapping that does not fit its DBC file (one line)."""


def _require_extra():
    try:
        import can  # noqa: F401
        import cantools  # noqa: F401
        import yaml  # noqa: F401
    except ModuleNotFoundError as exc:
        raise SystemExit(f"gearloss-can: error: {exc.name} is missing; {EXTRA_HINT}") from None


# ------------------------------------------------------------------------------ mapping
@dataclass
class _Input:
    role: str
    message: str
    signals: dict          #: field -> signal name
    scale: dict = field(default_factory=dict)    #: field -> factor to SI
    offset: dict = field(default_factory=dict)   #: field -> offset after scaling
    values: dict | None = None                   #: gear: raw -> GearState.gear
    extra: dict = field(default_factory=dict)    #: joint_name, frame_id


class SignalMap:
    """A DBC database and the mapping of its signals onto the node's inputs."""

    def __init__(self, db, inputs: dict[int, _Input]):
        self.db = db
        self.inputs = inputs   #: frame id -> input

    @classmethod
    def load(cls, mapping_path: str | Path, dbc_path: str | Path | None = None) -> "SignalMap":
        import cantools
        import yaml

        mapping_path = Path(mapping_path)
        try:
            spec = yaml.safe_load(mapping_path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise MappingError(f"{mapping_path}: {exc}") from None
        if not isinstance(spec, dict):
            raise MappingError(f"{mapping_path}: expected a mapping of inputs")
        dbc = Path(dbc_path) if dbc_path else mapping_path.parent / str(spec.get("dbc", ""))
        try:
            db = cantools.database.load_file(str(dbc))
        except Exception as exc:  # cantools raises several parser errors
            raise MappingError(f"{dbc}: cannot load DBC ({type(exc).__name__}: {exc})") from None
        inputs: dict[int, _Input] = {}
        for role in ("input_shaft", "gear", "oil_temperature"):
            if role in spec:
                inp = cls._input(role, spec[role], db, mapping_path)
                frame = db.get_message_by_name(inp.message).frame_id
                if frame in inputs:
                    raise MappingError(f"{mapping_path}: message {inp.message} feeds two inputs")
                inputs[frame] = inp
        if not inputs:
            raise MappingError(f"{mapping_path}: no input_shaft, gear or oil_temperature block")
        return cls(db, inputs)

    @staticmethod
    def _input(role: str, spec: dict, db, where: Path) -> _Input:
        def need(d, key, what):
            if not isinstance(d, dict) or key not in d:
                raise MappingError(f"{where}: {what}: '{key}' missing")
            return d[key]

        name = need(spec, "message", role)
        try:
            message = db.get_message_by_name(name)
        except KeyError:
            raise MappingError(f"{where}: {role}: message {name!r} not in the DBC "
                               f"({', '.join(m.name for m in db.messages)})") from None
        known = {s.name for s in message.signals}
        fields = {"input_shaft": ("speed", "torque"), "gear": ("gear", "shift_in_progress"),
                  "oil_temperature": ("temperature",)}[role]
        inp = _Input(role, name, {})
        for f in fields:
            if f == "shift_in_progress" and f not in spec:
                continue   # optional: no shift signal, never shifting
            sig = need(spec, f, role)
            signal = need(sig, "signal", f"{role}.{f}")
            if signal not in known:
                raise MappingError(f"{where}: {role}.{f}: signal {signal!r} not in message "
                                   f"{name} ({', '.join(sorted(known))})")
            inp.signals[f] = signal
            unit = sig.get("unit")
            if f == "speed":
                if unit not in SPEED_UNITS:
                    raise MappingError(f"{where}: {role}.speed unit {unit!r} (use rpm or rad/s)")
                inp.scale[f] = SPEED_UNITS[unit]
            elif f == "torque":
                if unit not in TORQUE_UNITS:
                    raise MappingError(f"{where}: {role}.torque unit {unit!r} (use N*m)")
                inp.scale[f] = TORQUE_UNITS[unit]
            elif f == "temperature":
                if unit not in TEMPERATURE_OFFSETS:
                    raise MappingError(f"{where}: {role}.temperature unit {unit!r} "
                                       "(use degC or K)")
                inp.offset[f] = TEMPERATURE_OFFSETS[unit]
            elif f == "gear":
                table = need(sig, "values", f"{role}.gear")
                try:
                    inp.values = {int(k): int(v) for k, v in table.items()}
                except (AttributeError, TypeError, ValueError):
                    raise MappingError(f"{where}: {role}.gear.values must map integers to "
                                       "integers") from None
                bad = [v for v in inp.values.values() if not -128 <= v <= 127]
                if bad:
                    raise MappingError(f"{where}: {role}.gear.values {bad} outside int8")
        inp.extra = {k: str(spec[k]) for k in ("joint_name", "frame_id") if k in spec}
        return inp

    def decode(self, frame_id: int, data: bytes):
        """(role, values) of a mapped frame, None for frames not mapped or gear values not in the
        table. values: input_shaft {speed rad/s, torque N·m}, gear {gear, shift_in_progress},
        oil_temperature {temperature degC}."""
        inp = self.inputs.get(frame_id)
        if inp is None:
            return None
        raw = self.db.decode_message(frame_id, bytes(data), decode_choices=False)
        if inp.role == "input_shaft":
            return inp.role, {"speed": float(raw[inp.signals["speed"]]) * inp.scale["speed"],
                              "torque": float(raw[inp.signals["torque"]]) * inp.scale["torque"]}
        if inp.role == "gear":
            gear = inp.values.get(int(raw[inp.signals["gear"]])) if inp.values else None
            if gear is None:
                return None
            shift = "shift_in_progress" in inp.signals and \
                bool(raw[inp.signals["shift_in_progress"]])
            return inp.role, {"gear": gear, "shift_in_progress": shift}
        return inp.role, {"temperature": float(raw[inp.signals["temperature"]])
                          + inp.offset["temperature"]}


# ------------------------------------------------------------------------------ ROS side
class CanBridge:
    """Publishes decoded frames on the node's input topics (owns an rclpy node)."""

    def __init__(self, node, signal_map: SignalMap, stamp: str = "now"):
        from gearloss_msgs.msg import GearState
        from sensor_msgs.msg import JointState, Temperature

        from .qos import GEAR_STATE_QOS, STREAM_QOS

        self.node = node
        self.map = signal_map
        self.stamp = stamp
        self._JointState, self._GearState, self._Temperature = JointState, GearState, Temperature
        self._pubs = {"input_shaft": node.create_publisher(JointState, "input_shaft", STREAM_QOS),
                      "gear": node.create_publisher(GearState, "gear", GEAR_STATE_QOS),
                      "oil_temperature": node.create_publisher(Temperature, "oil_temperature",
                                                               STREAM_QOS)}
        self.frames = 0        #: frames received
        self.published = 0     #: messages published
        self.ignored = 0       #: frames not mapped, or gear values not in the table
        self.errors = 0        #: frames that did not decode
        self._stop = threading.Event()

    def _header(self, msg, frame_time: float, frame_id: str = "") -> None:
        if self.stamp == "frame":
            sec = math.floor(frame_time)
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int((frame_time - sec) * 1e9)
        else:
            msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = frame_id

    def handle(self, frame) -> None:
        """One python-can ``Message``."""
        self.frames += 1
        if frame.is_error_frame or frame.is_remote_frame:
            self.ignored += 1
            return
        try:
            decoded = self.map.decode(frame.arbitration_id, frame.data)
        except Exception as exc:  # noqa: BLE001  a bad frame must not end the bridge
            self.errors += 1
            self.node.get_logger().warning(f"frame 0x{frame.arbitration_id:x}: {exc}",
                                           throttle_duration_sec=5.0)
            return
        if decoded is None:
            self.ignored += 1
            return
        role, v = decoded
        extra = self.map.inputs[frame.arbitration_id].extra
        if role == "input_shaft":
            msg = self._JointState(name=[extra.get("joint_name", "input_shaft")],
                                   velocity=[v["speed"]], effort=[v["torque"]])
        elif role == "gear":
            msg = self._GearState(gear=v["gear"], shift_in_progress=v["shift_in_progress"])
        else:
            msg = self._Temperature(temperature=v["temperature"], variance=0.0)
        self._header(msg, frame.timestamp, extra.get("frame_id", ""))
        self._pubs[role].publish(msg)
        self.published += 1

    def run(self, frames) -> None:
        """Handle frames from an iterable (a bus reader or a log) until it ends or stop()."""
        for frame in frames:
            if self._stop.is_set():
                break
            if frame is not None:
                self.handle(frame)

    @property
    def publishers(self) -> list:
        """The bridge's publishers (one per mapped input)."""
        return list(self._pubs.values())

    def stop(self) -> None:
        self._stop.set()


def _scaled(frames, rate: float):
    """Frames of a log with their timestamps stretched by 1/rate from the first one."""
    t0 = None
    for frame in frames:
        if t0 is None:
            t0 = frame.timestamp
        frame.timestamp = t0 + (frame.timestamp - t0) / rate
        yield frame


def bus_frames(bus, stop: threading.Event, timeout: float = 0.1):
    """Frames of a python-can bus until ``stop`` is set (None on each receive timeout)."""
    while not stop.is_set():
        yield bus.recv(timeout=timeout)


# ------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="gearloss-can", description="Transmission signals from a CAN bus or a CAN log into "
        "the input topics of gearloss_monitor (decoded with a DBC file and a signal mapping).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog="ROS arguments follow --ros-args (e.g. --ros-args -r __ns:=/car1).")
    ap.add_argument("--mapping", type=Path, default=DEFAULT_MAPPING,
                    help="signal mapping (YAML); its 'dbc' key names the DBC file")
    ap.add_argument("--dbc", type=Path, default=None,
                    help="DBC file (overrides the mapping's 'dbc')")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--interface", default="socketcan",
                     help="python-can interface (socketcan, virtual, pcan, vector, ...)")
    src.add_argument("--log", type=Path, default=None,
                     help="play a recorded CAN log (candump .log, .asc, .blf, ...) instead")
    ap.add_argument("--rate", type=float, default=1.0,
                    help="with --log: playback speed factor (0.5 = half the recorded pace)")
    ap.add_argument("--channel", default="can0", help="python-can channel of the interface")
    ap.add_argument("--bitrate", type=int, default=None,
                    help="bitrate, bit/s (interfaces that configure it)")
    ap.add_argument("--wait-for", action="append", default=[], metavar="TOPIC",
                    choices=("input_shaft", "gear", "oil_temperature"),
                    help="before bridging, wait until the input TOPIC has a subscriber "
                         "(repeatable; useful with --log)")
    ap.add_argument("--wait-timeout", type=float, default=30.0, metavar="S",
                    help="longest wait for --wait-for, s")
    ap.add_argument("--stamp", choices=("now", "frame"), default="now",
                    help="header stamps: the bridge's clock at reception, or the frame timestamp")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``gearloss-can``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros_args = argv, []
    if "--ros-args" in argv:
        k = argv.index("--ros-args")
        own, ros_args = argv[:k], argv[k:]
    args = build_parser().parse_args(own)   # --help exits here, before any ROS
    _require_extra()
    import can

    try:
        signal_map = SignalMap.load(args.mapping, args.dbc)
    except MappingError as exc:
        print(f"gearloss-can: error: {exc}", file=sys.stderr)
        return 1
    if args.log is not None and not args.log.is_file():
        print(f"gearloss-can: error: {args.log}: no such file", file=sys.stderr)
        return 1

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=["gearloss-can", *ros_args])
    node = rclpy.create_node("gearloss_can")
    bridge = CanBridge(node, signal_map, stamp=args.stamp)
    bus = None
    code = 0
    try:
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        deadline = time.monotonic() + args.wait_timeout
        while any(bridge._pubs[t].get_subscription_count() == 0 for t in args.wait_for):
            if time.monotonic() > deadline:
                print(f"gearloss-can: error: no subscriber of {', '.join(args.wait_for)} within "
                      f"{args.wait_timeout:g} s", file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.05)
        if args.log is not None:
            if not args.rate > 0:
                raise ValueError("--rate must be positive")
            frames = can.MessageSync(_scaled(can.LogReader(str(args.log)), args.rate),
                                     timestamps=True)
            where = str(args.log)
        else:
            kw = {"bitrate": args.bitrate} if args.bitrate else {}
            bus = can.Bus(interface=args.interface, channel=args.channel, **kw)
            frames = bus_frames(bus, bridge._stop)
            where = f"{args.interface}:{args.channel}"
        worker = threading.Thread(target=bridge.run, args=(frames,), name="can", daemon=True)
        node.get_logger().info(f"bridging {where} ({len(signal_map.inputs)} mapped messages)")
        worker.start()
        while rclpy.ok() and worker.is_alive():
            executor.spin_once(timeout_sec=0.1)
        publishing.wait_for_acks(bridge.publishers)   # a log ended: let deliveries complete
        node.get_logger().info(f"{bridge.frames} frames, {bridge.published} published, "
                               f"{bridge.ignored} ignored, {bridge.errors} errors")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (can.CanError, OSError, ValueError) as exc:
        print(f"gearloss-can: error: {exc}", file=sys.stderr)
        code = 1
    finally:
        bridge.stop()
        if bus is not None:
            bus.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
