"""Every paint setting in one frozen dataclass, validated from and written to JSON payloads.

The payload is what a ``paint.configured`` event stores, so ``from_payload`` rejects anything it
does not understand (unknown key, wrong type, out-of-range value) with an
:class:`~engine.errors.InputError` naming the field, and ``to_payload`` is canonical: the same
settings always give the same dict (all fields, lists not tuples). The payload spells three keys
"color" (``PAYLOAD_KEYS``): stored events and users' config files use them, so they stay, while
the fields say "colour" like the rest of the code.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from engine.errors import InputError

GROUPINGS = ("moments", "cones", "none")
SOURCES = ("luminance", "regions")
UNDERPAINTINGS = ("blur", "solid", "none")
COLOUR_SAMPLINGS = ("visible", "boxes")

#: The payload key of each field whose name differs from it (the stored events' spelling).
PAYLOAD_KEYS = {
    "colour_jitter": "color_jitter",
    "colour_sampling": "color_sampling",
    "cross_region_colour": "cross_region_color",
}


@dataclass(frozen=True)
class PaintConfig:
    """Settings of the painting pipeline (thesis chapters 4-7).

    Segmentation: ``levels`` luminance thresholds from ``min_intensity`` to 1 (thesis 4.2),
    regions under ``min_region`` px recycled. Grouping: ``"moments"`` (6.2), ``"cones"`` (6.3) or
    ``"none"`` (every token its own stroke, for comparison). Lengths are in image pixels, angles in
    degrees, colour amounts as fractions of full scale.
    """

    levels: int = 48
    min_intensity: float = 0.01
    min_region: int = 25
    source: str = "luminance"
    grouping: str = "moments"
    token_points: int = 8
    merge_gap: float = 3.0
    merge_angle: float = 45.0
    cone_length: float = 7.0
    cone_angle: float = 30.0
    cross_region: bool = False
    cross_region_colour: float = 24.0
    sample_step: float = 2.0
    # Widen strokes (by at most max(3 px, half their radius)) where they leave pixels of their
    # own segment bare, so plain paper does not show between them (``gaps``).
    cover_gaps: bool = True
    # Paint what stays bare after that (pieces of at least ``min_region`` px of a segment) with
    # strokes of their own, found the same way (distance transform, ridge set, thinning, ...).
    cover_residuals: bool = True
    # Stroke colour: "boxes", the thesis's box samples along the ridge (6.2), or "visible", the
    # mean source colour where the stroke shows in the finished painting (``economy``).
    colour_sampling: str = "visible"
    # Drop strokes whose removal would raise the painting's mean squared error (per channel,
    # 0-255) by less than ``min_gain`` (``economy``; painting from scratch only).
    prune: bool = True
    min_gain: float = 0.01
    # Rendering. The brush is wider than the medial axis's inscribed disc by ``width_scale``:
    # the strict ridge set misses corners and the Filbert tips taper, and painters overlap
    # strokes (the measured gain: BENCHMARKS.md, Painting, appendix).
    alpha: float = 0.85
    width_scale: float = 1.5
    # ... but at most this many px wider on each side: 1.5 times a 200 px wide segment would
    # spill 50 px over its neighbours.
    max_overlap: float = 12.0
    taper_off: float = 1.0
    # Each stroke's paint a little lighter or darker, by up to this fraction of full scale
    # (the same on every channel: the hue is the region's).
    colour_jitter: float = 0.03
    ridge: float = 0.12
    dry_brush: float = 0.0
    underpainting: str = "blur"
    underpainting_sigma: float = 4.0
    ground: tuple[int, int, int] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def from_payload(cls, d: dict[str, Any]) -> PaintConfig:
        """Build a config from a JSON dict; missing keys take their defaults.

        Raises InputError naming the field for an unknown key, a wrong type or a bad value.
        """
        if not isinstance(d, dict):
            raise InputError(f"paint config must be a JSON object, got {type(d).__name__}")
        known = {payload_key(f.name): f for f in _setting_fields()}
        kwargs: dict[str, Any] = {}
        for key in sorted(d):
            if key not in known:
                raise InputError(f"paint config: unknown field {key!r}")
            kwargs[known[key].name] = _coerce(key, known[key].type, d[key])
        return cls(**kwargs)

    def to_payload(self) -> dict[str, Any]:
        """All settings as a canonical JSON-able dict (sorted keys, lists for tuples)."""
        out: dict[str, Any] = {}
        for f in sorted(_setting_fields(), key=lambda f: payload_key(f.name)):
            v = getattr(self, f.name)
            out[payload_key(f.name)] = list(v) if isinstance(v, tuple) else v
        return out

    def replace(self, **changes: Any) -> PaintConfig:
        """A copy with some settings changed (validated)."""
        return dataclasses.replace(self, **changes)


def _setting_fields() -> list[dataclasses.Field]:
    return list(dataclasses.fields(PaintConfig))


def payload_key(name: str) -> str:
    """The payload key of the field ``name`` (the field name itself but for ``PAYLOAD_KEYS``)."""
    return PAYLOAD_KEYS.get(name, name)


def _coerce(name: str, type_name: str, value: Any) -> Any:
    """Check a payload value's JSON type against the field's declared type."""
    if type_name == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"paint config: {name} must be an integer, got {value!r}")
        return value
    if type_name == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"paint config: {name} must be a number, got {value!r}")
        return float(value)
    if type_name == "bool":
        if not isinstance(value, bool):
            raise InputError(f"paint config: {name} must be true or false, got {value!r}")
        return value
    if type_name == "str":
        if not isinstance(value, str):
            raise InputError(f"paint config: {name} must be a string, got {value!r}")
        return value
    # ground: null or [r, g, b]
    if value is None:
        return None
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise InputError(f"paint config: {name} must be null or [r, g, b], got {value!r}")
    for c in value:
        if isinstance(c, bool) or not isinstance(c, int):
            raise InputError(f"paint config: {name} must hold integers 0-255, got {value!r}")
    return tuple(value)


def _check(ok: bool, name: str, message: str, value: Any) -> None:
    """Raise naming the payload key (what the event or the user's config file says)."""
    if not ok:
        raise InputError(f"paint config: {payload_key(name)} {message}, got {value!r}")


def _validate(c: PaintConfig) -> None:
    def num(name: str, lo: float, hi: float, *, lo_open: bool = False) -> None:
        v = getattr(c, name)
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        ok = ok and (v > lo if lo_open else v >= lo) and v <= hi
        lo_s = f"above {lo}" if lo_open else f"at least {lo}"
        _check(ok, name, f"must be a number {lo_s} and at most {hi}", v)

    def integer(name: str, lo: int, hi: int) -> None:
        v = getattr(c, name)
        ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        _check(ok, name, f"must be an integer from {lo} to {hi}", v)

    def choice(name: str, options: tuple[str, ...]) -> None:
        v = getattr(c, name)
        _check(v in options, name, f"must be one of {', '.join(options)}", v)

    integer("levels", 2, 1024)
    num("min_intensity", 0.0, 0.5, lo_open=True)
    integer("min_region", 1, 1_000_000)
    choice("source", SOURCES)
    choice("grouping", GROUPINGS)
    integer("token_points", 2, 256)
    num("merge_gap", 0.0, 100.0)
    num("merge_angle", 0.0, 90.0, lo_open=True)
    num("cone_length", 0.0, 100.0, lo_open=True)
    num("cone_angle", 0.0, 90.0, lo_open=True)
    _check(
        isinstance(c.cross_region, bool), "cross_region", "must be true or false", c.cross_region
    )
    num("cross_region_colour", 0.0, 255.0)
    _check(isinstance(c.cover_gaps, bool), "cover_gaps", "must be true or false", c.cover_gaps)
    for flag in ("cover_residuals", "prune"):
        _check(isinstance(getattr(c, flag), bool), flag, "must be true or false", getattr(c, flag))
    choice("colour_sampling", COLOUR_SAMPLINGS)
    num("min_gain", 0.0, 1e6)
    num("sample_step", 0.25, 50.0)
    num("alpha", 0.0, 1.0, lo_open=True)
    num("width_scale", 0.1, 10.0)
    num("max_overlap", 0.0, 1000.0)
    num("taper_off", 0.0, 10.0)
    num("colour_jitter", 0.0, 1.0)
    num("ridge", 0.0, 1.0)
    num("dry_brush", 0.0, 1.0)
    choice("underpainting", UNDERPAINTINGS)
    num("underpainting_sigma", 0.0, 100.0)
    g = c.ground
    if g is not None:
        ok = isinstance(g, tuple) and len(g) == 3
        ok = ok and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in g)
        _check(ok, "ground", "must be None or three integers 0-255", g)
    integer("seed", 0, 2**63 - 1)
