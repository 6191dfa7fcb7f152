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
