"""Bag reading, validation and writing with ``rosbags`` (pure Python; never imports rclpy).

* :func:`typestore` — the Jazzy typestore with every ``gearloss_msgs`` message registered (the one
  place the .msg definitions are read: the repository's ``msg_defs/msg`` in a source checkout,
  else the installed ``share/gearloss_msgs/msg``).
* :func:`read_inputs` — the three input topics of a drive-cycle bag as numpy arrays, with every
  problem (not a bag, truncated/corrupt file, missing topic, unexpected type) raised as one
  :class:`BagError` whose message names it; the default message types are decoded column-wise
  (:mod:`gearloss_ros.cdr_columns`) from the bytes the integrity check read.
* :func:`check_integrity` — the one integrity check of a bag's MCAP file(s) (chunk and data CRCs,
  per-topic counts against the statistics), used by ``gearloss analyze`` and ``gearloss-replay``;
  optionally skipping damaged chunks and counting the messages lost with them; one pass over
  the file's bytes (:func:`_mcap_records`).
* :func:`write_bag` / :func:`write_topic` / :func:`write_messages` — a rosbag2 MCAP bag (rows of
  any topics / one topic's serialized messages as arrays / rosbags messages), byte for byte as
  the ``mcap`` library's Writer writes it but with the message records assembled in bulk
  (:func:`_write_mcap`): zstd chunks with chunk CRCs and a data-section CRC, ros2msg schemas,
  channel metadata ``offered_qos_profiles`` and ``topic_type_hash`` (RIHS01), ``ros_distro: jazzy`` in
  ``metadata.yaml`` and in the file's ``rosbag2`` metadata record (as rosbag2 itself writes them).

Missing extras are named: reading or writing bags needs ``rosbags`` and ``mcap`` (the ``bags``
extra: ``pip install 'gearloss[bags]'``).
"""

from __future__ import annotations

import operator
import os
import stat
import sys
import struct
from struct import error as struct_error
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gearloss_core.extras import require as _require

REPO_MSG_DIR = Path(__file__).resolve().parents[1] / "msg_defs" / "msg"

#: input topics of a drive-cycle bag (absolute names as recorded) and their types
INPUT_TOPICS = {
    "/input_shaft": "sensor_msgs/msg/JointState",
    "/gear": "gearloss_msgs/msg/GearState",
    "/oil_temperature": "sensor_msgs/msg/Temperature",
}
LOSS_TOPIC = "/losses"
LOSS_TYPE = "gearloss_msgs/msg/GearTrainLoss"


class BagError(ValueError):
    """A bag that cannot be used; the message says why (one line)."""


def require(module: str):
    """Import an optional dependency of the ``bags`` extra (``rosbags``, ``mcap``), or raise
    :class:`gearloss_core.extras.MissingExtraError` naming the extra to install."""
    return _require(module, "reading and writing bags")


def msg_dir() -> Path:
    """Directory of the gearloss_msgs .msg files: the repository's ``msg_defs/msg`` when this
    package runs from a source checkout (the definitions this code is written against; an
    installed copy is a build product that can be older), else the installed share dir."""
    if (REPO_MSG_DIR / "GearTrainLoss.msg").is_file():
        return REPO_MSG_DIR
    for prefix in (Path(sys.prefix), Path(sys.base_prefix)):
        d = prefix / "share" / "gearloss_msgs" / "msg"
        if (d / "GearTrainLoss.msg").is_file():
            return d
    return REPO_MSG_DIR


def register_gearloss_types(ts, directory: Path | None = None) -> None:
    """Register every ``gearloss_msgs/msg/*.msg`` in the typestore ``ts``."""
    get_types_from_msg = require("rosbags.typesys").get_types_from_msg

    d = Path(directory) if directory is not None else msg_dir()
    types = {}
    for f in sorted(d.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"gearloss_msgs/msg/{f.stem}"))
    if not types:
        raise BagError(f"no gearloss_msgs .msg files in {d}")
    ts.register(types)


_TYPESTORE = None


def typestore():
    """The ROS 2 Jazzy typestore with the gearloss_msgs types (cached)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        typesys = require("rosbags.typesys")
        ts = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
        register_gearloss_types(ts)
        _TYPESTORE = ts
    return _TYPESTORE


def stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def _regular_file(path: Path, what: str) -> None:
    """BagError unless ``path`` is a regular file (a FIFO, socket or device would block or never
    end when read)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise BagError(f"{path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        raise BagError(f"{path}: {what} is not a regular file (a FIFO, socket or device is "
                       "not read)")


def bag_files(path: Path) -> list[Path]:
    """The MCAP files of a checked bag path (the file itself, or the directory's ``*.mcap``)."""
    path = Path(path)
    return [path] if not path.is_dir() else sorted(path.glob("*.mcap"))


def check_bag_path(path: Path) -> Path:
    """A rosbag2 directory (metadata.yaml) or a single .mcap file, every file of it a regular
    file; else BagError."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_dir():
        meta = path / "metadata.yaml"
        if not meta.exists():
            raise BagError(f"{path}: not a rosbag2 bag (directory without metadata.yaml)")
        _regular_file(meta, "metadata.yaml")
        for f in path.iterdir():
            if f.suffix in (".mcap", ".db3") or f.name.endswith(".mcap.zstd"):
                _regular_file(f, "bag file")
        return path
    if path.suffix != ".mcap":
        raise BagError(f"{path}: not a bag (expected a rosbag2 directory or an .mcap file)")
    _regular_file(path, "bag")
    return path


@dataclass
class BagInputs:
    """Decoded input topics. Times are integer ns (header stamps; ``*_recv`` = bag receive time)."""

    path: Path
    shaft_stamp: np.ndarray
    shaft_recv: np.ndarray
    speed: np.ndarray  #: rad/s (NaN where the joint is missing)
    torque: np.ndarray  #: N·m
    joint_found: np.ndarray  #: bool: the message names the joint
    joint_data: np.ndarray  #: bool: ... and has its velocity and effort
    gear_stamp: np.ndarray
    gear_recv: np.ndarray
    gear: np.ndarray
    shift: np.ndarray
    temp_stamp: np.ndarray
    temp_recv: np.ndarray
    temperature: np.ndarray
    shaft_sec: np.ndarray = None  #: header stamp fields as recorded (int32 sec, uint32 nanosec)
    shaft_nanosec: np.ndarray = None
    bag_start_ns: int = 0  #: receive time of the bag's first message (before slicing)
    #: per shaft sample, why it has no speed/torque ("" if it has); None for JointState input
    shaft_error: np.ndarray | None = None
    messages: dict = field(default_factory=dict)  #: topic -> message count in the slice
    out_speed: np.ndarray = None  #: rad/s, the output joint's speed (NaN where absent)
    out_torque: np.ndarray = None  #: N·m, the output joint's torque (NaN where absent)


def open_reader(path: Path):
    """An open-able ``AnyReader`` for a checked path, errors as BagError."""
    AnyReader = require("rosbags.highlevel").AnyReader

    path = check_bag_path(path)
    try:
        return AnyReader([path], default_typestore=typestore())
    except Exception as exc:  # rosbags raises its own error types for unreadable bags
        raise BagError(f"{path}: cannot open bag ({_one_line(exc)})") from None


#: input role -> (topic as recorded, message type) of the bundled drive-cycle bags
DEFAULT_INPUTS = {
    "input_shaft": ("/input_shaft", "sensor_msgs/msg/JointState"),
    "gear": ("/gear", "gearloss_msgs/msg/GearState"),
    "oil_temperature": ("/oil_temperature", "sensor_msgs/msg/Temperature"),
}


def input_roles(topics: dict | None = None, types: dict | None = None) -> dict:
    """role -> (topic, type) of the inputs to read: the defaults, with ``topics`` (role ->
    name) and ``types`` (role -> message type) applied. With an ``input_shaft`` type of
    ``std_msgs/msg/Float64`` the shaft roles are ``input_speed`` and ``input_torque`` (default
    topics ``/input_speed``, ``/input_torque``). Unknown roles and types a role does not accept
    are :class:`BagError` (one line)."""
    from . import adapters

    topics, types = dict(topics or {}), dict(types or {})
    for role in [*topics, *types]:
        if role not in adapters.ROLES:
            raise BagError(f"unknown input role {role!r} (roles: {', '.join(adapters.ROLES)})")
    try:
        shaft = adapters.shaft_roles(types.get("input_shaft", adapters.JOINT_STATE))
        roles = {}
        for role in (*shaft, "gear", "oil_temperature"):
            default_topic, default_type = DEFAULT_INPUTS.get(
                role, ("/" + role, adapters.DEFAULT_TYPES[role]))
            msgtype = types.get(role, types.get("input_shaft") if role in shaft else None)
            roles[role] = (topics.get(role, default_topic),
                           adapters.check(role, msgtype or default_type))
    except adapters.AdapterError as exc:
        raise BagError(str(exc)) from None
    unused = set(topics) - set(roles)
    if unused:
        raise BagError(f"input role(s) {', '.join(sorted(unused))} not used with input_shaft "
                       f"type {roles[shaft[0]][1]}")
    return roles


def read_inputs(path, joint_name: str = "input_shaft", start_s: float | None = None,
                duration_s: float | None = None, *, topics: dict | None = None,
                types: dict | None = None, torque_timeout_s: float = 0.1,
                output_joint: str = "output_shaft", columnar: bool | None = None) -> BagInputs:
    """Read the input topics of a drive-cycle bag.

    ``topics`` (role -> topic name) and ``types`` (role -> message type) choose the inputs
    (:func:`input_roles`); every message is decoded by :mod:`gearloss_ros.adapters`, one dispatch
    by role. Messages without a header are timed by their bag receive time. ``start_s`` /
    ``duration_s`` select a window of bag (receive) time relative to the bag's first message.
    The ``output_joint`` (measured output shaft, same JointState message) is read where present
    (NaN elsewhere, and always NaN with separate Float64 speed/torque inputs). Raises
    :class:`BagError` for unreadable bags, missing topics or unexpected types.

    ``columnar`` (default: whenever the inputs are JointState, GearState and Temperature in MCAP
    files) decodes the messages column-wise from the bytes the integrity check read
    (:func:`gearloss_ros.cdr_columns.decode`) instead of message by message with ``rosbags``;
    the two give the same arrays (tests/test_analyze_evaluator.py).
    """
    from . import adapters

    path = Path(path)
    roles = input_roles(topics, types)
    role_of = {topic: role for role, (topic, _) in roles.items()}
    if len(role_of) != len(roles):
        raise BagError("two input roles on one topic: "
                       + ", ".join(f"{r}={t}" for r, (t, _) in roles.items()))
    decode = {role: adapters.decoder(role, msgtype) for role, (_, msgtype) in roles.items()}
    pair_mode = "input_speed" in roles
    check_bag_path(path)
    # the integrity check first (the one gearloss-replay runs too): CRCs and counts, so that
    # every kind of damage gets the same message
    # the default message types are decoded column-wise from the checked chunks' bytes
    # (cdr_columns.decode): one pass over the file instead of a second one message by message
    if columnar is None:
        columnar = all(roles[r][1] == DEFAULT_INPUTS[r][1] for r in roles
                       if r in DEFAULT_INPUTS) and not pair_mode
    columnar = bool(columnar) and not pair_mode and bag_files(path) != []
    report = check_integrity(path, collect=columnar)
    reader = open_reader(path)
    shaft: list = []
    gear: list = []
    temp: list = []
    counts = {role: 0 for role in roles}
    torque: adapters.ScalarSample | None = None
    shaft_errors: list[str] = []
    try:
        with reader:
            conns = {}
            for c in reader.connections:
                conns.setdefault(c.topic, []).append(c)
            for role, (topic, msgtype) in roles.items():
                if topic not in conns:
                    have = ", ".join(sorted(conns)) or "none"
                    raise BagError(f"{path}: topic {topic} missing (input {role}; "
                                   f"bag has: {have})")
                for c in conns[topic]:
                    if c.msgtype != msgtype:
                        raise BagError(f"{path}: topic {topic} has type {c.msgtype}, "
                                       f"expected {msgtype}")
            bag_start = int(reader.start_time)
            lo = None if start_s is None else bag_start + int(round(start_s * 1e9))
            hi = None
            if duration_s is not None:
                hi = (lo if lo is not None else bag_start) + int(round(duration_s * 1e9))
            sel = [c for _, (t, _) in roles.items() for c in conns[t]]
            kw = {}
            if lo is not None:
                kw["start"] = lo
            if hi is not None:
                kw["stop"] = hi
            if columnar:
                assert report is not None and report.messages is not None
                cols = _columnar_inputs(report.messages, roles, joint_name, output_joint, lo, hi)
                counts = cols.pop("counts")
            for conn, recv, raw in ([] if columnar else
                                    reader.messages(connections=sel, **kw)):
                role = role_of[conn.topic]
                counts[role] += 1
                m = reader.deserialize(raw, conn.msgtype)
                v = decode[role](m, int(recv), joint_name)
                if role == "input_shaft":
                    # has: 0 the message does not name the joint (another joint's message),
                    # 1 it names it without data, 2 data
                    names = list(m.name)
                    has = 0 if joint_name not in names else (1 if v.error else 2)
                    wo = to = np.nan
                    if output_joint in names:
                        k = names.index(output_joint)
                        if k < len(m.velocity) and k < len(m.effort):
                            wo, to = float(m.velocity[k]), float(m.effort[k])
                    shaft.append((v.stamp_ns, recv, v.speed, v.torque, has,
                                  int(m.header.stamp.sec), int(m.header.stamp.nanosec), wo, to))
                elif role == "input_torque":
                    torque = v
                elif role == "input_speed":
                    s = adapters.pair_speed_torque(v, torque, torque_timeout_s)
                    sec, nsec = divmod(int(s.stamp_ns), 1_000_000_000)
                    shaft.append((s.stamp_ns, recv, s.speed, s.torque, 1 if s.error else 2,
                                  sec, nsec, np.nan, np.nan))
                    shaft_errors.append(s.error)
                elif role == "gear":
                    gear.append((v.stamp_ns, recv, v.gear, v.shift_in_progress))
                else:
                    temp.append((v.stamp_ns, recv, v.temperature_c))
    except BagError:
        raise
    except Exception as exc:  # truncated chunk, bad CRC, undecodable message, ...
        raise BagError(f"{path}: corrupt or truncated bag ({_one_line(exc)})") from None
    for role, (topic, _) in roles.items():
        scanned = report.count_in(topic, lo, hi) if report is not None else None
        if scanned is not None and scanned != counts[role]:
            raise BagError(f"{path}: corrupt bag: {topic} has {scanned} messages in "
                           f"its chunks but {counts[role]} through its index")
    shaft_topic = roles["input_speed" if pair_mode else "input_shaft"][0]
    if columnar:
        return _inputs_from_columns(path, cols, bag_start, counts, roles, lo, hi, shaft_topic)
    if not shaft:
        raise BagError(f"{path}: no {shaft_topic} messages"
                       + (" in the selected window" if lo is not None or hi is not None else ""))

    def cols(rows, n):
        if not rows:
            return [np.zeros(0, dtype=np.int64)] * 2 + [np.zeros(0)] * (n - 2)
        return [np.array(c) for c in zip(*rows)]

    s = cols(shaft, 9)
    g = cols(gear, 4)
    tt = cols(temp, 3)
    has = s[4].astype(int)
    return BagInputs(
        path=path, shaft_stamp=s[0].astype(np.int64), shaft_recv=s[1].astype(np.int64),
        speed=s[2].astype(float), torque=s[3].astype(float),
        joint_found=has >= 1, joint_data=has == 2,
        shaft_sec=s[5].astype(np.int64), shaft_nanosec=s[6].astype(np.int64),
        out_speed=s[7].astype(float), out_torque=s[8].astype(float),
        gear_stamp=g[0].astype(np.int64), gear_recv=g[1].astype(np.int64),
        gear=g[2].astype(int), shift=g[3].astype(bool),
        temp_stamp=tt[0].astype(np.int64), temp_recv=tt[1].astype(np.int64),
        temperature=tt[2].astype(float), bag_start_ns=bag_start,
        messages={topic: counts[role] for role, (topic, _) in roles.items()},
        shaft_error=np.array(shaft_errors, dtype=object) if pair_mode else None)


def _columnar_inputs(messages, roles, joint_name: str, output_joint: str, lo, hi) -> dict:
    """The default input types (JointState, GearState, Temperature) of the collected messages
    (topic, log time, CDR) in bag time [lo, hi), decoded column-wise: the values the adapters
    give message by message (:func:`gearloss_ros.adapters.decode`)."""
    from . import cdr_columns

    ts = typestore()
    by_topic: dict[str, list] = {topic: [] for topic, _ in roles.values()}
    for topic, t, data in messages:
        lst = by_topic.get(topic)
        if lst is not None and (lo is None or t >= lo) and (hi is None or t < hi):
            lst.append((t, data))
    out: dict = {"counts": {role: len(by_topic[topic]) for role, (topic, _) in roles.items()}}
    for role, (topic, msgtype) in roles.items():
        rows = by_topic[topic]
        n = len(rows)
        recv = np.fromiter((t for t, _ in rows), dtype=np.int64, count=n)
        try:
            groups = cdr_columns.decode(ts, msgtype, [d for _, d in rows])
        except (ValueError, UnicodeDecodeError, struct_error) as exc:
            raise BagError(f"topic {topic}: undecodable {msgtype} message ({exc})") from None
        sec = np.zeros(n, np.int64)
        nsec = np.zeros(n, np.int64)
        cols: dict[str, np.ndarray] = {"recv": recv, "sec": sec, "nsec": nsec}
        if role == "input_shaft":
            for k in ("speed", "torque", "out_speed", "out_torque"):
                cols[k] = np.full(n, np.nan)
            cols["has"] = np.zeros(n, np.int64)
        elif role == "gear":
            cols["gear"], cols["shift"] = np.zeros(n, np.int64), np.zeros(n, bool)
        else:
            cols["temperature"] = np.full(n, np.nan)
        for idx, c in groups:
            stamp = c["header"]["stamp"]
            sec[idx], nsec[idx] = stamp["sec"], stamp["nanosec"]
            if role == "gear":
                cols["gear"][idx], cols["shift"][idx] = c["gear"], c["shift_in_progress"]
            elif role == "oil_temperature":
                cols["temperature"][idx] = c["temperature"]
            else:
                names = list(c["name"])
                nv, ne = c["velocity"].shape[1], c["effort"].shape[1]
                for joint, keys in ((joint_name, ("speed", "torque")),
                                    (output_joint, ("out_speed", "out_torque"))):
                    if joint not in names:
                        continue
                    j = names.index(joint)
                    if joint == joint_name:  # 1: names it without data, 2: data
                        cols["has"][idx] = 2 if j < nv and j < ne else 1
                    if j < nv and j < ne:
                        cols[keys[0]][idx] = c["velocity"][:, j]
                        cols[keys[1]][idx] = c["effort"][:, j]
        cols["stamp"] = sec * 1_000_000_000 + nsec
        out[role] = cols
    return out


def _inputs_from_columns(path, cols, bag_start, counts, roles, lo, hi, shaft_topic) -> BagInputs:
    sh, g, tt = cols["input_shaft"], cols["gear"], cols["oil_temperature"]
    if sh["recv"].size == 0:
        raise BagError(f"{path}: no {shaft_topic} messages"
                       + (" in the selected window" if lo is not None or hi is not None else ""))
    return BagInputs(
        path=path, shaft_stamp=sh["stamp"], shaft_recv=sh["recv"], speed=sh["speed"],
        torque=sh["torque"], joint_found=sh["has"] >= 1, joint_data=sh["has"] == 2,
        shaft_sec=sh["sec"], shaft_nanosec=sh["nsec"], out_speed=sh["out_speed"],
        out_torque=sh["out_torque"], gear_stamp=g["stamp"], gear_recv=g["recv"],
        gear=g["gear"].astype(int), shift=g["shift"].astype(bool), temp_stamp=tt["stamp"],
        temp_recv=tt["recv"], temperature=tt["temperature"].astype(float),
        bag_start_ns=bag_start,
        messages={topic: counts[role] for role, (topic, _) in roles.items()}, shaft_error=None)


@dataclass
class IntegrityReport:
    """Result of :func:`check_integrity`: messages per topic that passed (``counts``, bag time
    in the window), damaged chunks skipped and the messages lost with them, whether the file(s)
    carry CRCs at all, and — with ``collect`` — the good messages (topic, log time, CDR bytes)."""

    counts: dict
    files: int = 0
    chunks: int = 0
    damaged_chunks: int = 0
    lost_messages: int = 0
    has_crcs: bool = False
    messages: list | None = None
    log_times: dict = field(default_factory=dict)  #: topic -> log times of its good messages

    def count_in(self, topic: str, lo: int | None = None, hi: int | None = None) -> int:
        """Good messages of ``topic`` with bag time in [lo, hi)."""
        t = np.asarray(self.log_times.get(topic, []), dtype=np.int64)
        m = np.ones(t.size, bool)
        if lo is not None:
            m &= t >= lo
        if hi is not None:
            m &= t < hi
        return int(m.sum())

    def describe(self) -> str:
        crc = "chunk CRCs checked" if self.has_crcs else "no CRCs in the file (payload damage "\
            "that still decodes cannot be detected)"
        lost = (f"; {self.damaged_chunks} damaged chunk(s) skipped, {self.lost_messages} "
                "message(s) lost" if self.damaged_chunks else "")
        return f"{sum(self.counts.values())} messages in {self.chunks} chunk(s), {crc}{lost}"


def check_integrity(path, lo: int | None = None, hi: int | None = None, *,
                    skip_damaged: bool = False, collect: bool = False) -> IntegrityReport | None:
    """The integrity check of a bag (one function for ``analyze`` and ``gearloss-replay``).

    Every record of every MCAP file is read in order (:func:`_mcap_records`, the checks of the
    ``mcap`` library's StreamReader in one pass over the bytes): each chunk is
    decompressed and its CRC checked (when the writer stored one), the data-section CRC is checked,
    the messages are counted per topic (bag time in ``[lo, hi)``) and the totals compared with the
    file's statistics record. ``rosbags`` reads through the message indexes (only the chunks they
    point to), so without this a damaged file can lose messages silently; a bag written without
    CRCs (older ``rosbags`` writers) can only be checked for counts and decodability.

    With ``skip_damaged`` a chunk that fails (decompression, CRC, record structure inside) is
    skipped and its messages are counted as lost (statistics minus the messages that passed);
    damage outside chunks (a broken record length) is still an error. ``collect`` keeps the
    good messages for playing them. Returns None if the bag has no MCAP file (sqlite3 storage).
    Raises BagError (one line naming the file) otherwise.
    """
    path = Path(path)
    files = bag_files(path)
    if not files:
        return None
    rep = IntegrityReport(counts={}, files=len(files), messages=[] if collect else None)
    for f in files:
        _regular_file(f, "bag file")
        topics: dict[int, str] = {}
        total: dict[str, int] = {}
        stats = None
        try:
            with open(f, "rb") as fh:
                buf = fh.read()
            for kind, *rec in _mcap_records(buf, validate_data_crc=not skip_damaged):
                if kind == "chunk":
                    rep.chunks += 1
                    rep.has_crcs |= rec[0]["uncompressed_crc"] != 0
                    try:
                        contents = _chunk_contents(rec[0])
                    except Exception:  # noqa: BLE001  decompression, CRC, framing
                        if not skip_damaged:
                            raise
                        rep.damaged_chunks += 1
                        continue
                    _count_chunk(rep, contents, topics, total, lo, hi, collect)
                elif kind == "channel":
                    topics[rec[0]] = rec[1]
                elif kind == "message":   # a message outside chunks (an unchunked file)
                    cid, log_time, data = rec
                    _count_messages(rep, topics, total, np.array([cid], np.int64),
                                    np.array([log_time], np.int64), [data],
                                    np.array([(lo is None or log_time >= lo)
                                              and (hi is None or log_time < hi)]), collect)
                elif kind == "statistics":
                    stats = rec[0]
        except BagError as exc:
            raise BagError(f"{path}: corrupt bag ({exc} in {f.name})") from None
        except OSError as exc:
            raise BagError(f"{f}: {exc.strerror or exc}") from None
        except Exception as exc:  # noqa: BLE001  mcap's errors for damaged files
            raise BagError(f"{path}: corrupt or truncated bag ({_one_line(exc)} in {f.name})") \
                from None
        if stats is not None:
            expected = sum(stats.values())
            passed = sum(total.values())
            if skip_damaged and rep.damaged_chunks:
                rep.lost_messages += max(0, expected - passed)
            else:
                for cid, n in stats.items():
                    topic = topics.get(cid, f"channel {cid}")
                    if total.get(topic, 0) != n:
                        raise BagError(f"{path}: corrupt bag: {topic} has {total.get(topic, 0)}"
                                       f" messages but its statistics record says {n}")
        elif rep.damaged_chunks:
            raise BagError(f"{path}: {rep.damaged_chunks} damaged chunk(s) in {f.name} and no "
                           "statistics record: the number of lost messages is unknown")
    if collect:
        rep.messages.sort(key=operator.itemgetter(1))   # stable: by log time, else as recorded
    return rep


def _count_chunk(rep: IntegrityReport, contents: tuple, topics: dict, total: dict, lo, hi,
                 collect: bool) -> None:
    """The records of one chunk (:func:`_chunk_contents`) into the report, as the record loop
    of :func:`check_integrity` counts them one by one: a channel record defines its topic for
    the messages after it; a message's channel must be defined; messages are counted per topic,
    their log times kept, and — in [lo, hi) — collected in record order."""
    channels, cids, log_times, datas = contents
    inside = np.ones(cids.size, bool)
    if lo is not None:
        inside &= log_times >= lo
    if hi is not None:
        inside &= log_times < hi
    a = 0
    for at, cid, topic in [*channels, (cids.size, None, None)]:
        if at > a:   # the messages between two channel records
            seg = slice(a, at)
            _count_messages(rep, topics, total, cids[seg], log_times[seg], datas[seg],
                            inside[seg], collect)
        a = at
        if cid is not None:
            topics[cid] = topic


def _count_messages(rep: IntegrityReport, topics: dict, total: dict, cids, log_times, datas,
                    inside, collect: bool) -> None:
    """Messages of one stretch without channel records (see :func:`_count_chunk`)."""
    names = {}
    for cid in dict.fromkeys(cids.tolist()):   # in the order of their first message
        topic = topics.get(cid)
        if topic is None:
            raise BagError(f"message on unknown channel {cid}")
        names[cid] = topic
        mine = cids == cid
        total[topic] = total.get(topic, 0) + int(mine.sum())
        rep.log_times.setdefault(topic, []).extend(log_times[mine].tolist())
        n_in = int(np.count_nonzero(mine & inside))
        if n_in:
            rep.counts[topic] = rep.counts.get(topic, 0) + n_in
    if collect:
        keep = range(cids.size) if inside.all() else np.flatnonzero(inside).tolist()
        ids, times = cids.tolist(), log_times.tolist()
        rep.messages.extend((names[ids[i]], times[i], datas[i]) for i in keep)


class McapFormatError(ValueError):
    """A damaged MCAP file: bad magic, a record running past the end, a CRC that fails, a
    chunk whose records do not fit it."""


_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_STATISTICS, _OP_DATA_END = 0x0B, 0x0F
#: records longer than this are refused (a damaged length field would read the whole file)
RECORD_SIZE_LIMIT = 1 << 30


def _str_at(buf, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


def _mcap_records(buf: bytes, validate_data_crc: bool = True):
    """The records of an MCAP file in order, as tuples: ("chunk", fields), ("channel", id,
    topic), ("message", channel id, log time, data), ("statistics", {channel id: count});
    others are skipped. The leading and trailing magic, every record's length (within the file
    and :data:`RECORD_SIZE_LIMIT`) and — with ``validate_data_crc`` — the data-section CRC of
    the Data End record are checked (the checks of the ``mcap`` library's StreamReader, in
    one pass over the bytes instead of one Python object per record)."""
    import zlib

    if buf[:8] != MCAP_MAGIC:
        raise McapFormatError("not an MCAP file (bad magic)")
    pos, n = 8, len(buf)
    while True:
        if pos + 9 > n:
            raise McapFormatError(f"truncated: no record header at offset {pos}")
        op = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        body = pos + 9
        if length > RECORD_SIZE_LIMIT:
            raise McapFormatError(f"record at offset {pos} claims {length} bytes")
        if body + length > n:
            raise McapFormatError(f"truncated: record at offset {pos} runs past the end")
        if op == _OP_CHUNK:
            t0, t1, usize, crc = struct.unpack_from("<QQQI", buf, body)
            comp, p = _str_at(buf, body + 28)
            (rlen,) = struct.unpack_from("<Q", buf, p)
            if p + 8 + rlen > body + length:
                raise McapFormatError(f"chunk at offset {pos}: records beyond the chunk")
            yield ("chunk", {"offset": pos, "uncompressed_size": usize, "uncompressed_crc": crc,
                             "compression": comp, "data": buf[p + 8:p + 8 + rlen]})
        elif op == _OP_CHANNEL:
            (cid,) = struct.unpack_from("<H", buf, body + 0)
            topic, _ = _str_at(buf, body + 4)
            yield ("channel", cid, topic)
        elif op == _OP_MESSAGE:
            cid, _, log_time = struct.unpack_from("<HIQ", buf, body)
            yield ("message", cid, log_time, buf[body + 22:body + length])
        elif op == _OP_STATISTICS:
            # after message_count u64, schema_count u16, channel/attachment/metadata/chunk
            # counts u32, message start/end times u64: the map's byte length, (u16, u64) pairs
            (k,) = struct.unpack_from("<I", buf, body + 42)
            pairs = np.frombuffer(buf[body + 46:body + 46 + k], dtype=np.dtype(
                [("id", "<u2"), ("count", "<u8")]))
            yield ("statistics", {int(a): int(b) for a, b in zip(pairs["id"], pairs["count"])})
        elif op == _OP_DATA_END:
            (crc,) = struct.unpack_from("<I", buf, body)
            if validate_data_crc and crc != 0 and crc != zlib.crc32(buf[:pos]):
                raise McapFormatError(f"CRC validation failed for the data section (expected "
                                      f"{crc}, calculated {zlib.crc32(buf[:pos])})")
        elif op == _OP_FOOTER:
            if buf[body + length:body + length + 8] != MCAP_MAGIC:
                raise McapFormatError("truncated: no magic after the footer")
            return
        pos = body + length


def _chunk_contents(chunk: dict) -> tuple:
    """The channel and message records of a chunk (decompressed, its CRC checked), walked record
    by record with only the positions noted; the messages' fields are then read with numpy.
    Returns (channels [(index of the next message, channel id, topic)], channel ids (u16 array),
    log times (int64 array), message datas [bytes])."""
    data = _chunk_data(chunk)
    pos, n = 0, len(data)
    unpack = struct.unpack_from
    starts: list[int] = []
    ends: list[int] = []
    channels = []
    while pos < n:
        if pos + 9 > n:
            raise McapFormatError(f"chunk at offset {chunk['offset']}: truncated record")
        op = data[pos]
        (length,) = unpack("<Q", data, pos + 1)
        body = pos + 9
        end = body + length
        if end > n:
            raise McapFormatError(f"chunk at offset {chunk['offset']}: record beyond its end")
        if op == _OP_MESSAGE:
            starts.append(body)
            ends.append(end)
        elif op == _OP_CHANNEL:
            (cid,) = unpack("<H", data, body)
            topic, _ = _str_at(data, body + 4)
            channels.append((len(starts), cid, topic))
        pos = end
    b = np.array(starts, dtype=np.int64)
    e = np.array(ends, dtype=np.int64)
    if b.size and int((e - b).min()) < 14:   # channel id u16, sequence u32, log time u64
        raise McapFormatError(f"chunk at offset {chunk['offset']}: a message record shorter "
                              "than its header")
    raw = np.frombuffer(data, dtype=np.uint8)
    cids = raw[b].astype(np.uint16) | (raw[b + 1].astype(np.uint16) << 8)
    log_times = np.ascontiguousarray(raw[(b + 6)[:, None] + np.arange(8)]).view("<u8")[:, 0] \
        if b.size else np.zeros(0, np.uint64)
    datas = [data[i + 22:j] for i, j in zip(starts, ends)]
    return channels, cids.astype(np.int64), log_times.astype(np.int64), datas


def _chunk_data(chunk: dict) -> bytes:
    """A chunk's records, decompressed, its CRC checked."""
    import zlib

    data = chunk["data"]
    if chunk["compression"] == "zstd":
        data = require("zstandard").decompress(data, max_output_size=chunk["uncompressed_size"])
    elif chunk["compression"] not in ("", "none"):
        raise McapFormatError(f"unsupported chunk compression {chunk['compression']!r}")
    if chunk["uncompressed_crc"] != 0 and zlib.crc32(data) != chunk["uncompressed_crc"]:
        raise McapFormatError(f"CRC validation failed for the chunk at offset "
                              f"{chunk['offset']} (expected {chunk['uncompressed_crc']}, "
                              f"calculated {zlib.crc32(data)})")
    return data


def latest_index(event_times: np.ndarray, query_times: np.ndarray) -> np.ndarray:
    """Index of the latest event at or before each query time (-1 if none); events in any order
    (ties: the one recorded last wins)."""
    order = np.argsort(event_times, kind="stable")
    k = np.searchsorted(event_times[order], query_times, side="right") - 1
    return np.where(k >= 0, order[np.clip(k, 0, None)], -1)


#: QoS offered by the writers of a bag topic (what rosbag2 records): reliable, keep last 10
def qos(reliable: bool = True, depth: int = 10):
    """A rosbags ``Qos`` (volatile, keep-last ``depth``, no deadlines)."""
    i = require("rosbags.interfaces")
    zero = i.QosTime(0, 0)
    return i.Qos(i.QosHistory.KEEP_LAST, depth,
                 i.QosReliability.RELIABLE if reliable else i.QosReliability.BEST_EFFORT,
                 i.QosDurability.VOLATILE, zero, zero, i.QosLiveliness.AUTOMATIC, zero, False)


def _yaml_text(data) -> str:
    from io import StringIO

    YAML = require("ruamel.yaml").YAML
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    buf = StringIO()
    yaml.dump(data, buf)
    return buf.getvalue()


ROS_DISTRO = "jazzy"


MCAP_MAGIC = b"\x89MCAP0\r\n"
#: the fixed part of an MCAP Message record: opcode, record length, channel id, sequence, log
#: time, publish time (then the data)
_MESSAGE_HEADER = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"),
                            ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])


def _write_mcap(fh, schemas: list, channels: list, channel_of: np.ndarray,
                log_time: np.ndarray, datas: list, metadata: tuple[str, dict], *,
                chunk_size: int, compress: bool) -> None:
    """An MCAP file as the ``mcap`` library's Writer writes it (header; schemas and channels in
    the first chunk; chunks of ``chunk_size`` bytes of records with CRCs, each followed by its
    message indexes; a metadata record; data end with the data-section CRC; the summary —
    schemas, channels, statistics, chunk, attachment and metadata indexes, summary offsets —,
    the footer with the summary CRC), but with the message records of a chunk assembled in
    bulk: the fixed 31 bytes of every record from one numpy array, not one Python record
    object per message. Records other than messages are the library's own classes."""
    import zlib

    rec = require("mcap.records")
    ds = require("mcap.data_stream")
    opcode = require("mcap.opcode").Opcode
    zstd = require("zstandard") if compress else None

    def record(r) -> bytes:
        b = ds.RecordBuilder()
        r.write(b)
        return b.end()

    state = {"pos": 0, "crc": 0}

    def emit(b: bytes, data_section: bool = True) -> None:
        if data_section:
            state["crc"] = zlib.crc32(b, state["crc"])
        fh.write(b)
        state["pos"] += len(b)

    emit(MCAP_MAGIC)
    emit(record(rec.Header(profile="ros2", library="gearloss")))
    schema_recs = [rec.Schema(id=i, name=nm, encoding="ros2msg", data=d) for i, nm, d in schemas]
    channel_recs = [rec.Channel(id=i, schema_id=sid, topic=t, message_encoding="cdr",
                                metadata=md) for i, sid, t, md in channels]
    # in the order the Writer registers them: each channel after its schema
    by_id = {r.id: r for r in schema_recs}
    order: list = []
    for c in channel_recs:
        if by_id[c.schema_id] not in order:
            order.append(by_id[c.schema_id])
        order.append(c)
    first = b"".join(record(r) for r in order)
    n = len(datas)
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=n)
    head = np.zeros(n, dtype=_MESSAGE_HEADER)
    head["opcode"] = int(opcode.MESSAGE)
    head["length"] = lengths + _MESSAGE_HEADER.itemsize - 9
    head["channel"] = channel_of
    head["sequence"] = np.arange(n) & 0xFFFFFFFF
    head["log_time"] = log_time
    head["publish_time"] = log_time
    hb = head.tobytes()
    hs = _MESSAGE_HEADER.itemsize
    size = lengths + hs
    ends = np.cumsum(size)
    chunk_indexes = []
    meta = record(rec.Metadata(name=metadata[0], metadata=metadata[1]))
    meta_start = 0
    # chunk boundaries: a chunk ends with the message that takes its records beyond chunk_size
    # (the Writer's rule)
    bounds = []
    a = 0
    while a < n:
        base = (ends[a - 1] if a else 0) - (len(first) if a == 0 else 0)
        b = min(n, int(np.searchsorted(ends, base + chunk_size, side="right")) + 1)
        bounds.append((a, b, base))
        a = b

    def body_of(a: int, b: int) -> tuple[bytes, bytes, int]:
        heads = [hb[i * hs:(i + 1) * hs] for i in range(a, b)]
        body = b"".join(itertools.chain([first] if a == 0 else [],
                                        itertools.chain.from_iterable(zip(heads, datas[a:b]))))
        return body, (zstd.compress(body) if zstd is not None else body), zlib.crc32(body)

    import itertools
    from concurrent.futures import ThreadPoolExecutor

    # chunks are compressed and their CRCs computed by two threads (zstd and zlib release the
    # GIL), at most four chunks ahead
    pool = ThreadPoolExecutor(max_workers=2)
    pending = [pool.submit(body_of, a, b) for a, b, _ in bounds[:4]]
    for k, (a, b, base) in enumerate(bounds):
        body, data, body_crc = pending.pop(0).result()
        if k + 4 < len(bounds):
            pending.append(pool.submit(body_of, *bounds[k + 4][:2]))
        offsets = (ends[a:b] - size[a:b]) - base
        t0, t1 = int(log_time[a:b].min()), int(log_time[a:b].max())
        chunk = rec.Chunk(compression="zstd" if zstd is not None else "", data=data,
                          message_start_time=t0, message_end_time=t1,
                          uncompressed_crc=body_crc, uncompressed_size=len(body))
        chunk_bytes = record(chunk)
        if b == n:   # the Writer writes the metadata while the last chunk is still open
            meta_start = state["pos"]
            emit(meta)
        chunk_start = state["pos"]
        emit(chunk_bytes)
        index_start = state["pos"]
        offsets_by_channel = {}
        ch = channel_of[a:b]
        for c in dict.fromkeys(ch.tolist()):
            sel = ch == c
            pairs = np.column_stack([log_time[a:b][sel], offsets[sel]]).astype("<u8").tobytes()
            offsets_by_channel[c] = state["pos"]
            emit(struct.pack("<BQHI", int(opcode.MESSAGE_INDEX), 2 + 4 + len(pairs), c,
                             len(pairs)) + pairs)
        chunk_indexes.append(rec.ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=chunk_start,
            chunk_length=len(chunk_bytes), message_index_offsets=offsets_by_channel,
            message_index_length=state["pos"] - index_start,
            compression=chunk.compression, compressed_size=len(data),
            uncompressed_size=len(body)))
    pool.shutdown()
    if n == 0:
        meta_start = state["pos"]
        emit(meta)
    emit(record(rec.DataEnd(data_section_crc=state["crc"])), data_section=False)
    # channels with messages, in the order of their first message (as the Writer counts them)
    ids, first_at, k = np.unique(channel_of, return_index=True, return_counts=True)
    counts = {int(ids[j]): int(k[j]) for j in np.argsort(first_at)}
    stats = rec.Statistics(
        message_count=n, schema_count=len(schemas), channel_count=len(channels),
        attachment_count=0, metadata_count=1, chunk_count=len(chunk_indexes),
        message_start_time=int(log_time.min()) if n else 0,
        message_end_time=int(log_time.max()) if n else 0,
        channel_message_counts=counts)
    summary_start = state["pos"]
    groups = [(opcode.SCHEMA, schema_recs), (opcode.CHANNEL, channel_recs),
              (opcode.STATISTICS, [stats]), (opcode.CHUNK_INDEX, chunk_indexes),
              (opcode.ATTACHMENT_INDEX, []),
              (opcode.METADATA_INDEX, [rec.MetadataIndex(offset=meta_start, length=len(meta),
                                                         name=metadata[0])])]
    summary = b""
    offsets_rec = []
    for op, items in groups:
        g = b"".join(record(r) for r in items)
        offsets_rec.append(rec.SummaryOffset(group_opcode=int(op),
                                             group_start=summary_start + len(summary),
                                             group_length=len(g)))
        summary += g
    summary_offset_start = summary_start + len(summary)
    summary += b"".join(record(r) for r in offsets_rec)
    summary_crc = zlib.crc32(struct.pack("<BQQQ", int(opcode.FOOTER), 8 + 8 + 4, summary_start,
                                         summary_offset_start), zlib.crc32(summary))
    emit(summary, data_section=False)
    emit(record(rec.Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                           summary_crc=summary_crc)), data_section=False)
    emit(MCAP_MAGIC, data_section=False)


def write_bag(path: Path, topics: dict, rows, *, custom: dict[str, str] | None = None,
              compress: bool = True, chunk_size: int = 1 << 20) -> dict[str, int]:
    """Write a rosbag2 (version 9) MCAP bag at ``path`` (a directory that must not exist).

    ``topics``: name -> (msgtype, [rosbags Qos, ...]); ``rows``: iterable of
    (topic, log_time_ns, CDR bytes) in log-time order. Written as the ``mcap`` library writes
    it (:func:`_write_mcap`, message records in bulk): chunks (zstd unless ``compress`` is
    False) with CRCs, a data-section CRC, statistics and indexes; schemas ``ros2msg`` with the
    full definitions, channel metadata ``offered_qos_profiles`` and ``topic_type_hash``.
    ``custom`` goes into metadata.yaml's ``custom_data`` (values as given: callers pass paths
    as the user gave them, not resolved machine paths). Returns the message count per topic.
    """
    chan, times, datas = [], [], []
    channel_id = {t: k for k, t in enumerate(topics, 1)}
    for t, log_time, data in rows:
        chan.append(channel_id[t])
        times.append(int(log_time))
        datas.append(data if isinstance(data, bytes) else bytes(data))
    return _write_bag(path, topics, np.array(chan, dtype=np.int64),
                      np.array(times, dtype=np.int64), datas, custom=custom, compress=compress,
                      chunk_size=chunk_size)


def write_topic(path: Path, topic: str, msgtype: str, qos_profiles: list, log_times,
                datas: list, *, custom: dict[str, str] | None = None, compress: bool = True,
                chunk_size: int = 1 << 20) -> dict[str, int]:
    """:func:`write_bag` of one topic given as arrays: ``log_times`` (ns, in order) and the CDR
    ``datas`` (bytes-like: bytes or memoryviews) of its messages — the same file, without a
    Python row per message."""
    times = np.asarray(log_times, dtype=np.int64)
    if times.shape != (len(datas),):
        raise ValueError(f"{len(datas)} messages but log times of shape {times.shape}")
    return _write_bag(path, {topic: (msgtype, qos_profiles)}, np.ones(times.size, np.int64),
                      times, datas, custom=custom, compress=compress, chunk_size=chunk_size)


def _write_bag(path: Path, topics: dict, chan_a: np.ndarray, times_a: np.ndarray, datas: list,
               *, custom, compress: bool, chunk_size: int) -> dict[str, int]:
    """:func:`write_bag` of messages as arrays: channel id (1-based position in ``topics``) and
    log time of each message, and its CDR bytes."""
    metadata_mod = require("rosbags.rosbag2.metadata")
    ts = typestore()
    path = Path(path)
    try:
        path.mkdir(parents=False)
    except OSError as exc:
        raise BagError(f"{path}: cannot create the bag directory ({exc.strerror or exc})") \
            from None
    name = f"{path.name}.mcap"
    hashes = {t: ts.hash_rihs01(mt) for t, (mt, _) in topics.items()}
    qos_dump = {t: metadata_mod.dump_qos_v9(list(q)) for t, (_, q) in topics.items()}
    schema_ids: dict[str, int] = {}
    schemas, channels = [], []
    channel_id: dict[str, int] = {}
    for t, (mt, _) in topics.items():
        if mt not in schema_ids:
            msgdef, _ = ts.generate_msgdef(mt, ros_version=2)
            schema_ids[mt] = len(schemas) + 1
            schemas.append((schema_ids[mt], mt, msgdef.encode()))
        channel_id[t] = len(channels) + 1
        channels.append((channel_id[t], schema_ids[mt], t,
                         {"offered_qos_profiles": _yaml_text(qos_dump[t]).strip(),
                          "topic_type_hash": hashes[t]}))
    counts = {t: int(np.count_nonzero(chan_a == channel_id[t])) for t in topics}
    total = int(times_a.size)
    start = int(times_a.min()) if total else 0
    duration = int(times_a.max()) - start if total else 0
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t, "type": mt, "serialization_format": "cdr",
                                "offered_qos_profiles": qos_dump[t],
                                "type_description_hash": hashes[t]},
             "message_count": counts[t]} for t, (mt, _) in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": dict(custom) if custom else None,
        "ros_distro": ROS_DISTRO,
    }
    with open(path / name, "wb") as fh:
        _write_mcap(fh, schemas, channels, chan_a, times_a, datas,
                    ("rosbag2", {"serialized_metadata": _yaml_text(info).strip(),
                                 "ros_distro": ROS_DISTRO}),
                    chunk_size=chunk_size, compress=compress)
    (path / "metadata.yaml").write_text(_yaml_text({"rosbag2_bagfile_information": info}),
                                        encoding="utf-8")
    return counts


def write_messages(path: Path, topic: str, msgtype: str, stamps_ns, messages, *,
                   custom: dict[str, str] | None = None, compress: bool = True) -> None:
    """Write one topic of rosbags messages as a rosbag2 MCAP bag at ``path`` (see
    :func:`write_bag`), bag time = ``stamps_ns``."""
    ts = typestore()
    rows = ((topic, int(t), ts.serialize_cdr(m, msgtype)) for t, m in zip(stamps_ns, messages))
    write_bag(path, {topic: (msgtype, [qos(True, 100)])}, rows, custom=custom, compress=compress)
