"""The learned CNN boundary detector (engine.learned_edges, ``--edges learned``) and its
training script (bench/train_edges.py, which needs the optional ``train`` extra)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import skimage.data

from engine import edges, learned_edges
from engine.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def disc_image(n: int = 160, radius: float = 40.0, seed: int = 0) -> np.ndarray:
    """A mid-grey disc on a light ground (centre at the middle), mild seeded noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:n, 0:n]
    inside = (yy - n / 2) ** 2 + (xx - n / 2) ** 2 <= radius**2
    grey = np.where(inside, 90.0, 190.0) + rng.normal(0.0, 3.0, (n, n))
    rgb = np.stack([grey, grey * 0.95, grey * 0.9], axis=-1)
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


def test_shipped_model_is_package_data_of_the_installed_engine():
    import importlib.resources

    shipped = importlib.resources.files("engine") / "models" / "edges.onnx"
    assert shipped.is_file()
    assert Path(str(shipped)).resolve() == learned_edges.MODEL_PATH
    assert learned_edges.MODEL_PATH.stat().st_size <= 5 * 2**20
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '"*.onnx"' in pyproject  # so a non-editable install carries the model too


SCRIPT = """
import hashlib, socket, sys
import cv2, numpy as np, skimage.data
img = cv2.resize(skimage.data.astronaut(), (200, 150), interpolation=cv2.INTER_AREA)
def no_network(*a, **k):
    raise RuntimeError("network used")
socket.socket.connect = socket.socket.connect_ex = no_network
cv2.setNumThreads(int(sys.argv[1]))  # the caller's thread count must not matter
from engine import learned_edges
e = learned_edges.learned_oriented_edges(img)
assert "torch" not in sys.modules
print(hashlib.sha256(e.strength.tobytes() + e.normal.tobytes() + e.minor.tobytes()).hexdigest())
print(cv2.getNumThreads())
"""


def test_inference_is_bit_identical_in_fresh_processes_without_network_or_torch():
    runs = []
    for threads in (1, 2):
        out = subprocess.run(
            [sys.executable, "-c", SCRIPT, str(threads)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=120,
            check=True,
        )
        digest, after = out.stdout.split()
        assert int(after) == threads  # inference restores the caller's setting
        runs.append(digest)
    assert runs[0] == runs[1]


def test_disc_map_peaks_on_its_rim():
    n, radius = 160, 40.0
    p = learned_edges.boundary_probability(disc_image(n, radius))
    assert p.shape == (n, n) and p.dtype == np.float32 and 0.0 <= p.min() and p.max() <= 1.0
    # along every ray from the centre, the strongest response lies on the rim
    angles = np.linspace(0.0, 2.0 * np.pi, 72, endpoint=False)
    r = np.arange(5.0, 70.0, 0.5)
    xs = n / 2 + np.cos(angles)[:, None] * r
    ys = n / 2 + np.sin(angles)[:, None] * r
    profile = cv2.remap(p, xs.astype(np.float32), ys.astype(np.float32), cv2.INTER_LINEAR)
    peak = r[np.argmax(profile, axis=1)]
    assert np.all(np.abs(peak - radius) <= 2.5), peak
    rim = profile[:, np.abs(r - radius) <= 1.0].max(axis=1)
    flat = profile[:, (r < radius - 10) | (r > radius + 10)].max(axis=1)
    assert rim.min() > 0.5 and flat.max() < 0.5 * rim.min()


def test_normal_points_across_the_disc_rim():
    n, radius = 160, 40.0
    e = edges.oriented_edges(disc_image(n, radius), "learned")
    assert e.strength.shape == e.normal.shape == e.minor.shape == (n, n)
    t = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    x = np.rint(n / 2 + radius * np.cos(t)).astype(int)
    y = np.rint(n / 2 + radius * np.sin(t)).astype(int)
    radial = np.mod(t, np.pi)
    diff = np.abs(np.mod(e.normal[y, x] - radial + np.pi / 2, np.pi) - np.pi / 2)
    assert np.degrees(diff).max() < 15.0
    assert e.minor[y, x].max() < 0.5  # a smooth rim is strongly oriented


def test_structure_orientation_of_a_vertical_ridge():
    s = np.zeros((40, 40), np.float32)
    s[:, 19:22] = [0.5, 1.0, 0.5]
    normal, minor = learned_edges.structure_orientation(s)
    band = (slice(10, 30), slice(18, 23))
    assert np.allclose(np.sin(normal[band]), 0.0, atol=1e-3)  # normal along x
    assert minor[band].max() < 1e-3


def test_learned_map_is_strong_on_a_photo_boundary():
    img = cv2.resize(skimage.data.coffee(), (200, 150), interpolation=cv2.INTER_AREA)
    p = learned_edges.boundary_probability(img)
    assert p.shape == (150, 200) and np.isfinite(p).all()
    assert p.max() > 0.5 and np.median(p) < 0.2  # boundaries are sparse


def test_missing_model_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="learned edge model not found"):
        learned_edges.boundary_probability(disc_image(64), path=str(tmp_path / "none.onnx"))
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a learned edge model"):
        learned_edges.boundary_probability(disc_image(64), path=str(bad))


# --- training (optional extra) ---------------------------------------------------------------


def synthetic_batch_data(n_images: int = 2, side: int = 48):
    """Images of a disc with two annotators' segmentations (one a pixel off)."""
    data = []
    yy, xx = np.mgrid[0:side, 0:side]
    for k in range(n_images):
        r = 12 + 3 * k
        disc = ((yy - side / 2) ** 2 + (xx - side / 2) ** 2 <= r**2).astype(np.int32)
        shifted = np.roll(disc, 1, axis=1)
        grey = np.where(disc > 0, 80, 200).astype(np.uint8)
        data.append((np.stack([grey] * 3, axis=-1), np.stack([disc + 1, shifted + 1])))
    return data


def test_training_steps_lower_the_loss_and_resume_from_checkpoints(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")
    from bench import train_edges as te

    data = synthetic_batch_data()
    net = te.train(data, tmp_path, epochs=1, batch=2, crop=32, lr=1e-2)
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert len(log) == 1 and np.isfinite(log[0]["loss"]) and log[0]["cpu_s"] > 0
    assert (tmp_path / "ckpt_0000.pt").is_file()

    # a resumed run starts after the newest checkpoint, with its weights
    resumed = te.train(data, tmp_path, epochs=2, batch=2, crop=32, lr=1e-2)
    assert (tmp_path / "ckpt_0001.pt").is_file()
    assert len((tmp_path / "log.jsonl").read_text().splitlines()) == 2
    first = torch.load(tmp_path / "ckpt_0000.pt", weights_only=True)["model"]
    assert any(not torch.equal(first[k], v) for k, v in resumed.state_dict().items())
    del net

    # the fixed batch's loss falls over a few optimiser steps
    te.set_deterministic()
    torch.manual_seed(0)
    model = te.EdgeNet()
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    x, y = next(te.epoch_batches(data, 0, 0, 2, crop=32))
    losses = []
    for _ in range(8):
        opt.zero_grad()
        loss = te.total_loss(model, x, y)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]


def test_exported_onnx_runs_on_opencv_like_torch(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")
    from bench import train_edges as te

    torch.manual_seed(1)
    net = te.EdgeNet()
    with torch.no_grad():  # non-trivial batch-norm statistics, folded at export
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 2.0)
    te.export_onnx(net, tmp_path / "m.onnx")
    img = cv2.resize(skimage.data.astronaut(), (96, 72), interpolation=cv2.INTER_AREA)
    ours = learned_edges.run_network(img, path=str(tmp_path / "m.onnx"))
    pad = learned_edges.PAD
    padded = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
    with torch.no_grad():
        ref = net.eval()(torch.from_numpy(learned_edges.network_input(padded)), probability=True)
    ref = ref.numpy()[0, 0, pad : pad + 72, pad : pad + 96]
    assert ours.shape == (72, 96)
    assert np.abs(ours - ref).max() < 1e-5


def test_augmented_labels_stay_on_the_warped_boundary():
    pytest.importorskip("torch")
    from bench import train_edges as te

    data = synthetic_batch_data(1, side=96)
    rng = np.random.default_rng(3)
    for _ in range(4):
        x, y = te.augment(*data[0], rng, crop=64)
        grey = x[0] + learned_edges.MEAN[0]
        gy, gx = np.gradient(cv2.GaussianBlur(grey, (0, 0), 1.0))
        edge = np.hypot(gx, gy) > 0.05
        # every label pixel lies on (or a pixel beside) the image's own intensity step
        near = cv2.dilate(edge.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert y.max() == 1.0 and near[y > 0].all()


def test_a_learned_base_names_its_model_so_a_retrained_one_is_never_reused():
    import hashlib

    from engine.core import PrepareParams
    from engine.learned_edges import MODEL_PATH, model_digest

    digest = hashlib.sha256(MODEL_PATH.read_bytes()).hexdigest()[:16]
    assert model_digest() == digest
    learned = PrepareParams(edges="learned").canonical()
    assert f'"model":"{digest}"'.encode() in learned
    assert b'"model"' not in PrepareParams().canonical()  # built-in Base ids are unchanged


def test_the_learned_map_sets_its_crest_share_and_the_hierarchy_takes_it():
    """The network's map already peaks on its boundaries, so the frontiers rank by it alone
    (crest share 0, chosen on val); a map that names no share gets the hierarchy's default."""
    from dataclasses import replace

    from engine.hierarchy import build_hierarchy

    image = cv2.resize(skimage.data.coffee(), (128, 85), interpolation=cv2.INTER_AREA)
    oriented = learned_edges.learned_oriented_edges(image)
    assert oriented.crest == learned_edges.CREST == 0.0

    def altitudes(**kw):
        return build_hierarchy(oriented.strength, image=image, **kw).altitudes

    own = altitudes(oriented=oriented)
    assert np.array_equal(own, altitudes(oriented=oriented, crest=0.0))
    assert not np.array_equal(own, altitudes(oriented=replace(oriented, crest=None)))
