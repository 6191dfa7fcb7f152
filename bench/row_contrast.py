"""Row contrast: how strongly a copy's horizontal rows show when seen from about half a metre.

A brush copy painted in rows one pitch apart reads as horizontal scan lines where a mark
narrower than its band leaves a strip of under-colour beside it. This measures it: the
luminance is blurred by a Gaussian of ``VIEW_SIGMA_MM`` (the eye at about half a metre), and
what varies vertically on a scale finer than ``DETAIL_MM`` (the blurred image minus itself
blurred once more, vertically only, by ``DETAIL_MM``) is taken as an RMS in grey levels. The
photo's own figure at the same size is the floor a copy can approach: its fine vertical detail
is picture, not stripes.

Run: ``.venv/bin/python -m bench.row_contrast DIR [NAME ...]`` over the previews
``bench.bench_hardcopy --previews DIR`` writes (NAME_brush-z.png beside NAME_photo.png).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

#: The viewer's blur at about half a metre, mm.
VIEW_SIGMA_MM = 0.5
#: Vertical detail finer than this (a Gaussian's sigma, mm) counts: rows 1.4-2.0 mm apart
#: fall well inside it, the picture's larger forms outside.
DETAIL_MM = 2.5
LUMA = np.array([0.2125, 0.7154, 0.0721])


def row_contrast(image: np.ndarray, px_per_mm: float) -> float:
    """RMS, in grey levels 0-255, of the fine vertical detail of ``image`` ((H, W, 3) sRGB,
    any dtype of 0-255 values, or (H, W) luminance) at ``px_per_mm`` after the viewer's blur."""
    a = np.asarray(image, np.float64)
    if a.ndim == 3 and a.shape[2] == 3:
        a = a @ LUMA
    if a.ndim != 2 or 0 in a.shape:
        raise ValueError(f"row_contrast needs an (H, W, 3) or (H, W) image, got {a.shape}")
    if not (np.isfinite(px_per_mm) and px_per_mm > 0):
        raise ValueError(f"px_per_mm must be a positive number, got {px_per_mm!r}")
    seen = cv2.GaussianBlur(a, (0, 0), VIEW_SIGMA_MM * px_per_mm)
    coarse = cv2.GaussianBlur(seen, (0, 0), sigmaX=0.1, sigmaY=DETAIL_MM * px_per_mm)
    return float(np.sqrt(((seen - coarse) ** 2).mean()))


def _read(path: Path) -> np.ndarray:
    img = cv2.imread(str(path))
    if img is None:
        raise FileNotFoundError(f"cannot read {path}")
    return img[:, :, ::-1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("previews", type=Path, help="directory of bench_hardcopy --previews")
    ap.add_argument("names", nargs="*", help="images (default: every NAME_photo.png there)")
    ap.add_argument("--profile", default="brush-z")
    ap.add_argument("--px-per-mm", type=float, default=4.0)
    args = ap.parse_args()
    names = args.names or sorted(
        p.name[: -len("_photo.png")] for p in args.previews.glob("*_photo.png")
    )
    print(f"| image | {args.profile} row contrast | photo |")
    print("|---|---|---|")
    for name in names:
        copy = args.previews / f"{name}_{args.profile}.png"
        if not copy.exists():
            print(f"note: no {copy}", file=sys.stderr)
            continue
        ours = row_contrast(_read(copy), args.px_per_mm)
        photo = row_contrast(_read(args.previews / f"{name}_photo.png"), args.px_per_mm)
        print(f"| {name} | {ours:.1f} | {photo:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
