"""Columnar CDR: many ROS 2 messages of one type serialized at once with numpy.

ROS 2 messages are CDR (XCDR1, little endian: the 4-byte encapsulation header ``00 01 00 00``,
then the fields in order, each primitive aligned to its size up to 8 relative to the start of
the data; strings as ``uint32`` length including the terminating NUL, the bytes and the NUL;
sequences as ``uint32`` count and the elements). Messages whose strings and sequence lengths are
the same have the same byte layout: only the numbers differ. :func:`serialize` lays one such
*group* out once, from the type's field definitions in the ``rosbags`` typestore, and writes the
numbers of all m messages with one strided numpy assignment per numeric field — instead of m
Python serializations. The bytes are those ``rosbags``' ``serialize_cdr`` writes (asserted by
tests/test_analyze_evaluator.py).

A *column message* is the message as a dict (nested messages as dicts, a sequence of messages
as a list of dicts) in which every numeric field is either a scalar (the same for all messages)
or an array over the m messages (shape (m,); a numeric sequence (m, L) or (L,)), and every
string and every sequence length is the same for the group.
"""

from __future__ import annotations

import struct

import numpy as np

#: numpy dtype of each ROS primitive (little endian)
PRIMITIVES = {"bool": "?", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1",
              "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4",
              "int64": "<i8", "uint64": "<u8", "float32": "<f4", "float64": "<f8"}
ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


class _Layout:
    """The fixed bytes of one group (strings, lengths, constants, zeros where numbers go) and
    the numeric slots (offset in the message, dtype, values)."""

    def __init__(self, fielddefs, every_number: bool = False):
        self.fielddefs = fielddefs
        self.fixed = bytearray(ENCAPSULATION)
        #: (offset, dtype, values, count, path in the column message)
        self.slots: list[tuple[int, np.dtype, object, int | None, tuple]] = []
        #: a slot for every numeric field, also those with one value for the group
        #: (:class:`Template`: written on every use, not part of the fixed bytes)
        self.every_number = every_number

    def _align(self, n: int) -> None:
        self.fixed += b"\0" * (-(len(self.fixed) - len(ENCAPSULATION)) % n)

    def string(self, s: str) -> None:
        b = str(s).encode() + b"\0"
        self._align(4)
        self.fixed += struct.pack("<I", len(b)) + b

    def numbers(self, typename: str, value, count: int | None, path: tuple = ()) -> None:
        """A primitive (count None) or ``count`` of them (a sequence's or array's elements)."""
        dt = np.dtype(PRIMITIVES[typename])
        if count == 0:
            return
        self._align(min(dt.itemsize, 8))
        off = len(self.fixed)
        v = np.asarray(value)
        per_message = v.ndim == (1 if count is None else 2)
        if per_message or self.every_number:
            self.fixed += b"\0" * (dt.itemsize * (count or 1))
            self.slots.append((off, dt, v, count, path))
        else:   # the same for every message: part of the fixed bytes
            self.fixed += np.broadcast_to(v.astype(dt), (count,) if count else ()).tobytes()

    def message(self, typename: str, value: dict, path: tuple = ()) -> None:
        for name, (nodetype, desc) in self.fielddefs[typename][1]:
            self.field(nodetype, desc, value[name], f"{typename}.{name}", path + (name,))

    def field(self, nodetype, desc, value, where: str, path: tuple = ()) -> None:
        kind = int(nodetype)
        if kind == 1:  # BASE
            t = desc[0]
            if t == "string":
                self.string(value)
            else:
                self.numbers(t, value, None, path)
        elif kind == 2:  # NAME: a nested message
            self.message(desc, value, path)
        elif kind in (3, 4):  # ARRAY (fixed length), SEQUENCE (uint32 count first)
            (sub_kind, sub_desc), _ = desc
            n = len(value) if np.ndim(value) <= 1 or isinstance(value, list) else \
                np.shape(value)[-1]
            if kind == 4:
                self._align(4)
                self.fixed += struct.pack("<I", n)
            if int(sub_kind) == 1 and sub_desc[0] != "string":
                self.numbers(sub_desc[0], value, n, path)
            else:
                for i, item in enumerate(value):
                    self.field(sub_kind, sub_desc, item, where, path + (i,))
        else:
            raise ValueError(f"{where}: field kind {nodetype} is not supported")


def serialize(typestore, msgtype: str, value: dict, m: int) -> np.ndarray:
    """The CDR bytes of m messages of ``msgtype`` that share one layout, as an (m, size) uint8
    array (row i = message i). ``value``: the column message (see the module docstring)."""
    lay = _Layout(typestore.fielddefs)
    lay.message(msgtype, value)
    size = len(lay.fixed)
    buf = np.empty((m, size), dtype=np.uint8)
    buf[:] = np.frombuffer(bytes(lay.fixed), dtype=np.uint8)
    for off, dt, v, _, _ in lay.slots:
        shape = (m,) + v.shape[1:]
        strides = (size,) + ((dt.itemsize,) if v.ndim == 2 else ())
        view = np.ndarray(shape, dtype=dt, buffer=buf, offset=off, strides=strides)
        if v.shape[0] != m:
            raise ValueError(f"{msgtype}: a column of {v.shape[0]} values for {m} messages")
        view[...] = v
    return buf


class Template:
    """The byte layout of a group laid out once, for groups whose strings and sequence lengths
    recur (the live node's batches: one layout per gear, status and evaluator), where
    :func:`serialize` lays the group out again on every call.

    Built from one column message of the group (:class:`_Layout` with a slot for every
    numeric field, so that no number is frozen into the fixed bytes); :meth:`write` takes a
    column message with the same strings and sequence lengths — which the caller guarantees,
    e.g. by keying its templates by them — and writes its numbers: the float64 fields that are
    one number per message (most of a loss message) with one fancy assignment into a float64
    view of the buffer, the others slot by slot. The bytes equal :func:`serialize`'s (asserted
    by tests/test_node_evaluator.py)."""

    def __init__(self, typestore, msgtype: str, value: dict):
        lay = _Layout(typestore.fielddefs, every_number=True)
        lay.message(msgtype, value)
        self.size = len(lay.fixed)
        # rows padded to 8 bytes: a row's data (after the 4-byte encapsulation) starts 8-aligned
        self.stride = -(-self.size // 8) * 8
        self.fixed = np.frombuffer(bytes(lay.fixed), dtype=np.uint8)
        f8 = np.dtype("<f8")
        scalar = [(off, path) for off, dt, _, count, path in lay.slots
                  if dt == f8 and count is None]
        # CDR aligns a float64 to 8 bytes from the start of the data (offset 4)
        assert all((off - len(ENCAPSULATION)) % 8 == 0 for off, _ in scalar)
        # grouped by the message that holds them (a stage, a mesh): write() looks each holder
        # up once and takes its fields by key
        by_holder: dict[tuple, list] = {}
        for off, path in scalar:
            by_holder.setdefault(path[:-1], []).append((off, path))
        grouped = [slot for slots in by_holder.values() for slot in slots]
        self.f8_index = np.array([(off - len(ENCAPSULATION)) // 8 for off, _ in grouped],
                                 dtype=np.intp)
        self.f8_paths = [path for _, path in grouped]   # in the order write() collects them
        self._f8_groups = [(holder, [path[-1] for _, path in slots])
                           for holder, slots in by_holder.items()]
        self.other = [(off, dt, count, path) for off, dt, _, count, path in lay.slots
                      if not (dt == f8 and count is None)]
        self._buffers: dict[int, tuple] = {}

    #: row counts whose buffers are kept (:meth:`_buffer`; a live node's batches are small)
    MAX_BUFFERS = 8

    def _buffer(self, m: int):
        """(rows (m, size) uint8, float64 view of the rows' data, flat float64 index (m, K) of
        the float64 fields, [(view (m,) or (m, count), path)] of the other numeric fields) of a
        buffer of m rows, allocated and laid out once per m: its fixed bytes are written here,
        its numbers by every :meth:`write` (every numeric field has a slot, so none is left
        from an earlier write)."""
        hit = self._buffers.get(m)
        if hit is not None:
            return hit
        size, stride = self.size, self.stride
        raw = np.empty(m * stride + 8, dtype=np.uint8)
        base = -(raw.ctypes.data + len(ENCAPSULATION)) % 8
        rows = raw[base:base + m * stride].reshape(m, stride)
        rows[:, :size] = self.fixed
        start = base + len(ENCAPSULATION)
        f8 = raw[start:start + (m * stride - len(ENCAPSULATION)) // 8 * 8].view(np.float64)
        f8_flat = np.arange(m)[:, None] * (stride // 8) + self.f8_index
        other = []
        for off, dt, count, path in self.other:
            shape = (m,) + ((count,) if count is not None else ())
            strides = (stride,) + ((dt.itemsize,) if count is not None else ())
            other.append((np.ndarray(shape, dtype=dt, buffer=raw, offset=base + off,
                                     strides=strides), path))
        if len(self._buffers) >= self.MAX_BUFFERS:
            self._buffers.clear()
        hit = self._buffers[m] = (rows[:, :size], f8, f8_flat, other)
        return hit

    def write(self, value: dict, m: int) -> np.ndarray:
        """The (m, size) uint8 CDR bytes of m messages of the group (see :func:`serialize`).
        The array is this template's buffer for m rows, reused by the next write of m rows:
        copy it out (e.g. ``tobytes()``) before writing again."""
        rows, f8, f8_flat, other = self._buffer(m)
        leaves = []
        for prefix, keys in self._f8_groups:
            holder = _at(value, prefix)
            leaves += [holder[k] for k in keys]
        try:   # the usual case: every float64 field an array over the m messages
            values = np.array(leaves, dtype=np.float64)
        except ValueError:   # some one number for the group (inhomogeneous shapes)
            values = None
        if values is None or values.shape != (len(leaves), m):
            values = np.empty((len(leaves), m))
            for k, path in enumerate(self.f8_paths):
                values[k] = _checked(leaves[k], m, path)
        f8[f8_flat] = values.T
        for view, path in other:
            v = np.asarray(_at(value, path))
            view[...] = v if v.ndim == view.ndim else np.broadcast_to(v, view.shape)
        return rows


def _at(value, path: tuple):
    for key in path:
        value = value[key]
    return value


def _checked(v, m: int, path: tuple):
    """A field's values for m messages: one number, or an array of m."""
    shape = np.shape(v)
    if shape not in ((), (m,)):
        raise ValueError(f"{'.'.join(map(str, path))}: {shape} values for {m} messages")
    return v


class _Parse:
    """The layout of one serialized message: its strings and sequence lengths (read from its
    bytes), the numeric slots, and which bytes are structure (everything but the numbers)."""

    def __init__(self, fielddefs, data: bytes):
        self.fielddefs, self.data = fielddefs, data
        self.pos = len(ENCAPSULATION)
        self.structure = np.ones(len(data), dtype=bool)
        self.slots: list[tuple[str, int, np.dtype, int | None]] = []

    def _align(self, n: int) -> None:
        self.pos += -(self.pos - len(ENCAPSULATION)) % n

    def _u32(self) -> int:
        self._align(4)
        (v,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return v

    def string(self) -> str:
        n = self._u32()
        s = self.data[self.pos:self.pos + n - 1].decode()
        self.pos += n
        return s

    def numbers(self, typename: str, count: int | None, path: str) -> str:
        dt = np.dtype(PRIMITIVES[typename])
        if count == 0:
            return path
        self._align(min(dt.itemsize, 8))
        size = dt.itemsize * (count or 1)
        if self.pos + size > len(self.data):
            raise ValueError("message shorter than its layout")
        self.slots.append((path, self.pos, dt, count))
        self.structure[self.pos:self.pos + size] = False
        self.pos += size
        return path

    def message(self, typename: str, path: str) -> dict:
        return {name: self.field(nodetype, desc, f"{path}{name}")
                for name, (nodetype, desc) in self.fielddefs[typename][1]}

    def field(self, nodetype, desc, path: str):
        kind = int(nodetype)
        if kind == 1:
            return self.string() if desc[0] == "string" else self.numbers(desc[0], None, path)
        if kind == 2:
            return self.message(desc, path + ".")
        if kind in (3, 4):
            (sub_kind, sub_desc), length = desc
            n = self._u32() if kind == 4 else length
            if int(sub_kind) == 1 and sub_desc[0] != "string":
                return (self.numbers(sub_desc[0], n, path), n)
            return [self.field(sub_kind, sub_desc, f"{path}[{i}]") for i in range(n)]
        raise ValueError(f"{path}: field kind {nodetype} is not supported")


def _fill(template, values: dict, m: int):
    """The parsed value with each numeric slot's path replaced by its column (m messages)."""
    if isinstance(template, dict):
        return {k: _fill(v, values, m) for k, v in template.items()}
    if isinstance(template, list):
        return [_fill(v, values, m) for v in template]
    if isinstance(template, tuple):   # (path, count) of a numeric sequence
        path, n = template
        return values[path] if n else np.zeros((m, 0))
    if isinstance(template, str) and template in values:
        return values[template]
    return template


def decode(typestore, msgtype: str, datas: list) -> list[tuple[np.ndarray, dict]]:
    """Decode many CDR messages of ``msgtype`` column-wise: a list of (indices into ``datas``,
    column message) — one entry per byte layout, the column message as :func:`serialize` takes
    it (numbers as arrays over the group's messages, strings and lengths as read). Raises
    ValueError for data that does not fit the type."""
    fielddefs = typestore.fielddefs
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=len(datas))
    out = []
    for length in np.unique(lengths):
        todo = np.flatnonzero(lengths == length)
        rows = np.frombuffer(b"".join(datas[i] for i in todo), dtype=np.uint8).reshape(
            todo.size, int(length))
        while todo.size:
            p = _Parse(fielddefs, bytes(rows[0]))
            template = p.message(msgtype, "")
            same = (rows[:, p.structure] == rows[0, p.structure]).all(axis=1)
            mine = rows[same]
            values = {}
            for path, off, dt, count in p.slots:
                values[path] = _column(mine, off, dt, count)
            out.append((todo[same], _fill(template, values, int(same.sum()))))
            todo, rows = todo[~same], rows[~same]
    return out


def _column(rows: np.ndarray, off: int, dt: np.dtype, count: int | None) -> np.ndarray:
    """The numbers at byte ``off`` of every row (count of them, or one)."""
    k = count or 1
    raw = np.ascontiguousarray(rows[:, off:off + dt.itemsize * k])
    v = raw.view(dt)
    return v if count is not None else v[:, 0]
