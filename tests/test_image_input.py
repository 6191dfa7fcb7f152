"""Image input: formats, modes, working size, and a clear error for every bad file."""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from engine.errors import InputError
from engine.image import load_image, load_image_bytes
from tests.conftest import small


def _encode(arr, fmt, **kw) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format=fmt, **kw)
    return buf.getvalue()


@pytest.mark.parametrize("fmt", ["PNG", "JPEG", "TIFF", "WEBP"])
def test_formats_decode_to_rgb(fmt):
    img = small("astronaut", 64)
    out = load_image_bytes(_encode(img, fmt, **({"quality": 95} if fmt == "JPEG" else {})))
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.abs(out.astype(int) - img).mean() < 6


def test_grayscale_rgba_and_16_bit():
    g = small("camera", 64)[:, :, 0]
    out = load_image_bytes(_encode(g, "PNG"))
    assert out.shape == (*g.shape, 3) and (out[:, :, 0] == g).all()
    rgba = np.zeros((10, 10, 4), np.uint8)
    rgba[:, :5] = (255, 0, 0, 255)  # opaque red; the rest fully transparent → white
    out = load_image_bytes(_encode(rgba, "PNG"))
    assert (out[:, :5] == (255, 0, 0)).all() and (out[:, 5:] == 255).all()
    g16 = (np.arange(100 * 100).reshape(100, 100) * 6).astype(np.uint16)
    buf = io.BytesIO()
    Image.fromarray(g16).save(buf, format="PNG")
    out = load_image_bytes(buf.getvalue())
    assert out.dtype == np.uint8 and out.max() > 200 and out[0, 0, 0] == 0


def test_working_size_keeps_aspect():
    img = small("coffee", 400)
    out = load_image_bytes(_encode(img, "PNG"), max_side=100)
    assert max(out.shape[:2]) == 100
    assert abs(out.shape[1] / out.shape[0] - img.shape[1] / img.shape[0]) < 0.02


def test_bad_files_get_one_clear_error(tmp_path):
    good = _encode(small("coffee", 128), "PNG")
    cases = {
        "empty.png": b"",
        "text.png": b"this is not an image at all",
        "truncated.png": good[: len(good) // 3],
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(InputError, match=name):
            load_image(p)
    with pytest.raises(InputError, match="no such file"):
        load_image(tmp_path / "missing.png")
    with pytest.raises(InputError, match="directory"):
        load_image(tmp_path)
    with pytest.raises(InputError, match="above the limit"):
        load_image_bytes(good, max_pixels=1000)


def test_cli_bad_input_exit_code_2(tmp_path):
    p = tmp_path / "broken.jpg"
    p.write_bytes(b"\xff\xd8\xff\xe0garbage")
    r = subprocess.run(
        [sys.executable, "-m", "brushgraph", "vectorize", str(p), "-o", str(tmp_path / "o.svg")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines[-1].startswith("brushgraph: error:") and "broken.jpg" in lines[-1]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o.svg").exists()


def test_cli_vectorize_and_inspect(tmp_path):
    src = tmp_path / "coffee.png"
    Image.fromarray(small("coffee", 160)).save(src)
    out = tmp_path / "coffee.svg"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "brushgraph",
            "vectorize",
            str(src),
            "-o",
            str(out),
            "--threshold",
            "0.2",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.read_text().startswith("<svg") and "regions" in r.stdout
    assert "hierarchy" in r.stderr  # the stage progress
    ucm = tmp_path / "ucm.png"
    r = subprocess.run(
        [sys.executable, "-m", "brushgraph", "inspect", str(src), "--ucm", str(ucm)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "leaf regions" in r.stdout and "λ=0.5" in r.stdout
    u = np.asarray(Image.open(ucm))
    assert u.dtype == np.uint16 and u.shape == (107, 160) and u.max() > 0 and (u == 0).mean() > 0.5


def _upright_picture() -> np.ndarray:
    """A 24×40 landscape picture whose every turn and mirror differs: a red block top-left, a
    blue bar along the bottom, green at the right edge's top."""
    img = np.full((24, 40, 3), 220, np.uint8)
    img[2:10, 2:12] = (200, 30, 30)
    img[18:22, 4:30] = (30, 30, 200)
    img[2:6, 34:38] = (30, 170, 30)
    return img


#: EXIF orientation -> how a camera stored an upright picture under that tag.
STORED_AS = {
    1: lambda a: a,
    2: lambda a: a[:, ::-1],
    3: lambda a: a[::-1, ::-1],
    4: lambda a: a[::-1, :],
    5: lambda a: np.transpose(a, (1, 0, 2)),
    6: lambda a: np.rot90(a, 1),  # turned a quarter anticlockwise: shown after a clockwise turn
    7: lambda a: np.transpose(a[::-1, ::-1], (1, 0, 2)),
    8: lambda a: np.rot90(a, -1),
}


def _with_orientation(arr: np.ndarray, orientation: int, fmt: str) -> bytes:
    im = Image.fromarray(np.ascontiguousarray(arr))
    exif = Image.Exif()
    exif[0x0112] = orientation
    buf = io.BytesIO()
    im.save(buf, format=fmt, exif=exif, **({"quality": 95} if fmt == "JPEG" else {}))
    return buf.getvalue()


@pytest.mark.parametrize("fmt", ["PNG", "JPEG"])
@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_is_applied_on_load(fmt, orientation, tmp_path):
    upright = _upright_picture()
    data = _with_orientation(STORED_AS[orientation](upright), orientation, fmt)
    (tmp_path / "photo").write_bytes(data)
    for got in (load_image_bytes(data, max_side=None), load_image(tmp_path / "photo", None)):
        assert got.shape == upright.shape
        if fmt == "PNG":
            assert np.array_equal(got, upright)
            continue
        # JPEG blurs the blocks: the upright picture is by far the nearest of its four
        # same-shaped arrangements
        errors = [
            np.abs(got.astype(int) - a).mean()
            for a in (upright, upright[:, ::-1], upright[::-1], upright[::-1, ::-1])
        ]
        assert errors[0] < 8 and min(errors[1:]) > 3 * errors[0], errors


def test_upright_bytes_hand_back_what_the_engine_sees():
    from engine.image import upright_image_bytes

    upright = _upright_picture()
    plain = _encode(upright, "PNG")
    assert upright_image_bytes(plain) == (plain, None)
    assert upright_image_bytes(b"not an image") == (b"not an image", None)
    turned, media = upright_image_bytes(_with_orientation(STORED_AS[6](upright), 6, "PNG"))
    assert media == "image/png"
    with Image.open(io.BytesIO(turned)) as im:
        assert im.getexif().get(0x0112, 1) == 1
        assert np.array_equal(np.asarray(im.convert("RGB")), upright)


def test_a_damaged_exif_block_leaves_the_pixels_usable():
    upright = _upright_picture()
    data = _with_orientation(upright, 1, "JPEG")
    at = data.index(b"Exif\x00\x00")
    broken = data[: at + 6] + b"\xff" * 8 + data[at + 14 :]  # the TIFF header garbled
    got = load_image_bytes(broken, max_side=None)
    assert got.shape == upright.shape
