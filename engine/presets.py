"""Presets of the vector drawing: named sets of options, as a tracer's presets are.

A preset fixes the global detail level λ and how the regions are drawn; nothing else. Each is
documented by its ``summary`` (what the command line's help and the API show) so the words a
user reads are the options applied. :func:`preset_table` is the JSON a client shows as a
selector; a client applies one by sending its ``lambda`` as a ``threshold.set`` and asking the
export for its drawing options.

:func:`detail_lambda` makes the slider even: λ itself is a contrast, and equal steps of it
change the drawing very unequally (most boundaries of a photo lie in a narrow band of λ). A
detail level d in [0, 1] instead names the λ at which the drawing has ``n_leaves ** d``
regions, so every equal step of d multiplies the number of regions by the same factor;
:func:`detail_keep` gives as many regions by merging the leaves by fit instead (the command
line's ``--detail``), which draws them closer to the photo than a cut of the hierarchy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.defaults import DEFAULT_PRESET, PRESET_SUMMARIES
from engine.errors import InputError

__all__ = [
    "DEFAULT_PRESET",
    "PRESETS",
    "Preset",
    "detail_keep",
    "detail_lambda",
    "detail_lambdas",
    "preset",
    "preset_table",
    "regions_lambda",
    "regions_lambdas",
    "svg_options",
    "TextureRule",
    "texture_rule",
]


@dataclass(frozen=True)
class Preset:
    """One named set of drawing options.

    Attributes
    ----------
    name : the preset's name.
    lam : the global detail level λ in [0, 1] it starts at.
    outline : draw the visible edges only, no fills.
    gradients : a region's fill may be a linear gradient fitted to its pixels.
    palette : "mean" (each region its mean colour) or "ink" (a pen drawing in black on white,
        :func:`engine.svg.to_lineart_svg`).
    keep : below 1, the drawing has at most that share of the leaf regions: neighbours merge
        by how well one fill still fits them (:func:`engine.fit_merge.compact_faces`), and
        further while a merge costs next to nothing; 1 draws every region of the cut.
    texture : a compact drawing (keep below 1) spends part of its paths on texture blobs
        over the fills (:func:`texture_rule`, :mod:`engine.texture`).
    summary : what it draws, in the words the command line's help shows
        (:data:`engine.defaults.PRESET_SUMMARIES`, kept there so the help loads no engine).
    """

    name: str
    lam: float
    outline: bool = False
    gradients: bool = False
    palette: str = "mean"
    keep: float = 1.0
    texture: bool = False

    @property
    def summary(self) -> str:
        return PRESET_SUMMARIES[self.name]


# the photo preset's share of the leaf regions (measured in BENCHMARKS.md, "Vector drawing":
# fewer loses the fidelity of textured photos, more their economy)
COMPACT_KEEP = 0.12


@dataclass(frozen=True)
class TextureRule:
    """How a compact drawing spends paths on texture blobs (:mod:`engine.texture`).

    Attributes
    ----------
    share : of its paths, the share that are blobs.
    threshold : luma levels the photo must differ from the fills by to make a blob.
    min_pixels : the smallest blob.
    """

    share: float
    threshold: float
    min_pixels: int


# At the photo preset's budget (COMPACT_KEEP of the leaves, and below) a few blobs of strong
# contrast, the paths mostly regions (whose curved gradients draw shading finer than a blob
# would); from TEXTURE_FULL of the leaves (half a tracer's paths) nearly half the paths as
# small blobs of faint texture; linear between (measured in BENCHMARKS.md, "Vector drawing":
# more blobs lower PSNR at the coarse budget, none leave texture flat)
COARSE_TEXTURE = TextureRule(share=0.15, threshold=8.0, min_pixels=16)
FINE_TEXTURE = TextureRule(share=0.45, threshold=4.0, min_pixels=8)
TEXTURE_FULL = 0.25

PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("photo", 0.0, gradients=True, keep=COMPACT_KEEP, texture=True),
        Preset("detailed", 0.0, gradients=True),
        Preset("poster", 0.3),
        Preset("outline", 0.5, outline=True),
        Preset("lineart", 0.3, palette="ink"),
    )
}


def preset(name: str) -> Preset:
    """The preset called ``name``; an :class:`InputError` naming the choices otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}") from None


def svg_options(p: Preset) -> dict:
    """The keyword options of :func:`engine.core.render_svg` that draw preset ``p``."""
    return {
        "outline": p.outline,
        "gradients": p.gradients,
        "palette": p.palette,
        "keep": p.keep,
        "texture": p.texture,
    }


def preset_table() -> list[dict]:
    """Every preset as JSON-able options: name, lambda, outline, gradients, palette, keep,
    texture, summary."""
    return [
        {
            "name": p.name,
            "lambda": p.lam,
            "outline": p.outline,
            "gradients": p.gradients,
            "palette": p.palette,
            "keep": p.keep,
            "texture": p.texture,
            "summary": p.summary,
        }
        for p in PRESETS.values()
    ]


def regions_lambdas(n_leaves: int, merge_altitudes: np.ndarray, regions) -> np.ndarray:
    """(len(regions),) float64: for each count in ``regions``, the lowest λ whose cut has at
    most that many regions (λ 0 when every leaf fits), the altitudes sorted once.

    ``merge_altitudes``: the λ of each merge of the hierarchy (a binary partition tree's
    non-leaf altitudes, ``Hierarchy.altitudes[n_leaves:]``); at λ the drawing has
    ``n_leaves`` minus the merges at or below λ regions.
    """
    alt = np.sort(np.asarray(merge_altitudes, dtype=np.float64))
    alt = alt[np.isfinite(alt)]
    counts = np.maximum(1, np.asarray([int(r) for r in regions], dtype=np.int64))
    merges = n_leaves - counts  # merges that must have happened
    out = np.zeros(merges.shape[0])
    due = merges > 0
    if alt.shape[0]:
        out[due] = np.minimum(1.0, alt[np.minimum(merges[due], alt.shape[0]) - 1])
    return out


def regions_lambda(n_leaves: int, merge_altitudes: np.ndarray, regions: int) -> float:
    """The lowest λ whose cut has at most ``regions`` regions: :func:`regions_lambdas` at one
    count."""
    return float(regions_lambdas(n_leaves, merge_altitudes, [regions])[0])


def detail_lambdas(n_leaves: int, merge_altitudes: np.ndarray, details) -> np.ndarray:
    """(len(details),) float64: the λ whose cut has about ``n_leaves ** d`` regions for each
    detail level ``d`` in [0, 1] (1 is λ 0, every leaf region; 0 the λ of the last merge);
    see :func:`regions_lambdas` for ``merge_altitudes``."""
    details = list(details)
    for d in details:
        if isinstance(d, bool) or not 0.0 <= float(d) <= 1.0:
            raise InputError(f"detail must be a number in [0, 1], got {d!r}")
    if n_leaves <= 1:
        return np.zeros(len(details))
    regions = [round(n_leaves ** float(d)) for d in details]
    return regions_lambdas(n_leaves, merge_altitudes, regions)


def detail_lambda(n_leaves: int, merge_altitudes: np.ndarray, detail: float) -> float:
    """The λ whose cut has about ``n_leaves ** detail`` regions: :func:`detail_lambdas` at one
    level."""
    return float(detail_lambdas(n_leaves, merge_altitudes, [detail])[0])


def detail_keep(n_leaves: int, detail: float) -> float:
    """The share of the ``n_leaves`` leaf regions that leaves about ``n_leaves ** detail`` of
    them: the ``keep`` of a compact drawing at λ 0 (:func:`engine.fit_merge.compact_faces`)
    at detail level ``detail`` in [0, 1]; fewer where neighbours are one shading."""
    if isinstance(detail, bool) or not 0.0 <= float(detail) <= 1.0:
        raise InputError(f"detail must be a number in [0, 1], got {detail!r}")
    if n_leaves <= 1:
        return 1.0
    return min(1.0, max(1, round(n_leaves ** float(detail))) / n_leaves)


def texture_rule(keep: float) -> TextureRule:
    """The texture rule of a compact drawing that keeps ``keep`` of the leaf regions:
    :data:`COARSE_TEXTURE` up to :data:`COMPACT_KEEP`, :data:`FINE_TEXTURE` from
    :data:`TEXTURE_FULL`, each field linear between (``min_pixels`` rounded)."""
    t = min(1.0, max(0.0, (float(keep) - COMPACT_KEEP) / (TEXTURE_FULL - COMPACT_KEEP)))
    a, b = COARSE_TEXTURE, FINE_TEXTURE
    # weighted so that either end is exactly its rule
    return TextureRule(
        share=(1 - t) * a.share + t * b.share,
        threshold=(1 - t) * a.threshold + t * b.threshold,
        min_pixels=round((1 - t) * a.min_pixels + t * b.min_pixels),
    )
