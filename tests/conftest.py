"""Shared fixtures: small real images (skimage.data) and synthetic images with known answers."""

from __future__ import annotations

import os
import struct
import uuid
import zlib

import numpy as np
import pytest
import skimage.data
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from bench.chromium import CHROMIUM
from engine.image import resize_to_max_side
from tests.backends import BACKENDS


def small(name: str, max_side: int = 192) -> np.ndarray:
    """An ``skimage.data`` image as (H, W, 3) uint8 RGB at a small working size."""
    img = getattr(skimage.data, name)()
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return resize_to_max_side(np.ascontiguousarray(img[:, :, :3]), max_side)


def png_header(width: int, height: int) -> bytes:
    """A PNG that declares ``width`` x ``height`` px and holds almost no pixel data: what a
    decompression bomb shows the decoder before it inflates."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\x00" * 16)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def make_shapes_image() -> tuple[np.ndarray, np.ndarray]:
    """A 160×200 grey background with a disc and three squares of different contrasts.

    Returns the RGB image (with a little seeded noise) and the true label image
    (0 background, 1 disc, 2..4 squares).
    """
    h, w = 160, 200
    truth = np.zeros((h, w), dtype=np.int32)
    yy, xx = np.mgrid[0:h, 0:w]
    truth[(yy - 55.5) ** 2 + (xx - 60.5) ** 2 <= 32.0**2] = 1
    truth[20:60, 120:170] = 2
    truth[100:140, 110:150] = 3
    truth[105:135, 20:60] = 4
    grey = np.array([128, 30, 220, 170, 90], dtype=np.uint8)
    colour = np.stack([grey, grey, grey], axis=1)
    colour[1] = (200, 60, 60)
    img = colour[truth]
    rng = np.random.default_rng(7)
    noisy = np.clip(img.astype(np.int16) + rng.normal(0, 3, img.shape).round(), 0, 255)
    return noisy.astype(np.uint8), truth


@pytest.fixture(scope="session")
def shapes_image():
    """The shapes picture of :func:`make_shapes_image` and its true labels."""
    return make_shapes_image()


def _browser_missing() -> str | None:
    if not os.access(CHROMIUM, os.X_OK):
        return (
            f"browser test: no Chromium at {CHROMIUM} (apt-get install chromium, as .ci/run does)"
        )
    return None


def pytest_collection_modifyitems(config, items):
    reason = _browser_missing()
    if reason is None:
        return
    skip = pytest.mark.skip(reason=reason)
    for item in items:
        if item.get_closest_marker("browser") is not None:
            item.add_marker(skip)


@pytest.fixture(params=BACKENDS)
def new_url(request, tmp_path):
    """A factory of URLs of fresh, empty databases on the backend under test."""
    made = []

    def make(name: str = "events") -> str:
        if request.param == "sqlite":
            return f"sqlite:///{tmp_path / (name + '.db')}"
        server = make_url(os.environ["BRUSHGRAPH_TEST_POSTGRES"])
        db = f"bgtest_{uuid.uuid4().hex[:12]}"
        admin = create_engine(server, isolation_level="AUTOCOMMIT")
        with admin.connect() as conn:
            conn.execute(text(f"CREATE DATABASE {db}"))
        admin.dispose()
        made.append(db)
        return server.set(database=db).render_as_string(hide_password=False)

    yield make
    if made:
        admin = create_engine(os.environ["BRUSHGRAPH_TEST_POSTGRES"], isolation_level="AUTOCOMMIT")
        with admin.connect() as conn:
            for db in made:
                conn.execute(text(f"DROP DATABASE IF EXISTS {db} WITH (FORCE)"))
        admin.dispose()
