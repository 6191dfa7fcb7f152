"""Palette painting for brush-z, judged as the copy would look: ``python -m bench.palette_eval``.

For each image: place it on the brush-z canvas (devices.geometry.fit_placement), paint it with
``engine.hardcopy.palette.palette_strokes`` at the canvas's real mm scale, plan it
(``devices.plan.build_plan``), emit and estimate its G-code (the GRBL adapter), render the
G-code as plotted at 4 px/mm (``devices.preview.as_plotted``), blur photo and copy by a
Gaussian of sigma 1 mm and report colour SSIM and PSNR. In the same run: every pixel in its
nearest well (or paper) colour and a Floyd-Steinberg dither to the wells + paper, the
references of issue 22. ``bench.bench_hardcopy`` is the full benchmark; this one is for trying
the painter's settings quickly.

Options: ``--images coffee,chelsea,...`` (skimage names or paths), ``--bsds`` adds the 20 images
of ../shared/data/bsds500-val, ``--sheet OUT.png`` writes photo | copy | both blurred rows,
``--set NAME=VALUE,...`` tries other values of engine.hardcopy.palette's module constants,
``--gamut`` adds the best any optical mix of the wells can show (``gamut_bound``) and the
best mixes of two paints, one well over an under-colour, score (``two_paint_bound``),
``--direction DEG|auto`` paints rows at that angle (auto: along the image's structure).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import ConvexHull, Delaunay
from skimage import data as skdata
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from devices.adapter import adapter_for
from devices.geometry import fit_placement
from devices.plan import build_plan
from devices.preview import as_plotted
from devices.profiles import load_profile
from engine.hardcopy.palette import palette_strokes

PX_PER_MM = 4.0
SIGMA_MM = 1.0
BSDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "bsds500-val" / "images"


def load(name: str) -> np.ndarray:
    if hasattr(skdata, name):
        img = getattr(skdata, name)()
    else:
        img = cv2.cvtColor(cv2.imread(name, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    if img.ndim == 2:
        img = np.stack([img] * 3, -1)
    return np.ascontiguousarray(img[..., :3])


def nearest(img: np.ndarray, pal: np.ndarray) -> np.ndarray:
    d = ((img[:, :, None, :].astype(np.float32) - pal[None, None].astype(np.float32)) ** 2).sum(-1)
    return pal[np.argmin(d, -1)]


def floyd_steinberg(img: np.ndarray, pal: np.ndarray) -> np.ndarray:
    from numba import njit

    @njit(cache=False)
    def fs(a, pal):
        h, w, _ = a.shape
        out = np.empty((h, w, 3), np.uint8)
        for i in range(h):
            for j in range(w):
                best, bd = 0, 1e30
                for k in range(len(pal)):
                    d = 0.0
                    for c in range(3):
                        d += (a[i, j, c] - pal[k, c]) ** 2
                    if d < bd:
                        bd, best = d, k
                for c in range(3):
                    e = a[i, j, c] - pal[best, c]
                    out[i, j, c] = pal[best, c]
                    if j + 1 < w:
                        a[i, j + 1, c] += e * 7 / 16
                    if i + 1 < h:
                        if j > 0:
                            a[i + 1, j - 1, c] += e * 3 / 16
                        a[i + 1, j, c] += e * 5 / 16
                        if j + 1 < w:
                            a[i + 1, j + 1, c] += e * 1 / 16
        return out

    return fs(img.astype(np.float64).copy(), pal.astype(np.float64))


def _closest_on_segments(x, a, b):
    ab = b - a
    t = np.clip(((x - a) @ ab) / max(ab @ ab, 1e-12), 0.0, 1.0)
    return a + t[:, None] * ab


def hull_projection(colours: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Each colour (..., 3) moved to its nearest point of the convex hull of ``vertices``
    (K, 3): the colours an optical mix of those paints can show at all (marks too fine to
    see mix linearly, and the preview and the metric both work in sRGB)."""
    x = np.asarray(colours, np.float64).reshape(-1, 3)
    v = np.asarray(vertices, np.float64)
    out = x.copy()
    outside = Delaunay(v).find_simplex(x) < 0
    y = x[outside]
    best = np.full(len(y), np.inf)
    proj = y.copy()
    for tri in ConvexHull(v).simplices:
        a, b, c = v[tri]
        n = np.cross(b - a, c - a)
        n = n / np.linalg.norm(n)
        p = y - ((y - a) @ n)[:, None] * n  # onto the facet's plane
        # inside the triangle: every edge sees p on the inner side
        inside = np.ones(len(y), bool)
        for e0, e1 in ((a, b), (b, c), (c, a)):
            inside &= (np.cross(e1 - e0, p - e0) @ n) >= -1e-9
        cands = [np.where(inside[:, None], p, np.inf)]
        cands += [_closest_on_segments(y, e0, e1) for e0, e1 in ((a, b), (b, c), (c, a))]
        for q in cands:
            d = ((q - y) ** 2).sum(1)
            better = d < best
            best[better], proj[better] = d[better], q[better]
    out[outside] = proj
    return out.reshape(np.shape(colours))


def gamut_bound(photo: np.ndarray, pal: np.ndarray) -> tuple[float, float]:
    """SSIM / PSNR of the photo seen from a metre against its nearest colours that any mix
    of the paints ``pal`` (K, 3) can show: no copy in those paints has a higher PSNR (each
    pixel of a blurred copy is such a mix, and the nearest one is the least squared error);
    its SSIM is what that best-by-pixel copy scores, not a strict bound."""
    seen = cv2.GaussianBlur(photo.astype(np.float64), (0, 0), SIGMA_MM * PX_PER_MM)
    best = hull_projection(seen, pal)
    ssim = structural_similarity(seen, best, channel_axis=2, data_range=255)
    return float(ssim), float(peak_signal_noise_ratio(seen, best, data_range=255))


def two_paint_projection(colours: np.ndarray, wells: np.ndarray, paper, a_min: float) -> np.ndarray:
    """Each colour (..., 3) moved to its nearest mix of two paints, what one spot of the
    palette painter shows: an under-colour (a well or the paper) and one well over it covering
    a share in [a_min, 1] of the spot, or nothing over it."""
    x = np.asarray(colours, np.float64).reshape(-1, 3)
    w = np.asarray(wells, np.float64)
    best = np.full(len(x), np.inf)
    out = x.copy()
    for u in np.vstack([w, np.asarray(paper, np.float64).reshape(1, 3)]):
        for c in w:
            d = c - u
            dd = float(d @ d)
            covers = [np.zeros(len(x))]
            if dd > 1e-9:
                covers.append(np.clip(((x - u) @ d) / dd, a_min, 1.0))
            for a in covers:
                q = u + a[:, None] * d
                e = ((q - x) ** 2).sum(1)
                better = e < best
                best[better], out[better] = e[better], q[better]
    return out.reshape(np.shape(colours))


def two_paint_bound(photo: np.ndarray, wells: np.ndarray, paper, a_min: float):
    """SSIM / PSNR of the photo seen from a metre against its nearest two-paint mixes
    (:func:`two_paint_projection`): what a copy scores whose every blurred pixel shows one
    well over one under-colour, as a spot of the painter's two layers does where the blur
    spans no boundary between its marks."""
    seen = cv2.GaussianBlur(photo.astype(np.float64), (0, 0), SIGMA_MM * PX_PER_MM)
    best = two_paint_projection(seen, wells, paper, a_min)
    ssim = structural_similarity(seen, best, channel_axis=2, data_range=255)
    return float(ssim), float(peak_signal_noise_ratio(seen, best, data_range=255))


def scores(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    s = SIGMA_MM * PX_PER_MM
    ba = cv2.GaussianBlur(a, (0, 0), s)
    bb = cv2.GaussianBlur(b, (0, 0), s)
    ssim = structural_similarity(ba, bb, channel_axis=2, data_range=255)
    return float(ssim), float(peak_signal_noise_ratio(ba, bb, data_range=255))


def _a_min(profile) -> float:
    """The painter's least coverage: its narrowest mark over its top layer's row pitch."""
    import engine.hardcopy.palette as palette

    w_min, w_max = profile.brush_range
    return min(1.0, w_min / min(max(palette.PITCH_MM, w_min), w_max))


def evaluate(
    name: str,
    profile,
    sheet_rows: list | None = None,
    gamut: bool = False,
    direction: float | None = 0.0,
) -> dict:
    img = load(name)
    h, w = img.shape[:2]
    pl = fit_placement(w, h, profile)
    wells = np.array([wl.colour for wl in profile.wells], np.uint8)
    paper = np.array([255, 255, 255], np.uint8)
    t0 = time.perf_counter()
    sl = palette_strokes(
        img, pl.scale, wells, reload_length_mm=profile.reload_length, direction=direction
    )
    t_paint = time.perf_counter() - t0
    plan = build_plan(sl, profile)
    prog = adapter_for(profile).emit(plan)
    t_plan = time.perf_counter() - t0
    minutes = adapter_for(profile).estimate(prog) / 60
    size = (round(w * pl.scale * PX_PER_MM), round(h * pl.scale * PX_PER_MM))
    photo = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    # what the G-code puts on paper (devices.preview), at the photo's canvas size
    copy = cv2.resize(as_plotted(plan, prog, PX_PER_MM), size, interpolation=cv2.INTER_AREA)
    pal = np.vstack([wells, paper[None]])
    r = {
        "name": Path(name).stem,
        "copy": scores(photo, copy),
        "nearest": scores(photo, nearest(photo, pal)),
        "dither": scores(photo, floyd_steinberg(photo, pal)),
        "gamut": gamut_bound(photo, pal) if gamut else (float("nan"),) * 2,
        "two_paint": two_paint_bound(photo, wells, paper, _a_min(profile))
        if gamut
        else (float("nan"),) * 2,
        "minutes": minutes,
        "strokes": len(sl),
        "drawn_m": plan.stats["drawn_mm"] / 1000,
        "reloads": plan.stats["reloads"],
        "paint_s": t_paint,
        "plan_s": t_plan,
    }
    if sheet_rows is not None:
        b = SIGMA_MM * PX_PER_MM
        blur = [cv2.GaussianBlur(x, (0, 0), b) for x in (photo, copy)]
        sheet_rows.append(np.hstack([photo, copy, *blur]))
    return r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", default="coffee,chelsea,astronaut")
    ap.add_argument("--bsds", action="store_true")
    ap.add_argument("--sheet", default=None)
    ap.add_argument("--set", default="", help="NAME=VALUE,... module constants to try")
    ap.add_argument("--gamut", action="store_true", help="also the best any mix of the wells shows")
    ap.add_argument("--direction", default="0", help="rows' angle in degrees, or auto")
    args = ap.parse_args()
    import engine.hardcopy.palette as palette

    for item in filter(None, args.set.split(",")):
        key, value = item.split("=")
        setattr(palette, key, type(getattr(palette, key))(float(value)))
    names = [n for n in args.images.split(",") if n]
    if args.bsds:
        names += sorted(str(p) for p in BSDS.glob("*.jpg"))
    profile = load_profile("brush-z")
    rows: list | None = [] if args.sheet else None
    print(
        f"{'image':<12} {'copy SSIM/PSNR':>16} {'nearest':>14} {'dither':>14} {'gamut':>14} "
        f"{'2 paints':>11} "
        f"{'min':>6} {'strokes':>7} {'drawn m':>7} {'reloads':>7} {'paint s':>7} {'plan s':>6}"
    )
    for n in names:
        direction = None if args.direction == "auto" else float(args.direction)
        r = evaluate(n, profile, rows, args.gamut, direction)
        print(
            f"{r['name']:<12} {r['copy'][0]:>7.3f}/{r['copy'][1]:>5.1f} dB "
            f"{r['nearest'][0]:>5.2f}/{r['nearest'][1]:>5.1f} {r['dither'][0]:>5.2f}/"
            f"{r['dither'][1]:>5.1f} {r['gamut'][0]:>5.2f}/{r['gamut'][1]:>5.1f} "
            f"{r['two_paint'][0]:>5.2f}/{r['two_paint'][1]:>5.1f} "
            f"{r['minutes']:>6.1f} {r['strokes']:>7} {r['drawn_m']:>7.1f} "
            f"{r['reloads']:>7} {r['paint_s']:>7.2f} {r['plan_s']:>6.2f}",
            flush=True,
        )
    if rows:
        wmax = max(r.shape[1] for r in rows)
        pad = [
            np.pad(r, ((0, 8), (0, wmax - r.shape[1]), (0, 0)), constant_values=255) for r in rows
        ]
        cv2.imwrite(args.sheet, cv2.cvtColor(np.vstack(pad), cv2.COLOR_RGB2BGR))


if __name__ == "__main__":
    main()
