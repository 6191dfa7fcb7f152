"""Rasterise an SVG of filled paths (ours or another tracer's) to an RGB array, for checks.

Independent of the writer in ``engine.svg``: paths are parsed by svgelements (transforms
applied), curves flattened, and each path filled by pixel-centre sampling under the even-odd rule,
without anti-aliasing, in document order on a white canvas.
"""

from __future__ import annotations

import numpy as np
import svgelements as se
from skimage.draw import polygon2mask


def _subpaths(path: se.Path, step: float = 0.5) -> list[np.ndarray]:
    polys: list[np.ndarray] = []
    current: list[tuple[float, float]] = []
    for seg in path.segments():
        if isinstance(seg, se.Move):
            if len(current) >= 3:
                polys.append(np.asarray(current))
            current = [(seg.end.x, seg.end.y)]
        elif isinstance(seg, se.Close):
            if len(current) >= 3:
                polys.append(np.asarray(current))
            current = []
        elif isinstance(seg, se.Line):
            current.append((seg.end.x, seg.end.y))
        else:
            n = max(2, int(seg.length(error=1e-2) / step) + 1)
            pts = seg.npoint(np.linspace(0, 1, n)[1:])
            current.extend(map(tuple, pts))
    if len(current) >= 3:
        polys.append(np.asarray(current))
    return polys


def _toggle(mask: np.ndarray, poly: np.ndarray) -> None:
    """Flip ``mask`` at pixels whose centre lies inside ``poly`` (x, y area coordinates)."""
    x0 = max(int(np.floor(poly[:, 0].min())), 0)
    x1 = min(int(np.ceil(poly[:, 0].max())), mask.shape[1])
    y0 = max(int(np.floor(poly[:, 1].min())), 0)
    y1 = min(int(np.ceil(poly[:, 1].max())), mask.shape[0])
    if x1 <= x0 or y1 <= y0:
        return
    local = poly - (x0, y0) - 0.5  # pixel centres at integers
    inside = polygon2mask((y1 - y0, x1 - x0), local[:, ::-1])
    mask[y0:y1, x0:x1] ^= inside


def rasterize(svg_text: str, width: int, height: int) -> np.ndarray:
    """Render filled paths of ``svg_text`` into (height, width, 3) uint8 RGB."""
    import io

    doc = se.SVG.parse(io.StringIO(svg_text), reify=True, width=width, height=height)
    canvas = np.full((height, width, 3), 255, dtype=np.uint8)
    for element in doc.elements():
        if not isinstance(element, se.Path) or element.fill is None or element.fill.value is None:
            continue
        polys = _subpaths(element)
        if not polys:
            continue
        colour = element.fill
        mask = np.zeros((height, width), dtype=bool)
        for poly in polys:  # even-odd: toggle coverage polygon by polygon
            _toggle(mask, poly)
        canvas[mask] = (colour.red, colour.green, colour.blue)
    return canvas


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB between two uint8 images of one shape."""
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)
