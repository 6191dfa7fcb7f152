"""A document's Base (everything derived from the image) and State (everything events change).

``prepare`` builds the immutable Base; ``apply_event`` is the pure fold step
(Base, State, event) → (State, diff, report); ``state_hash`` fingerprints a State's content.
Same Base + same events ⇒ the same State and hash on any machine: nothing here reads a clock,
draws unseeded random numbers, or iterates an unordered container into the output.
"""

from __future__ import annotations

import hashlib
import io
import json
import struct
import zlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from engine import edges as edge_maps
from engine.brushes import HANDLERS as BRUSH_HANDLERS
from engine.brushes.context import content_faces as brush_faces
from engine.brushes.topology import topology_from_recipe
from engine.cache import DEFAULT_CACHE, EngineCache, cache_of
from engine.contour_graph import ContourGraph, trace_contours
from engine.defaults import DEFAULT_LAMBDA, DEFAULT_MAX_SIDE
from engine.errors import InputError
from engine.gradients import fit_linear_fills
from engine.hierarchy import Hierarchy, build_hierarchy
from engine.image import load_image_bytes
from engine.presets import ink_colours
from engine.regions import Faces, leaf_colour_sums, region_colours, region_label_image
from engine.svg import DEFAULT_TOLERANCE, to_svg
from engine.versions import ENGINE_VERSION


@dataclass(frozen=True)
class PrepareParams:
    """Everything besides the image that determines a Base."""

    max_side: int = DEFAULT_MAX_SIDE
    edges: str = "builtin"  # builtin | se
    se_model: str | None = None
    # Smallest leaf region in pixels (None: a fixed fraction of the image, see
    # engine.hierarchy.AUTO_MIN_AREA). Lower keeps finer candidate edges for the brushes.
    min_region: int | None = None
    # "fast" (default) or "best": the multiscale hierarchy (a 0.7× scale averaged in: fewer,
    # smoother boundaries) for about twice the preparation time. Since session 13 it scores
    # below the default on BSDS500 (ODS 0.672 against 0.683, BENCHMARKS.md).
    quality: str = "fast"

    def __post_init__(self) -> None:
        if not isinstance(self.max_side, int) or not 16 <= self.max_side <= 8192:
            raise InputError(f"max_side must be an integer in 16..8192, got {self.max_side!r}")
        if self.edges not in ("builtin", "se"):
            raise InputError(f"edges must be 'builtin' or 'se', got {self.edges!r}")
        if self.edges == "se" and not self.se_model:
            raise InputError("edges 'se' needs se_model, the path of a Structured Edges model")
        if self.quality not in ("fast", "best"):
            raise InputError(f"quality must be 'fast' or 'best', got {self.quality!r}")
        if self.min_region is not None and (
            isinstance(self.min_region, bool)
            or not isinstance(self.min_region, int)
            or not 0 <= self.min_region <= 100_000
        ):
            raise InputError(
                f"min_region must be an integer number of pixels in 0..100000, "
                f"got {self.min_region!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> PrepareParams:
        d = dict(d or {})
        unknown = sorted(set(d) - {"max_side", "edges", "se_model", "min_region", "quality"})
        if unknown:
            raise InputError(f"unknown prepare parameter {unknown[0]!r}")
        return cls(**d)

    def canonical(self) -> bytes:
        d = self.to_dict()
        # Options at their defaults stay out, so adding an option keeps existing Base ids.
        if d["min_region"] is None:
            del d["min_region"]
        if d["quality"] == "fast":
            del d["quality"]
        return json.dumps(d, sort_keys=True, separators=(",", ":")).encode()


@dataclass(frozen=True, eq=False)
class Base:
    """Derived from the image alone; immutable; identified by ``base_id``.

    image (H, W, 3) uint8; strength (H, W) float32 edge map; hierarchy (leaf labels and
    boundary strengths); graph, the full contour graph; leaf_sum (L, 3) / leaf_count (L,).
    """

    base_id: str
    params: PrepareParams
    image: np.ndarray
    strength: np.ndarray
    hierarchy: Hierarchy
    graph: ContourGraph
    leaf_sum: np.ndarray
    leaf_count: np.ndarray
    # the engine version that prepared it: its brushes follow that version's rules
    engine_version: str = ENGINE_VERSION
    # where what the brushes derive from it is kept (engine.cache; None: the default one)
    cache: EngineCache | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.graph.shape

    @property
    def n_leaves(self) -> int:
        return self.hierarchy.n_leaves


def image_id(image: np.ndarray, params: PrepareParams) -> str:
    """sha256 of the engine version, the parameters and the working image's pixels."""
    h = hashlib.sha256()
    h.update(f"brushgraph-base/{ENGINE_VERSION}/".encode())
    h.update(params.canonical())
    h.update(np.asarray(image.shape, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(image, dtype=np.uint8).tobytes())
    return h.hexdigest()


def prepare(
    image: np.ndarray,
    params: PrepareParams | None = None,
    progress=None,
    cache: EngineCache | None = None,
) -> Base:
    """Build the Base of a working-size image (H, W, 3) uint8.

    ``progress(stage: str)`` is called before each stage (edges, hierarchy, graph, colours).
    ``cache``: the owner's :class:`engine.cache.EngineCache`, which the Base keeps.
    """
    params = params or PrepareParams()
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(f"prepare needs an (H, W, 3) uint8 image, got {image.shape} {image.dtype}")
    step = progress or (lambda stage: None)
    step("edges")
    oriented = edge_maps.oriented_edges(image, params.edges, params.se_model)
    strength = oriented.strength
    step("hierarchy")
    coarser = ()
    if params.quality == "best":
        coarser = edge_maps.coarser_strengths(image, (0.7,), params.edges, params.se_model)
    hier = build_hierarchy(
        strength,
        min_area=params.min_region,
        coarser=coarser,
        image=image,
        oriented=oriented,
        cache=cache,
    )
    step("graph")
    graph = trace_contours(hier.labels, hier.pair_a, hier.pair_b, hier.pair_strength)
    step("colours")
    leaf_sum, leaf_count = leaf_colour_sums(image, hier.labels, hier.n_leaves)
    return Base(
        base_id=image_id(image, params),
        params=params,
        image=image,
        strength=strength,
        hierarchy=hier,
        graph=graph,
        leaf_sum=leaf_sum,
        leaf_count=leaf_count,
        cache=cache,
    )


def prepare_bytes(
    data: bytes,
    params: PrepareParams | None = None,
    progress=None,
    cache: EngineCache | None = None,
) -> Base:
    """Decode image bytes at the parameters' working size, then :func:`prepare`."""
    params = params or PrepareParams()
    return prepare(load_image_bytes(data, max_side=params.max_side), params, progress, cache)


def prepare_cached(
    data: bytes,
    params: PrepareParams | None = None,
    cache_dir: str | Path | None = None,
    cache: EngineCache | None = None,
) -> Base:
    """:func:`prepare_bytes`, memoised in ``cache`` (the owner's
    :class:`engine.cache.EngineCache`, default :data:`engine.cache.DEFAULT_CACHE`) and
    (optionally) on disk.

    The disk cache holds only what is costly to compute (edge map, leaf labels, boundary
    strengths); the graph is re-traced from them, which is fast and keeps the file small.
    """
    params = params or PrepareParams()
    key = hashlib.sha256(
        f"{ENGINE_VERSION}/".encode() + params.canonical() + b"/" + hashlib.sha256(data).digest()
    ).hexdigest()
    memory = DEFAULT_CACHE if cache is None else cache
    hit = memory.get(("base", key))
    if hit is not None:
        return hit
    path = Path(cache_dir) / f"base-{key}.npz" if cache_dir else None
    base = None
    if path is not None and path.is_file():
        try:
            base = _load_base(path, data, params, cache)
        except (OSError, ValueError, KeyError):
            base = None  # a damaged cache entry is rebuilt, never trusted
    if base is None:
        base = prepare_bytes(data, params, cache=cache)
        if path is not None:
            _save_base(path, base)
    return memory.put(("base", key), base)


#: What :func:`base_to_bytes` writes (named in the blob, so a reader can refuse another).
BASE_FORMAT = "brushgraph-base/1"


def base_to_bytes(base: Base, *, with_image: bool = True) -> bytes:
    """Serialise what is costly or library-dependent to compute of a Base: the working image
    (decoding and resizing depend on the image libraries), the edge map, leaf labels and
    boundary strengths. The contour graph and leaf colours are rebuilt from them by this
    package's own integer code. ``with_image=False`` (the disk cache, which has the upload at
    hand) leaves the image out."""
    h = base.hierarchy
    meta = {
        "format": BASE_FORMAT,
        "base_id": base.base_id,
        "engine_version": base.engine_version,
        "params": base.params.to_dict(),
    }
    arrays = {
        "strength": base.strength,
        "labels": h.labels,
        "pair_a": h.pair_a,
        "pair_b": h.pair_b,
        "pair_strength": h.pair_strength,
        "parents": h.parents,
        "altitudes": h.altitudes,
        "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
    }
    if with_image:
        arrays["image"] = base.image
    buf = io.BytesIO()
    (np.savez_compressed if with_image else np.savez)(buf, **arrays)
    return buf.getvalue()


def base_from_bytes(
    blob: bytes, image: np.ndarray | None = None, cache: EngineCache | None = None
) -> Base:
    """Inverse of :func:`base_to_bytes` (``image``: the working image when the blob has none;
    ``cache``: the owner's cache, which the Base keeps). Raises InputError for anything that
    is not a whole Base of this format."""
    try:
        with np.load(io.BytesIO(blob)) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            if meta.get("format") != BASE_FORMAT:
                raise InputError(f"not a {BASE_FORMAT} blob: {meta.get('format')!r}")
            if image is None:
                image = z["image"]
            labels = z["labels"]
            hier = Hierarchy(
                labels=labels,
                n_leaves=int(labels.max()) + 1,
                pair_a=z["pair_a"],
                pair_b=z["pair_b"],
                pair_strength=z["pair_strength"],
                parents=z["parents"],
                altitudes=z["altitudes"],
            )
            strength = z["strength"]
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise InputError(f"damaged Base blob: {exc}") from exc
    if labels.shape != image.shape[:2] or strength.shape != labels.shape:
        raise InputError(f"Base blob shapes disagree: labels {labels.shape}, image {image.shape}")
    params = PrepareParams.from_dict(meta["params"])
    graph = trace_contours(hier.labels, hier.pair_a, hier.pair_b, hier.pair_strength)
    leaf_sum, leaf_count = leaf_colour_sums(image, hier.labels, hier.n_leaves)
    version = str(meta.get("engine_version", ENGINE_VERSION))
    return Base(
        meta["base_id"], params, image, strength, hier, graph, leaf_sum, leaf_count, version, cache
    )


def _save_base(path: Path, base: Base) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    tmp.write_bytes(base_to_bytes(base, with_image=False))
    tmp.replace(path)


def _load_base(path: Path, data: bytes, params: PrepareParams, cache=None) -> Base:
    image = load_image_bytes(data, max_side=params.max_side)
    try:
        base = base_from_bytes(path.read_bytes(), image, cache)
    except InputError as exc:
        raise ValueError(str(exc)) from exc
    if base.base_id != image_id(image, params) or base.params != params:
        raise ValueError("stale cache entry")
    return base


# --------------------------------------------------------------------------- State

# Undo history kept per document: deep enough for a session, bounded so a long log's States
# (and their snapshots) do not grow without limit.
UNDO_DEPTH = 100


@dataclass(frozen=True, eq=False)
class Content:
    """What a State shows; what ``state_hash`` covers.

    lam: the global threshold λ in [0, 1]. forced: (E,) int8 per-edge marks (0 follow λ,
    1 forced visible, -1 forced hidden) — the seed's local thresholds, which a later λ
    change does not overwrite. geometry: edge id → (n, 2) float64 smoothed polyline (area
    coordinates, the edge's direction, same end points). paint: the paint settings payload
    (None until configured) and the enhancements applied, in order.
    """

    lam: float
    forced: np.ndarray
    geometry: dict[int, np.ndarray] = field(default_factory=dict)
    paint: dict | None = None
    enhancements: tuple = ()
    # Freehand insertions (engine.brushes.topology.Topology): the map's own leaf labels and
    # graph, whose first E edge ids are the Base's; None while the map is the Base's.
    topology: Any = None


@dataclass(frozen=True, eq=False)
class State:
    """Content plus its undo and redo stacks (each entry is a Content to go back to)."""

    base_id: str
    content: Content
    undo_stack: tuple = ()
    redo_stack: tuple = ()
    seq: int = 0


def initial_state(base: Base, lam: float = DEFAULT_LAMBDA) -> State:
    forced = np.zeros(base.graph.n_edges, dtype=np.int8)
    return State(base_id=base.base_id, content=Content(lam=float(lam), forced=forced))


def content_graph(base: Base, content: Content) -> ContourGraph:
    """The contour graph a Content shows (the Base's until a Freehand insertion)."""
    return base.graph if content.topology is None else content.topology.graph


def content_faces(base: Base, content: Content) -> Faces:
    """The regions of a Content (kept in the Base's cache by the brushes package)."""
    return brush_faces(base, content)


def state_faces(base: Base, state: State) -> Faces:
    return content_faces(base, state.content)


def _hash_content(base_id: str, c: Content) -> str:
    h = hashlib.sha256()
    h.update(b"brushgraph-state/1/")
    h.update(base_id.encode())
    h.update(np.float64(c.lam).tobytes())
    h.update(np.ascontiguousarray(c.forced, dtype=np.int8).tobytes())
    for k in sorted(c.geometry):
        h.update(np.int64(k).tobytes())
        h.update(np.ascontiguousarray(c.geometry[k], dtype="<f8").tobytes())
    h.update(json.dumps(c.paint, sort_keys=True, separators=(",", ":")).encode())
    h.update(json.dumps(list(c.enhancements), sort_keys=True, separators=(",", ":")).encode())
    if c.topology is not None:
        h.update(b"topology/" + c.topology.digest.encode())
    return h.hexdigest()


def state_hash(state: State) -> str:
    """sha256 hex of the State's content (not its undo history), stable across machines."""
    return _hash_content(state.base_id, state.content)


def region_labels(base: Base, state: State) -> np.ndarray:
    """(H, W) int32 region id of every pixel at this State."""
    t = state.content.topology
    labels = base.hierarchy.labels if t is None else t.labels
    return region_label_image(labels, state_faces(base, state))


def render_svg(
    base: Base,
    state: State,
    outline: bool = False,
    tolerance: float = DEFAULT_TOLERANCE,
    gradients: bool = False,
    palette: str = "mean",
) -> str:
    """The State's drawing as an SVG document.

    ``gradients``: a region may be filled with a linear gradient fitted to its pixels
    (:mod:`engine.gradients`); ``palette``: "mean" colours or "ink" (black or white by
    lightness, :func:`engine.presets.ink_colours`).
    """
    f = state_faces(base, state)
    t = state.content.topology
    leaves = base if t is None else t  # both carry leaf_sum / leaf_count
    colours = region_colours(leaves.leaf_sum, leaves.leaf_count, f)
    graph = content_graph(base, state.content)
    fills = None
    if palette == "ink":
        colours = ink_colours(colours)
    elif gradients and not outline:
        labels = region_label_image(base.hierarchy.labels if t is None else t.labels, f)
        fills = fit_linear_fills(base.image, labels, f.n_regions)
    return to_svg(graph, f, colours, state.content.geometry, outline, tolerance, fills)


# --------------------------------------------------------------------------- events

STATE_EVENT_TYPES = frozenset(
    {
        "threshold.set",
        "split.stroke",
        "merge.stroke",
        "smooth.stroke",
        "freehand.stroke",
        "undo",
        "redo",
        "paint.configured",
        "paint.enhanced",
    }
)
# Handlers for brush events: type -> fn(base, content, payload, event_id) -> (Content, report).
BRUSHES: dict[str, Any] = dict(BRUSH_HANDLERS)


def _lam(payload: dict) -> float:
    lam = payload.get("lambda")
    if isinstance(lam, bool) or not isinstance(lam, (int, float)) or not 0.0 <= lam <= 1.0:
        raise InputError(f"threshold.set: 'lambda' must be a number in [0, 1], got {lam!r}")
    return float(lam)


def _topology_digest(c: Content) -> str:
    return "" if c.topology is None else c.topology.digest


def diff_contents(base: Base, old: Content, new: Content) -> dict:
    """What changed between two contents, for clients: edges, regions, λ, geometry."""
    fo, fn = content_faces(base, old), content_faces(base, new)
    # Freehand appends edge ids: compare visibility over the longer id range
    n = max(fo.visible.shape[0], fn.visible.shape[0])
    vo, vn = np.zeros(n, bool), np.zeros(n, bool)
    vo[: fo.visible.shape[0]] = fo.visible
    vn[: fn.visible.shape[0]] = fn.visible
    changed_vis = np.flatnonzero(vo != vn)
    og, ng = old.geometry, new.geometry
    # An override a brush left alone is the same array in both (States share what is
    # unchanged): only the others need comparing, which matters once hundreds accumulate.
    geom_changed = sorted(
        k
        for k in og.keys() | ng.keys()
        if (k in og) != (k in ng) or (og[k] is not ng[k] and not np.array_equal(og[k], ng[k]))
    )
    return {
        "lambda": new.lam,
        "shown": np.flatnonzero(vn & ~vo).tolist(),
        "hidden": np.flatnonzero(vo & ~vn).tolist(),
        "n_edges": int(fn.visible.shape[0]),
        "topology_changed": _topology_digest(old) != _topology_digest(new),
        "edges_changed": int(changed_vis.shape[0]),
        "geometry": geom_changed,
        "regions_before": fo.n_regions,
        "regions_after": fn.n_regions,
        "paint_changed": old.paint != new.paint or old.enhancements != new.enhancements,
    }


def _push(stack: tuple, item) -> tuple:
    """Push onto an undo or redo stack, keeping the newest ``UNDO_DEPTH`` entries."""
    return (stack + (item,))[-UNDO_DEPTH:]


def _history_step(state: State, event_type: str) -> tuple[Content | None, State]:
    """Undo or redo: the Content to show and the State with its stacks moved."""
    back = event_type == "undo"
    source = state.undo_stack if back else state.redo_stack
    if not source:
        return None, replace(state, seq=state.seq + 1)
    target = source[-1]
    old = state.content
    if back:
        stacks = {"undo_stack": source[:-1], "redo_stack": _push(state.redo_stack, old)}
    else:
        stacks = {"undo_stack": _push(state.undo_stack, old), "redo_stack": source[:-1]}
    return target, replace(state, content=target, seq=state.seq + 1, **stacks)


def _paint_configured(payload: dict) -> dict:
    from engine.painting import PaintConfig  # painting is optional for vectorizing

    config = payload.get("config")
    if not isinstance(config, dict):
        raise InputError("paint.configured: 'config' must be an object of paint settings")
    return PaintConfig.from_payload(config).to_payload()


def _paint_enhanced(base: Base, payload: dict) -> dict:
    from engine.brushes.strokes import parse_stroke

    levels = payload.get("levels")
    if isinstance(levels, bool) or not isinstance(levels, int) or not 1 <= levels <= 64:
        raise InputError(f"paint.enhanced: 'levels' must be an integer in 1..64, got {levels!r}")
    brush = {"points": payload.get("mask_points"), "radius": payload.get("radius")}
    stroke = parse_stroke(brush, "paint.enhanced (mask_points)", base.shape)
    return {"mask_points": stroke.points.tolist(), "radius": stroke.radius, "levels": levels}


def brush_mask(shape: tuple[int, int], points: np.ndarray, radius: float) -> np.ndarray:
    """(H, W) bool: pixels whose centre lies within ``radius`` of the polyline (area coords)."""
    import cv2

    mask = np.zeros(shape, dtype=np.uint8)
    centre = np.rint((np.asarray(points, float) - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)
    thickness = max(1, int(round(2 * radius)))
    cv2.polylines(mask, [centre], False, 1, thickness=thickness, lineType=cv2.LINE_8, shift=4)
    for x, y in centre.reshape(-1, 2):  # round caps at both ends
        cv2.circle(mask, (int(x), int(y)), int(round(radius * 16)), 1, -1, cv2.LINE_8, shift=4)
    return mask.astype(bool)


def apply_event(
    base: Base,
    state: State,
    event_type: str,
    payload: dict,
    event_id: str = "",
    *,
    with_diff: bool = True,
) -> tuple[State, dict | None, dict]:
    """Apply one event; returns the new State, its diff and a report for clients.

    ``with_diff=False`` skips the diff (None is returned in its place): a replay needs only
    the States, and the diff costs two region computations. Raises :class:`InputError` for
    an event the engine cannot apply (unknown type, bad value); the State is then unchanged
    (it is immutable).
    """
    if state.base_id != base.base_id:
        raise InputError("state belongs to another image")
    old = state.content
    report: dict[str, Any] = {"type": event_type}

    def diff_to(new: Content) -> dict | None:
        return diff_contents(base, old, new) if with_diff else None

    if event_type in ("undo", "redo"):
        target, new_state = _history_step(state, event_type)
        if target is None:
            report.update(action=event_type, applied=False, reason=f"nothing to {event_type}")
            return new_state, diff_to(old), report
        report.update(action=event_type, applied=True)
        return new_state, diff_to(target), report

    if event_type == "threshold.set":
        new = replace(old, lam=_lam(payload))
        report.update(action="threshold", applied=new.lam != old.lam)
    elif event_type in BRUSHES:
        new, brush_report = BRUSHES[event_type](base, old, payload, event_id)
        report.update(brush_report)
    elif event_type == "paint.configured":
        new = replace(old, paint=_paint_configured(payload))
        report.update(action="paint", applied=new.paint != old.paint)
    elif event_type == "paint.enhanced":
        new = replace(old, enhancements=old.enhancements + (_paint_enhanced(base, payload),))
        report.update(action="enhance", applied=True)
    elif event_type in STATE_EVENT_TYPES:
        raise InputError(f"{event_type}: this engine build cannot apply it")
    else:
        raise InputError(f"unknown event type {event_type!r}")
    diff = diff_to(new)
    if new is old:
        return replace(state, seq=state.seq + 1), diff, report
    new_state = replace(
        state,
        content=new,
        undo_stack=_push(state.undo_stack, old),
        redo_stack=(),
        seq=state.seq + 1,
    )
    return new_state, diff, report


def stroke_list(base: Base, state: State):
    """The State's painting (an ``engine.painting.StrokeList``), kept in the Base's cache.

    The paint settings are the last ``paint.configured`` (defaults before one), the segments
    the luminance levels or the current regions, then each enhancement in order.
    """
    from engine.painting import PaintConfig, enhance, paint

    c = state.content
    key = ("strokes", state_hash(state))
    cached = cache_of(base).get(key)
    if cached is not None:
        return cached
    config = PaintConfig.from_payload(c.paint or {})
    labels = region_labels(base, state) if config.source == "regions" else None
    strokes = paint(base.image, config, labels)
    for e in c.enhancements:
        mask = brush_mask(base.shape, np.asarray(e["mask_points"], float), e["radius"])
        strokes = enhance(base.image, strokes, mask, e["levels"], config)
    return cache_of(base).put(key, strokes)


# --------------------------------------------------------------------------- snapshots


class _ArrayTable:
    """The arrays of a snapshot, each stored once however many Contents share it (an undo
    history of 100 Contents shares nearly all of its geometry overrides and Freehand paths:
    storing each per Content made a late-session snapshot 22,000 zip members, 4 s to write)."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}
        self._names: dict[int, str] = {}

    def name(self, arr: np.ndarray) -> str:
        key = id(arr)
        got = self._names.get(key)
        if got is None:
            got = self._names[key] = f"a{len(self.arrays)}"
            self.arrays[got] = arr
        return got


def _content_meta(c: Content, table: _ArrayTable, geometries: dict[int, int], out: list) -> dict:
    """A Content's header entry; its geometry overrides as an index into ``out``, the list of
    distinct override dicts (most brushes leave the dict itself unchanged)."""
    g = geometries.get(id(c.geometry))
    if g is None:
        g = geometries[id(c.geometry)] = len(out)
        out.append([[k, table.name(c.geometry[k])] for k in sorted(c.geometry)])
    recipe = c.topology.recipe if c.topology is not None else ()
    return {
        "lam": c.lam,
        "forced": table.name(c.forced),
        "geometry": g,
        "paint": c.paint,
        "enh": list(c.enhancements),
        "topology": [table.name(path) for path in recipe],
    }


def state_to_bytes(state: State) -> bytes:
    """Serialise a State (content and undo/redo stacks) for snapshots."""
    table = _ArrayTable()
    contents = [state.content, *state.undo_stack, *state.redo_stack]
    geometries: list = []
    seen: dict[int, int] = {}
    metas = [_content_meta(c, table, seen, geometries) for c in contents]
    specs, parts, offset = [], [], 0
    for name, arr in table.arrays.items():
        a = np.ascontiguousarray(arr)
        specs.append([name, a.dtype.str, list(a.shape), offset])
        parts.append(a.tobytes())
        offset += a.nbytes
    header = {
        # one compressed buffer of every array, each stored once, described in the header
        "layout": 3,
        "base_id": state.base_id,
        "seq": state.seq,
        "undo": len(state.undo_stack),
        "redo": len(state.redo_stack),
        "geometries": geometries,
        "contents": metas,
        "arrays": specs,
    }
    head = json.dumps(header).encode()
    # One zlib call over one buffer: the interpreter lock is released while it compresses (a
    # hub writes snapshots beside live edits), where an npz spends it on hundreds of members.
    return _SNAPSHOT_MAGIC + struct.pack("<I", len(head)) + head + zlib.compress(b"".join(parts))


_SNAPSHOT_MAGIC = b"BGS3"


def unpack_snapshot(data: bytes) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and the named arrays of a :func:`state_to_bytes` snapshot (layout 3)."""
    n = struct.unpack("<I", data[4:8])[0]
    header = json.loads(data[8 : 8 + n].decode())
    blob = zlib.decompress(data[8 + n :])
    arrays = {}
    for name, dtype, shape, offset in header["arrays"]:
        count = int(np.prod(shape, dtype=np.int64))
        a = np.frombuffer(blob, dtype=np.dtype(dtype), count=count, offset=offset)
        arrays[name] = a.reshape(shape).copy()
    return header, arrays


def _read_contents(arrays: dict, header: dict) -> list[tuple[dict, np.ndarray, dict, tuple]]:
    """(meta, forced, geometry, recipe) per Content; Contents share what they shared."""
    dicts = [{int(k): arrays[n] for k, n in g} for g in header["geometries"]]
    return [
        (m, arrays[m["forced"]], dicts[m["geometry"]], tuple(arrays[n] for n in m["topology"]))
        for m in header["contents"]
    ]


def state_from_bytes(base: Base, data: bytes) -> State:
    """Inverse of :func:`state_to_bytes`; raises InputError for a snapshot of another image."""
    # Snapshots are stored under engine-state/<ENGINE_VERSION>; earlier layouts belong to
    # earlier engine versions, whose snapshots are never read.
    if data[:4] != _SNAPSHOT_MAGIC:
        raise InputError("not a snapshot of this engine's layout")
    try:
        header, arrays = unpack_snapshot(data)
        contents = _read_contents(arrays, header)
    except (zlib.error, struct.error, ValueError, KeyError, IndexError, TypeError) as exc:
        raise InputError(f"damaged snapshot: {exc}") from exc
    if header["base_id"] != base.base_id:
        raise InputError("snapshot belongs to another image")
    # Freehand maps are rebuilt from their recipes (deterministic); the undo history's
    # recipes are prefixes of one another, so each prefix is rebuilt once for them all.
    rebuilt: dict = {}
    contents = [
        Content(
            lam=float(m["lam"]),
            forced=forced,
            geometry=geometry,
            paint=m["paint"],
            enhancements=tuple(m["enh"]),
            topology=topology_from_recipe(base, recipe, rebuilt),
        )
        for m, forced, geometry, recipe in contents
    ]
    n_undo, n_redo = header["undo"], header["redo"]
    return State(
        base_id=header["base_id"],
        content=contents[0],
        undo_stack=tuple(contents[1 : 1 + n_undo]),
        redo_stack=tuple(contents[1 + n_undo : 1 + n_undo + n_redo]),
        seq=header["seq"],
    )
