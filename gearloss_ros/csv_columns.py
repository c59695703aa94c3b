"""CSV of a table of columns written with numpy (no per-row Python).

Every cell of a block of rows is rendered into a fixed-width byte matrix with a *keep* mask
(the characters a cell really has); the block's text is ``matrix[keep]`` in row-major order,
separators and line ends included. Column kinds:

* ``"g9"`` — float as C's ``%.9g`` (9 significant digits, trailing zeros removed, exponent form
  below 1e-4 and from 1e9); NaN is an empty cell, ±inf ``inf``/``-inf``;
* ``"f6"`` — float as ``%.6f`` (e.g. seconds), NaN empty;
* ``"int"`` — integers (int64);
* ``"text"`` — strings (any array; each distinct value is encoded once, quoted as ``csv``
  quotes it).

Lines end with ``\\r\\n`` (the ``csv`` module's default, as the files had before).
"""

from __future__ import annotations

import csv
import io

import numpy as np

LINE_END = b"\r\n"
#: rows rendered at once (bounds the memory of the byte matrix)
BLOCK_ROWS = 16384
_P10 = 10.0 ** np.arange(-330, 309)


#: ASCII digits of 0..999, three per number
_LUT3 = np.array([[48 + i // 100, 48 + i // 10 % 10, 48 + i % 10] for i in range(1000)],
                 dtype=np.uint8)


def _digits(m: np.ndarray, n: int) -> np.ndarray:
    """(k, n) ASCII digits of non-negative integers m < 10**n, most significant first (three
    at a time from a lookup table: two integer divisions per three digits)."""
    m = np.asarray(m, dtype=np.int64)
    groups = -(-n // 3)
    parts = []
    for g in range(groups - 1, -1, -1):
        parts.append(_LUT3[(m // 10 ** (3 * g)) % 1000] if g else _LUT3[m % 1000])
    return np.concatenate(parts, axis=1)[:, 3 * groups - n:]


def _int_cells(v: np.ndarray):
    v = np.asarray(v, dtype=np.int64)
    neg = v < 0
    a = np.abs(v)
    d = _digits(a, 19)
    nd = np.where(a == 0, 1, np.where(a > 0, 19 - np.argmax(d != 48, axis=1), 1))
    chars = np.concatenate([np.full((v.size, 1), ord("-"), np.uint8), d], axis=1)
    j = np.arange(20)
    keep = np.where(j == 0, neg[:, None], j >= 20 - nd[:, None])
    return chars, keep


def _g9_cells(x: np.ndarray):
    """``%.9g`` of float values (NaN: empty), as (k, 17) chars + keep."""
    x = np.asarray(x, dtype=float)
    k = x.size
    W = 17
    finite = np.isfinite(x)
    neg = np.signbit(x) & ~np.isnan(x)
    a = np.where(finite, np.abs(x), 1.0)
    zero = finite & (a == 0)
    a = np.where(zero, 1.0, a)
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(a)).astype(np.int64)
    # m = round(a * 10**(8 - e)): nine significant digits; correct e where log10 was off by one
    # or rounding carried to ten digits. Subnormal values are scaled up first (10**(8 - e)
    # would overflow).
    tiny = e < -290
    a_s = np.where(tiny, np.where(tiny, a, 0.0) * 1e300, a)

    def scaled(e):
        return np.rint(a_s * _P10[np.clip(8 - e - np.where(tiny, 300, 0), -330, 308) + 330])

    for _ in range(2):
        m = scaled(e)
        e = np.where(m >= 1e9, e + 1, np.where(m < 1e8, e - 1, e))
    m = scaled(e)
    over = m >= 1e9
    e, m = np.where(over, e + 1, e), np.where(over, np.rint(m / 10), m)
    ok = finite & ~zero
    D = _digits(np.where(ok, m, 0).astype(np.int64), 9)          # (k, 9)
    last = 8 - np.argmax((D != 48)[:, ::-1], axis=1)              # index of the last non-zero
    chars = np.zeros((k, W), np.uint8)
    keep = np.zeros((k, W), bool)
    chars[:, 0] = ord("-")
    keep[:, 0] = neg
    # fixed notation (-4 <= e < 9): the digits 0...0D (max(0, -e) leading zeros) with the
    # point after max(e, 0) + 1 of them; trailing zeros (and a bare point) dropped. One group
    # per exponent (13 of them): slices of the same width, no per-character gather.
    V = np.concatenate([np.full((k, 4), ord("0"), np.uint8), D], axis=1)   # (k, 13)
    end = 4 + last                                   # index in V of the last digit to keep
    fixed = ok & (e >= -4) & (e < 9)
    for ev in range(-4, 9):
        rows = np.flatnonzero(fixed & (e == ev))
        if rows.size == 0:
            continue
        s0, pt = 4 - max(0, -ev), max(ev, 0) + 1
        digits = V[rows, s0:]
        nf = digits.shape[1] - pt                    # fraction digits
        c = np.empty((rows.size, pt + 1 + nf), np.uint8)
        c[:, :pt], c[:, pt], c[:, pt + 1:] = digits[:, :pt], ord("."), digits[:, pt:]
        kf = (s0 + pt + np.arange(nf))[None, :] <= end[rows][:, None]
        kp = np.empty(c.shape, bool)
        kp[:, :pt], kp[:, pt], kp[:, pt + 1:] = True, kf[:, 0] if nf else False, kf
        chars[rows, 1:1 + c.shape[1]], keep[rows, 1:1 + c.shape[1]] = c, kp
    # exponent form: D[0] ['.' D[1..last]] 'e' sign two or three exponent digits
    sci = ok & ((e < -4) | (e >= 9))
    if sci.any():
        es, ls, ds = e[sci], last[sci][:, None], D[sci]
        c = np.zeros((es.size, W - 1), np.uint8)
        kp = np.zeros((es.size, W - 1), bool)
        c[:, 0], kp[:, 0] = ds[:, 0], True
        c[:, 1], kp[:, 1] = ord("."), ls[:, 0] >= 1
        c[:, 2:10] = ds[:, 1:9]
        kp[:, 2:10] = np.arange(1, 9)[None, :] <= ls
        c[:, 10], kp[:, 10] = ord("e"), True
        c[:, 11], kp[:, 11] = np.where(es < 0, ord("-"), ord("+")), True
        c[:, 12:15], kp[:, 12:15] = _digits(np.abs(es), 3), True
        kp[:, 12] = np.abs(es) >= 100
        chars[sci, 1:], keep[sci, 1:] = c, kp
    special = ~ok
    if special.any():
        keep[special, 1:] = False
        chars[zero, 1], keep[zero, 1] = ord("0"), True
        inf = np.isinf(x)
        chars[inf, 1:4] = np.frombuffer(b"inf", np.uint8)
        keep[inf, 1:4] = True
    return chars, keep


def _f6_cells(x: np.ndarray):
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    us = np.rint(np.where(ok, x, 0.0) * 1e6).astype(np.int64)
    neg = us < 0
    ic, ik = _int_cells(np.abs(us) // 1_000_000)
    frac = _digits(np.abs(us) % 1_000_000, 6)
    chars = np.concatenate([ic, np.full((x.size, 1), ord("."), np.uint8), frac], axis=1)
    keep = np.concatenate([ik, np.ones((x.size, 7), bool)], axis=1)
    keep[:, 0] = neg
    keep &= ok[:, None]
    return chars, keep


def factorize(values) -> tuple[list[str], np.ndarray]:
    """(distinct strings in order of first appearance, code of each value). The distinct values
    are found by ``dict.fromkeys`` and coded by ``map`` over a dict's lookup, both loops in C
    (sorting strings, as np.unique does, is far slower; a Python loop per value too); values
    are compared by ``str`` (two values with one text get one code)."""
    items = np.asarray(values, dtype=object).ravel().tolist()
    index: dict[str, int] = {}
    code_of = {v: index.setdefault(str(v), len(index)) for v in dict.fromkeys(items)}
    codes = np.fromiter(map(code_of.__getitem__, items), dtype=np.int64, count=len(items))
    return list(index), codes


def _text_table(values):
    """(codes, chars (u, w), keep (u, w)) of a string column, each distinct value CSV-encoded
    once by the csv module."""
    uniq, codes = factorize(values)
    enc = []
    for u in uniq:
        buf = io.StringIO()
        # as a field among others ("" alone on a row is written quoted, not here)
        csv.writer(buf, lineterminator="").writerow([u, ""])
        enc.append(buf.getvalue()[:-1].encode())
    w = max([len(b) for b in enc] + [1])
    chars = np.zeros((len(enc), w), np.uint8)
    keep = np.zeros((len(enc), w), bool)
    for i, b in enumerate(enc):
        chars[i, :len(b)] = np.frombuffer(b, np.uint8)
        keep[i, :len(b)] = True
    return codes.ravel(), chars, keep


#: threads rendering blocks of rows at once (numpy releases the GIL in its loops)
THREADS = 2


def write_csv(path, columns: list[tuple[str, str, object]]) -> None:
    """Write ``columns`` — (header, kind, values over the rows) — as CSV to ``path``. Blocks of
    :data:`BLOCK_ROWS` rows are rendered by :data:`THREADS` threads and written in order."""
    from concurrent.futures import ThreadPoolExecutor

    n = len(columns[0][2]) if columns else 0
    texts = {i: _text_table(v) for i, (_, kind, v) in enumerate(columns) if kind == "text"}
    arrays = [np.asarray(v) if kind != "text" else None for _, kind, v in columns]
    render = {"g9": _g9_cells, "f6": _f6_cells, "int": _int_cells}

    widths = {"g9": 17, "f6": 27, "int": 20}
    cell = [texts[i][1].shape[1] if kind == "text" else widths[kind]
            for i, (_, kind, _) in enumerate(columns)]
    seps = [LINE_END if i == len(columns) - 1 else b"," for i in range(len(columns))]
    starts = np.concatenate([[0], np.cumsum([w + len(sp) for w, sp in zip(cell, seps)])])

    g9 = [i for i, (_, kind, _) in enumerate(columns) if kind == "g9"]

    def block(a: int) -> bytes:
        b = min(n, a + BLOCK_ROWS)
        chars = np.empty((b - a, int(starts[-1])), np.uint8)
        keep = np.empty(chars.shape, bool)
        # all float columns of the block rendered in one call (numpy's per-call cost is paid
        # once per block, not once per column)
        if g9:
            gc, gk = _g9_cells(np.column_stack([arrays[i][a:b] for i in g9]).ravel())
            gc = gc.reshape(b - a, len(g9), -1)
            gk = gk.reshape(b - a, len(g9), -1)
        for i, (_, kind, _) in enumerate(columns):
            if kind == "text":
                codes, tc, tk = texts[i]
                c, k = tc[codes[a:b]], tk[codes[a:b]]
            elif kind == "g9":
                j = g9.index(i)
                c, k = gc[:, j], gk[:, j]
            else:
                c, k = render[kind](arrays[i][a:b])
            o, w = int(starts[i]), cell[i]
            chars[:, o:o + w], keep[:, o:o + w] = c, k
            chars[:, o + w:int(starts[i + 1])] = np.frombuffer(seps[i], np.uint8)
            keep[:, o + w:int(starts[i + 1])] = True
        return chars[keep].tobytes()

    with open(path, "wb") as fh:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="").writerow([h for h, _, _ in columns])
        fh.write(buf.getvalue().encode() + LINE_END)
        with ThreadPoolExecutor(max_workers=THREADS) as pool:
            for text in pool.map(block, range(0, n, BLOCK_ROWS)):
                fh.write(text)
