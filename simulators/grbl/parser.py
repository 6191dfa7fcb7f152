"""GRBL 1.1's line parser and modal state, without the machine.

A received line is cleaned (:func:`clean_line`), then :func:`parse_command` splits it into words
and reads its G words, and :func:`parse_modes` its feed and M words. Each returns GRBL's error
code (an ``int``) for a line GRBL refuses. As in the simulator before a line is refused, the
modal G words read before the offending word stay set.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

LINE_MAX = 80  # GRBL's line buffer, bytes, one of them the line's end
WCS_NAMES = ("G54", "G55", "G56", "G57", "G58", "G59")
MM_PER_INCH = 25.4

_WORD_RE = re.compile(r"([A-Z])([-+]?(?:\d+\.?\d*|\.\d+))")
_COMMENT_RE = re.compile(r"\([^)]*\)")
_SPECIAL = (10, 28, 28.1, 30, 30.1, 92)  # G10, G28, G28.1, G30, G30.1, G92


@dataclass
class Modal:
    """The modal state a line leaves behind for the next."""

    motion: int = 0  # G0, G1, G2 or G3
    absolute: bool = True
    inches: bool = False
    feed: float | None = None  # mm/min
    spindle_on: bool = False
    spindle_s: int = 0
    wcs: int = 0  # G54 + wcs

    @property
    def scale(self) -> float:
        """mm per unit of the line's axis words."""
        return MM_PER_INCH if self.inches else 1.0


@dataclass
class Command:
    """One parsed G-code line. ``words``: the value words (X, F, P, ...) by letter."""

    words: dict[str, float]
    ms: list[float]
    motion: int | None = None  # the motion word of this line, if any
    arc: bool = False  # the line moves on an arc (its own or the modal G2/G3)
    dwell: bool = False
    machine: bool = False  # G53: the axis words are machine coordinates
    special: float | None = None  # G10, G28, G28.1, G30, G30.1 or G92
    # from the M words, by parse_modes
    spindle: bool | None = None  # M3/M4 on, M5 off
    program_pause: bool = False  # M0
    program_end: bool = False  # M2, M30
    axes: list[str] = field(default_factory=list)


def clean_line(raw: bytes) -> str:
    """A received line as GRBL keeps it: upper case, without comments, spaces or its end."""
    text = raw.decode("ascii", "replace").strip().upper()
    return _COMMENT_RE.sub("", text).split(";")[0].replace(" ", "")


def _split_words(text: str) -> tuple[dict[str, float], list[float], list[float]] | int:
    """The value words, G numbers and M numbers of a line, or GRBL's error code."""
    pos = 0
    words: dict[str, float] = {}
    gs: list[float] = []
    ms: list[float] = []
    for m in _WORD_RE.finditer(text):
        if m.start() != pos:
            return 1 if not text[pos].isalpha() else 2
        pos = m.end()
        letter, value = m.group(1), float(m.group(2))
        if letter == "G":
            gs.append(value)
        elif letter == "M":
            ms.append(value)
        elif letter == "N":
            if not 0 <= value <= 9999999 or value != int(value):
                return 27
        elif letter in words:
            return 25
        else:
            words[letter] = value
    if pos != len(text):
        return 2 if text[pos].isalpha() else 1
    return words, gs, ms


def _read_g_words(cmd: Command, gs: list[float], modal: Modal) -> int | None:
    """Read the G words into ``cmd``, setting the modal ones on ``modal`` as they come."""
    for g in gs:
        if g in (0, 1, 2, 3):
            if cmd.motion is not None:
                return 21
            cmd.motion = int(g)
        elif g == 4:
            cmd.dwell = True
        elif g in (90, 91):
            modal.absolute = g == 90
        elif g in (20, 21):
            modal.inches = g == 20
        elif g in (17, 94):
            pass
        elif g in (54, 55, 56, 57, 58, 59):
            modal.wcs = int(g) - 54
        elif g == 53:
            cmd.machine = True
        elif g in _SPECIAL:
            cmd.special = g
        elif 59 < g < 60:
            return 29
        else:
            return 20
    return None


def _value_word_error(cmd: Command, modal: Modal) -> int | None:
    """GRBL's error code for value words the line's G words do not allow, or None."""
    words = cmd.words
    for k in words:
        if k not in "XYZFPSLIJKR" or (k == "L" and cmd.special != 10):
            return 20 if k != "L" else 36
    motion = cmd.motion if cmd.motion is not None else modal.motion
    if not cmd.arc and any(k in words for k in "IJKR"):
        return 36  # arc words without an arc
    if cmd.machine and motion not in (0, 1):
        return 30
    for k in "FPS":
        if words.get(k, 0.0) < 0:
            return 4
    return None


def parse_command(text: str, modal: Modal) -> Command | int:
    """Split a cleaned line into a :class:`Command` and check its words, or GRBL's error code."""
    split = _split_words(text)
    if isinstance(split, int):
        return split
    words, gs, ms = split
    cmd = Command(words=words, ms=ms, axes=[k for k in "XYZ" if k in words])
    code = _read_g_words(cmd, gs, modal)
    if code is not None:
        return code
    cmd.arc = (cmd.motion if cmd.motion is not None else modal.motion) in (2, 3)
    return _value_word_error(cmd, modal) or cmd


def parse_modes(cmd: Command, modal: Modal) -> int | None:
    """Read the feed and the M words of a line that is not G10/G28.1/G30.1/G92 into ``cmd``
    (the feed into ``modal``); GRBL's error code, or None."""
    if "P" in cmd.words and not cmd.dwell:
        return 36  # a value word nothing in the block uses
    if "F" in cmd.words:
        modal.feed = cmd.words["F"] * modal.scale
    for mm in cmd.ms:
        if mm in (3, 4):
            cmd.spindle = True
        elif mm == 5:
            cmd.spindle = False
        elif mm == 0:
            cmd.program_pause = True
        elif mm in (2, 30):
            cmd.program_end = True
        elif mm not in (1, 9, 8, 7):
            return 20
    return None


def jog_error(body: str) -> int | None:
    """GRBL's error code for the body of a ``$J=`` line (axis words, F, G20/21/53/90/91 only)."""
    gs = [float(g) for g in re.findall(r"G([-+]?\d*\.?\d+)", body)]
    if re.search(r"[^GXYZF0-9.+\-]", body) or any(g not in (20, 21, 53, 90, 91) for g in gs):
        return 16
    if "F" not in body:
        return 22
    return None


def modal_report(m: Modal) -> bytes:
    """The ``[GC:...]`` line ``$G`` prints."""
    return (
        f"[GC:G{m.motion} {WCS_NAMES[m.wcs]} G17 {'G20' if m.inches else 'G21'} "
        f"{'G90' if m.absolute else 'G91'} G94 M{3 if m.spindle_on else 5} M9 T0 "
        f"F{m.feed or 0:g} S{m.spindle_s}]\r\n"
    ).encode()


def parameters_report(wcs, g28, g30, g92) -> list[bytes]:
    """The lines ``$#`` prints: the work offsets, stored positions and G92 offset (mm)."""

    def xyz(v):
        return ",".join(f"{x:.3f}" for x in v)

    lines = [f"[{name}:{xyz(w)}]\r\n".encode() for name, w in zip(WCS_NAMES, wcs, strict=True)]
    lines.append(f"[G28:{xyz(g28)}]\r\n[G30:{xyz(g30)}]\r\n".encode())
    lines.append(f"[G92:{xyz(g92)}]\r\n[TLO:0.000]\r\n".encode())
    lines.append(b"[PRB:0.000,0.000,0.000:0]\r\nok\r\n")
    return lines
