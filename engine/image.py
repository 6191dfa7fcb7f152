"""Reading images into the engine's working form: RGB uint8 at a bounded working size.

Accepts PNG, JPEG, TIFF and WebP (whatever Pillow decodes), grayscale, palette, RGBA (composited
on white) and 16-bit. The EXIF orientation is applied (a phone photo held upright is upright, as
every viewer shows it). A file that is corrupt, truncated or not an image raises
:class:`~engine.errors.InputError` naming it. A pixel-count limit guards against decompression
bombs before any pixel is decoded.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageOps

from engine.defaults import DEFAULT_MAX_SIDE
from engine.errors import InputError

# 100 megapixels: larger than any camera image a user would vectorize, far below what would
# exhaust memory when decoded (RGBA 16-bit at this size is 800 MB).
DEFAULT_MAX_PIXELS = 100_000_000
ACCEPTED_FORMATS = ("PNG", "JPEG", "TIFF", "WEBP", "MPO")


def load_image(
    path: str | Path, max_side: int | None = DEFAULT_MAX_SIDE, max_pixels: int = DEFAULT_MAX_PIXELS
) -> np.ndarray:
    """Read an image file and return it at working size.

    Returns an array of shape (H, W, 3), dtype uint8, RGB, whose longest side is at most
    ``max_side`` (no resizing when ``max_side`` is None or the image is already smaller).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not an image") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return load_image_bytes(data, max_side=max_side, max_pixels=max_pixels, name=str(path))


def load_image_bytes(
    data: bytes,
    max_side: int | None = DEFAULT_MAX_SIDE,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    name: str = "image",
) -> np.ndarray:
    """Decode image bytes; see :func:`load_image`. ``name`` is used in error messages."""
    if max_side is not None and max_side < 16:
        raise InputError(f"max_side must be at least 16 pixels, got {max_side}")
    if not data:
        raise InputError(f"{name}: empty file, not an image")
    try:
        with warnings.catch_warnings():
            # The size is checked against ``max_pixels`` below, before any pixel is decoded;
            # Pillow's own warning would refuse images under that limit.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(io.BytesIO(data))
            fmt = im.format
            w, h = im.size
            _check_pixel_count(name, w, h, max_pixels)
            if fmt not in ACCEPTED_FORMATS:
                raise InputError(f"{name}: format {fmt} is not supported (PNG, JPEG, TIFF, WebP)")
            im.load()
    except InputError:
        raise
    except Image.DecompressionBombError:
        # Pillow refuses past twice its own limit before handing the image over: read the
        # declared size from the header to say it
        limit = (
            min(max_pixels, 2 * Image.MAX_IMAGE_PIXELS) if Image.MAX_IMAGE_PIXELS else max_pixels
        )
        size = declared_size(data)
        if size is None:
            raise InputError(f"{name}: more pixels than the limit of {limit:,}") from None
        raise InputError(_too_many_pixels(name, *size, limit)) from None
    except Image.UnidentifiedImageError:
        raise InputError(f"{name}: not an image file (unrecognised format)") from None
    except Exception as exc:  # Pillow raises many types for damaged files
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{name}: not a readable image ({reason})") from None
    rgb = _to_rgb_uint8(_upright(im))
    if min(rgb.shape[:2]) < 2:
        raise InputError(f"{name}: {w}x{h} is too small: an image needs at least 2 pixels each way")
    return resize_to_max_side(rgb, max_side)


def _check_pixel_count(name: str, w: int, h: int, max_pixels: int) -> None:
    """Refuse an image of ``w`` x ``h`` px over ``max_pixels``, saying both."""
    if w * h > max_pixels:
        raise InputError(_too_many_pixels(name, w, h, max_pixels))


def _too_many_pixels(name: str, w: int, h: int, limit: int) -> str:
    return f"{name}: {w}x{h} is {w * h:,} pixels, above the limit of {limit:,}"


def declared_size(data: bytes) -> tuple[int, int] | None:
    """The (width, height) in px that image ``data``'s header declares, in any format Pillow
    reads, without Pillow's pixel-count check (which refuses a bomb saying only its pixel
    count); no pixel is decoded. None when no format recognises the header."""
    Image.preinit()
    Image.init()
    for fmt in Image.ID:
        factory, accept = Image.OPEN[fmt]
        if accept is not None and not accept(data[:16]):
            continue
        try:
            return factory(io.BytesIO(data)).size
        except Exception:  # not this format after all: Pillow's open tries the next one too
            continue
    return None


#: The EXIF tag holding how the stored pixels must be turned to be seen upright (1: as stored).
EXIF_ORIENTATION = 0x0112


def exif_orientation(im: Image.Image) -> int:
    """The image's EXIF orientation, 1..8 (1 when absent or unreadable: a damaged EXIF block
    does not make the pixels unusable)."""
    try:
        value = im.getexif().get(EXIF_ORIENTATION, 1)
    except Exception:  # Pillow raises many types for damaged metadata
        return 1
    return value if isinstance(value, int) and 1 <= value <= 8 else 1


def _upright(im: Image.Image) -> Image.Image:
    """``im`` turned as its EXIF orientation says (itself when it needs no turn)."""
    if exif_orientation(im) == 1:
        return im
    return ImageOps.exif_transpose(im)


def upright_image_bytes(data: bytes) -> tuple[bytes, str | None]:
    """The bytes of a photo to show as the engine sees it: ``data`` itself when it needs no
    turn (returns ``(data, None)``), else the pixels turned upright, re-encoded as PNG with no
    orientation tag (returns ``(png, "image/png")``). For servers handing the stored photo back
    to a client that draws it under the engine's edges."""
    try:
        im = Image.open(io.BytesIO(data))
        if exif_orientation(im) == 1:
            return data, None
        turned = ImageOps.exif_transpose(im)
        if turned.mode not in ("1", "L", "LA", "I", "I;16", "P", "RGB", "RGBA"):
            turned = turned.convert("RGB")  # CMYK and the like: PNG cannot hold them
        out = io.BytesIO()
        turned.save(out, "PNG")
    except Exception:  # not an image we can turn: hand it back as it is
        return data, None
    return out.getvalue(), "image/png"


def _to_rgb_uint8(im: Image.Image) -> np.ndarray:
    """Convert any Pillow mode to RGB uint8, compositing alpha on white."""
    mode = im.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        arr = np.asarray(im, dtype=np.float64)
        top = 65535.0 if arr.max() > 255 else 255.0
        g = np.clip(arr / top * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return np.repeat(g[:, :, None], 3, axis=2)
    if mode == "F":
        arr = np.asarray(im, dtype=np.float64)
        lo, hi = float(arr.min()), float(arr.max())
        g = ((arr - lo) / (hi - lo or 1.0) * 255.0 + 0.5).astype(np.uint8)
        return np.repeat(g[:, :, None], 3, axis=2)
    if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in im.info):
        rgba = np.asarray(im.convert("RGBA"), dtype=np.float32)
        alpha = rgba[:, :, 3:4] / 255.0
        rgb = rgba[:, :, :3] * alpha + 255.0 * (1.0 - alpha)
        return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)
    if mode in ("RGB;16", "RGB;16B") or (mode == "RGB" and np.asarray(im).dtype != np.uint8):
        arr = np.asarray(im, dtype=np.float64)
        return np.clip(arr / 257.0 + 0.5, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(np.asarray(im.convert("RGB"), dtype=np.uint8))


def check_rgb_image(image: np.ndarray, who: str) -> np.ndarray:
    """``image`` if it is an (H, W, 3) uint8 array of at least 2×2 px, else :class:`InputError`
    naming ``who`` needs it and what was given instead."""
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        shape = getattr(image, "shape", None)
        raise InputError(f"{who} needs an (H, W, 3) uint8 image, got shape {shape}")
    if image.dtype != np.uint8:
        raise InputError(f"{who} needs a uint8 image, got dtype {image.dtype}")
    if min(image.shape[:2]) < 2:
        raise InputError(
            f"{who} needs an image at least 2×2 px, got {image.shape[1]}×{image.shape[0]}"
        )
    return image


def resize_to_max_side(rgb: np.ndarray, max_side: int | None) -> np.ndarray:
    """Downscale (area interpolation) so the longest side is at most ``max_side``."""
    h, w = rgb.shape[:2]
    if max_side is None or max(h, w) <= max_side:
        return np.ascontiguousarray(rgb)
    scale = max_side / max(h, w)
    size = (max(2, round(w * scale)), max(2, round(h * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
