"""GRBL 1.1's ``$`` settings: the simulated board's defaults, how ``$$`` lists them and which
``$N=value`` writes GRBL refuses (with its error codes)."""

from __future__ import annotations

import re

# $N: value, in GRBL's units (mm, mm/min, mm/s², µs, steps/mm, booleans as 0/1)
DEFAULT_SETTINGS = {
    0: 10.0,
    1: 25.0,
    2: 0.0,
    3: 0.0,
    4: 0.0,
    5: 0.0,
    6: 0.0,
    10: 1.0,
    11: 0.010,
    12: 0.002,
    13: 0.0,
    20: 0.0,
    21: 0.0,
    22: 0.0,
    23: 0.0,
    24: 25.0,
    25: 500.0,
    26: 250.0,
    27: 1.0,
    30: 1000.0,
    31: 0.0,
    32: 0.0,
    100: 80.0,
    101: 80.0,
    102: 400.0,
    110: 6000.0,
    111: 6000.0,
    112: 1500.0,
    120: 500.0,
    121: 500.0,
    122: 200.0,
    130: 300.0,
    131: 200.0,
    132: 50.0,
}

_WRITE_RE = re.compile(r"\$\d+=[-+]?\d*\.?\d+")


def is_setting_write(text: str) -> bool:
    """Whether a cleaned line is a ``$N=value`` write."""
    return _WRITE_RE.fullmatch(text) is not None


def settings_report(settings: dict[int, float]) -> list[bytes]:
    """The lines ``$$`` prints, one a setting in key order (junction deviation and arc tolerance
    with three decimals, whole numbers without)."""
    lines = []
    for k in sorted(settings):
        v = settings[k]
        s = f"{int(v)}" if float(v).is_integer() and k not in (11, 12) else f"{v:.3f}"
        lines.append(f"${k}={s}\r\n".encode())
    return lines


def write_error(settings: dict[int, float], key: int, value: float) -> int | None:
    """GRBL's error code for writing ``value`` to ``$key`` given the current settings, or None
    when the write is accepted."""
    if key not in settings:
        return 3
    if value < 0:
        return 4
    if key == 20 and value >= 1 and settings[22] < 1:
        return 10  # soft limits need homing
    if key == 0 and value < 3:
        return 6  # step pulse under 3 us
    return None
