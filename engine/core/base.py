"""The Base: everything derived from the image alone, how it is prepared and stored.

``prepare`` builds the immutable :class:`Base` of a working-size image (edge map, hierarchy,
contour graph, leaf colours); ``prepare_cached`` memoises it in the owner's
:class:`engine.cache.EngineCache` and optionally on disk; ``base_to_bytes`` /
``base_from_bytes`` are its codec, which keeps only what is costly or library-dependent to
compute and rebuilds the rest with this package's own integer code.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine import edges as edge_maps
from engine.cache import BASE_CACHE_BYTES, EngineCache
from engine.contour_graph import ContourGraph, trace_contours
from engine.defaults import DEFAULT_MAX_SIDE
from engine.errors import InputError
from engine.hierarchy import Hierarchy, build_hierarchy
from engine.image import load_image_bytes
from engine.limits import MAX_MAX_SIDE, MIN_MAX_SIDE
from engine.regions import leaf_colour_sums
from engine.versions import ENGINE_VERSION


@dataclass(frozen=True)
class PrepareParams:
    """Everything besides the image that determines a Base."""

    max_side: int = DEFAULT_MAX_SIDE
    edges: str = "builtin"  # builtin | se | learned (engine.learned_edges)
    se_model: str | None = None
    # Smallest leaf region in pixels (None: a fixed fraction of the image, see
    # engine.hierarchy.AUTO_MIN_AREA). Lower keeps finer candidate edges for the brushes.
    min_region: int | None = None
    # "fast" (default) or "best": the multiscale hierarchy, a 0.7× scale averaged in, for
    # about twice the preparation time (its scores against the default: BENCHMARKS.md).
    quality: str = "fast"

    def __post_init__(self) -> None:
        lo, hi = MIN_MAX_SIDE, MAX_MAX_SIDE
        if not isinstance(self.max_side, int) or not lo <= self.max_side <= hi:
            raise InputError(f"max_side must be an integer in {lo}..{hi}, got {self.max_side!r}")
        if self.edges not in ("builtin", "se", "learned"):
            raise InputError(f"edges must be 'builtin', 'se' or 'learned', got {self.edges!r}")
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
        if d["edges"] == "learned":
            from engine.learned_edges import model_digest  # OpenCV's dnn

            d["model"] = model_digest()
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
    # where what the brushes and views derive from it is kept: the owner's cache, else (None
    # given) one of the Base's own, bounded by engine.cache.BASE_CACHE_BYTES
    cache: EngineCache | None = None

    def __post_init__(self) -> None:
        if self.cache is None:
            object.__setattr__(self, "cache", EngineCache(BASE_CACHE_BYTES))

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
    ``cache``: the owner's :class:`engine.cache.EngineCache`, which the Base keeps (None: the
    Base makes one of its own, and the grid graph of the hierarchy is not kept).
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
    :class:`engine.cache.EngineCache`; None: not in memory) and, given ``cache_dir``, on disk.

    The disk cache holds only what is costly to compute (edge map, leaf labels, boundary
    strengths); the graph is re-traced from them, which is fast and keeps the file small.
    """
    params = params or PrepareParams()
    key = hashlib.sha256(
        f"{ENGINE_VERSION}/".encode() + params.canonical() + b"/" + hashlib.sha256(data).digest()
    ).hexdigest()
    hit = None if cache is None else cache.get(("base", key))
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
    return base if cache is None else cache.put(("base", key), base)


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
