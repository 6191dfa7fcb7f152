"""The text of the SVG paths, written by compiled code into one byte buffer.

Formatting 40 k fitted segments twice (forwards and backwards) with Python f-strings and
joining them per region took ≈ 0.15 s of the export of a fine 1024 px map; these numba loops
write the same characters (ASCII only) in ≈ 0.01 s. Coordinates arrive as integers (in the
writer's units); a segment is a row (x0, y0, x1, y1, x2, y2, x3, y3).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# constants the compiled functions read (numba freezes global arrays)
_HEX = np.frombuffer(b"0123456789abcdef", dtype=np.uint8)
_HEAD = np.frombuffer(b'<path d="', dtype=np.uint8)
_FILL = np.frombuffer(b'Z" fill="#', dtype=np.uint8)
_END = np.frombuffer(b'"/>\n', dtype=np.uint8)
_STROKE = np.frombuffer(b'" stroke="#', dtype=np.uint8)
_FILL_URL = np.frombuffer(b'Z" fill="url(#g', dtype=np.uint8)
_STROKE_URL = np.frombuffer(b'" stroke="url(#g', dtype=np.uint8)
_URL_END = np.frombuffer(b')"/>\n', dtype=np.uint8)


@njit(cache=True)
def _put(buf, at, text):  # pragma: no cover - compiled
    for i in range(text.shape[0]):
        buf[at + i] = text[i]
    return at + text.shape[0]


@njit(cache=True)
def _int(buf, at, v):  # pragma: no cover - compiled
    if v < 0:
        buf[at] = 45  # '-'
        at += 1
        v = -v
    n = 1
    t = v
    while t >= 10:
        t //= 10
        n += 1
    for i in range(n - 1, -1, -1):
        buf[at + i] = 48 + v % 10
        v //= 10
    return at + n


@njit(cache=True)
def _point(buf, at, cmd, x, y):  # pragma: no cover - compiled
    buf[at] = cmd
    at = _int(buf, at + 1, x)
    buf[at] = 32  # ' '
    return _int(buf, at + 1, y)


@njit(cache=True)
def _pair(buf, at, x, y):  # pragma: no cover - compiled
    buf[at] = 32
    at = _int(buf, at + 1, x)
    buf[at] = 32
    return _int(buf, at + 1, y)


@njit(cache=True)
def _chain(buf, at, q, is_line, lo, hi, rev, start):  # pragma: no cover - compiled
    """Segments lo..hi-1 walked forwards or backwards, after their 'M' start if asked."""
    if hi <= lo:
        return at
    if not rev:
        if start:
            at = _point(buf, at, 77, q[lo, 0], q[lo, 1])  # 'M'
        for s in range(lo, hi):
            if is_line[s]:
                at = _point(buf, at, 76, q[s, 6], q[s, 7])  # 'L'
            else:
                at = _point(buf, at, 67, q[s, 2], q[s, 3])  # 'C'
                at = _pair(buf, at, q[s, 4], q[s, 5])
                at = _pair(buf, at, q[s, 6], q[s, 7])
    else:
        if start:
            at = _point(buf, at, 77, q[hi - 1, 6], q[hi - 1, 7])
        for s in range(hi - 1, lo - 1, -1):
            if is_line[s]:
                at = _point(buf, at, 76, q[s, 0], q[s, 1])
            else:
                at = _point(buf, at, 67, q[s, 4], q[s, 5])
                at = _pair(buf, at, q[s, 2], q[s, 3])
                at = _pair(buf, at, q[s, 0], q[s, 1])
    return at


def _capacity(q: np.ndarray, seg_offsets: np.ndarray, walked: np.ndarray) -> int:
    """Bytes enough for the chains ``walked`` (ids, repeats counted), each in its own path."""
    digits = len(str(int(np.abs(q).max(initial=0)))) + 2  # sign and separator
    segments = int(np.diff(seg_offsets)[walked].sum())
    return segments * (1 + 6 * digits) + walked.shape[0] * (2 + 2 * digits + 96) + 64


@njit(cache=True)
def _fills(
    buf, q, is_line, seg_offsets, half_chain, half_rev, trail_start, half_region, rgb, paint
):
    # pragma: no cover - compiled
    at = 0
    n = half_chain.shape[0]
    for h in range(n):
        region = half_region[h]
        if h == 0 or region != half_region[h - 1]:
            at = _put(buf, at, _HEAD)
        elif trail_start[h]:
            buf[at] = 90  # 'Z'
            at += 1
        c = half_chain[h]
        lo, hi = seg_offsets[c], seg_offsets[c + 1]
        at = _chain(buf, at, q, is_line, lo, hi, half_rev[h], trail_start[h])
        if h == n - 1 or half_region[h + 1] != region:
            at = _paint(buf, at, rgb, paint, region, _FILL, _FILL_URL)
    return at


@njit(cache=True)
def _paint(buf, at, rgb, paint, region, colour_head, url_head):  # pragma: no cover - compiled
    """The region's paint and the element's end: a colour, or its gradient ``url(#g<k>)``."""
    if paint[region] >= 0:
        at = _put(buf, at, url_head)
        at = _int(buf, at, paint[region])
        return _put(buf, at, _URL_END)
    at = _put(buf, at, colour_head)
    at = _hex_colour(buf, at, rgb, region)
    return _put(buf, at, _END)


@njit(cache=True)
def _hex_colour(buf, at, rgb, region):  # pragma: no cover - compiled
    for k in range(3):
        buf[at] = _HEX[rgb[region, k] >> 4]
        buf[at + 1] = _HEX[rgb[region, k] & 15]
        at += 2
    return at


@njit(cache=True)
def _strokes(buf, q, is_line, seg_offsets, chains, owner, rgb, paint):
    # pragma: no cover - compiled
    at = 0
    n = chains.shape[0]
    for i in range(n):
        if i == 0 or owner[i] != owner[i - 1]:
            at = _put(buf, at, _HEAD)
        c = chains[i]
        at = _chain(buf, at, q, is_line, seg_offsets[c], seg_offsets[c + 1], False, True)
        if i == n - 1 or owner[i + 1] != owner[i]:
            at = _paint(buf, at, rgb, paint, owner[i], _STROKE, _STROKE_URL)
    return at


@njit(cache=True)
def _outlines(buf, q, is_line, seg_offsets, chains):  # pragma: no cover - compiled
    at = 0
    for c in chains:
        at = _put(buf, at, _HEAD)
        at = _chain(buf, at, q, is_line, seg_offsets[c], seg_offsets[c + 1], False, True)
        at = _put(buf, at, _END)
    return at


def _writer_inputs(q, is_line, seg_offsets, walked):
    """Contiguous writer arrays and a buffer large enough for the chains ``walked``."""
    q = np.ascontiguousarray(q, dtype=np.int64).reshape(-1, 8)
    seg_offsets = np.ascontiguousarray(seg_offsets, dtype=np.int64)
    walked = np.ascontiguousarray(walked, dtype=np.int64)
    buf = np.empty(_capacity(q, seg_offsets, walked), np.uint8)
    return buf, q, np.ascontiguousarray(is_line, dtype=np.bool_), seg_offsets, walked


def _region_paint(colours: np.ndarray, paint: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The writers' colours (R, 3) uint8 and gradient numbers (R,) int64 (-1: flat colour)."""
    colours = np.ascontiguousarray(colours, dtype=np.uint8)
    if paint is None:
        return colours, np.full(colours.shape[0], -1, dtype=np.int64)
    return colours, np.ascontiguousarray(paint, dtype=np.int64)


def _written(writer, inputs: tuple, *arrays: np.ndarray) -> str:
    """The text a compiled writer puts in the buffer of ``inputs`` (:func:`_writer_inputs`)."""
    at = writer(*inputs, *arrays)
    return inputs[0][:at].tobytes().decode("ascii")


def fill_paths(
    q: np.ndarray,
    is_line: np.ndarray,
    seg_offsets: np.ndarray,
    half_chain: np.ndarray,
    half_rev: np.ndarray,
    trail_start: np.ndarray,
    half_region: np.ndarray,
    colours: np.ndarray,
    paint: np.ndarray | None = None,
) -> str:
    """One ``<path d="…Z" fill="#rrggbb"/>`` line per region.

    ``q`` (S, 8) int64 segment coordinates, ``is_line`` (S,) bool, ``seg_offsets`` (C + 1,)
    the segments of each chain; ``half_chain``, ``half_rev``, ``trail_start``,
    ``half_region`` (H,) the regions' trails of half-chains in path order (see
    :func:`engine.svg.region_cycles`), each region's together; ``colours`` (R, 3) uint8.
    Each trail starts with 'M' at its first half-chain and is closed by 'Z'. ``paint`` (R,)
    int, optional: a region's gradient number k ≥ 0 fills it with ``url(#g<k>)`` instead.
    """
    trails = (
        np.ascontiguousarray(half_rev, dtype=np.bool_),
        np.ascontiguousarray(trail_start, dtype=np.bool_),
        np.ascontiguousarray(half_region, dtype=np.int64),
    )
    return _written(
        _fills,
        _writer_inputs(q, is_line, seg_offsets, half_chain),
        *trails,
        *_region_paint(colours, paint),
    )


def outline_paths(
    q: np.ndarray, is_line: np.ndarray, seg_offsets: np.ndarray, chains: np.ndarray
) -> str:
    """One ``<path d="M…"/>`` line per chain in ``chains`` (ids), walked forwards."""
    return _written(_outlines, _writer_inputs(q, is_line, seg_offsets, chains))


def stroke_paths(
    q: np.ndarray,
    is_line: np.ndarray,
    seg_offsets: np.ndarray,
    chains: np.ndarray,
    owner: np.ndarray,
    colours: np.ndarray,
    paint: np.ndarray | None = None,
) -> str:
    """One ``<path d="M…M…" stroke="#rrggbb"/>`` line per run of equal ``owner``.

    ``chains`` (K,) chain ids walked forwards, ``owner`` (K,) the region whose colour strokes
    each, equal owners adjacent; ``colours`` (R, 3) uint8; ``paint`` as :func:`fill_paths`.
    """
    owner = np.ascontiguousarray(owner, dtype=np.int64)
    return _written(
        _strokes,
        _writer_inputs(q, is_line, seg_offsets, chains),
        owner,
        *_region_paint(colours, paint),
    )
