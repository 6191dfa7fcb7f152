"""Train the compact CNN boundary detector that ``engine.learned_edges`` runs (``--edges learned``).

Run: ``nice -n 19 .venv/bin/python -m bench.train_edges --out /tmp/edges_run [--epochs N]
[--export engine/models/edges.onnx]``; it resumes from the newest checkpoint in ``--out``.

The network, :class:`EdgeNet`, is HED's design (Xie & Tu 2015) cut down to fit a CPU: four
stages of plain 3×3 convolutions with batch normalisation (folded into the convolutions at
export) and ReLU, 2×2 max-pooling between stages, the last stage dilated (dilation 2) so its
receptive field (about 130 px) reaches across objects without a fifth, costlier stage; a 1×1
side output per stage, brought to full size by bilinear upsampling (ONNX ``Resize``), and a 1×1
convolution that fuses the four. About 0.33 M parameters and 15 k multiply-adds per pixel.
Why this and not PiDiNet or TEED: their pixel-difference convolutions and smish/double-fusion
blocks are custom operations that ``cv2.dnn`` would run only as rewritten equivalents, while
every operation here (Conv, Relu, MaxPool, Resize, Concat, Sigmoid) is one OpenCV's ONNX
importer runs natively, so the shipped model is exactly the trained one.

Labels use every annotator, as RCF does (Liu et al. 2017): the consensus map y is the share of
annotators marking a pixel; y ≥ :data:`POSITIVE_SHARE` is an edge, y = 0 is not, and pixels in
between (a minority's boundary) are left out of the loss. The class-balanced cross-entropy weighs
edges by the share of non-edges and non-edges by 1.1 × the share of edges; every side output and
the fused one are supervised (deep supervision).

Augmentation per sample, from a generator seeded by (seed, epoch): a scale in [0.5, 1.5]
(log-uniform), a rotation in [0°, 360°), a horizontal flip, a brightness/contrast jitter and a
random crop. The human segmentations are warped with the image (nearest neighbour) and their
boundaries are taken after warping, so labels stay one pixel wide at every scale and angle.

Deterministic: ``torch.use_deterministic_algorithms(True)``, a fixed thread count, and every
random draw from seeded generators; a run resumed from a checkpoint continues exactly as an
unbroken one. Each epoch writes ``ckpt_EEEE.pt`` and appends a line to ``log.jsonl`` in the
output folder (loss, wall and CPU seconds).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import scipy.io
import torch
import torch.nn.functional as F
from torch import nn

from engine.learned_edges import MEAN, STRIDE

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "bsds500-trainval"
POSITIVE_SHARE = 0.3  # share of annotators that makes a pixel an edge label
NEGATIVE_BALANCE = 1.1  # RCF's λ: extra weight of the non-edge class
CROP = 256  # training crop side (px), a multiple of EdgeNet.STRIDE


def _conv(cin: int, cout: int, dilation: int = 1) -> list[nn.Module]:
    return [
        nn.Conv2d(cin, cout, 3, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    ]


class EdgeNet(nn.Module):
    """(N, 3, H, W) float RGB in [0, 1] minus :data:`MEAN` → (N, 1, H, W) fused logits and the
    four side logits (training) or the fused probability (``probability=True``).

    H and W must be multiples of :attr:`STRIDE` (the engine pads)."""

    STRIDE = STRIDE
    WIDTHS = (16, 32, 64, 96)

    def __init__(self, widths: tuple[int, int, int, int] = WIDTHS) -> None:
        super().__init__()
        self.widths = tuple(int(w) for w in widths)
        w1, w2, w3, w4 = self.widths
        self.stages = nn.ModuleList(
            [
                nn.Sequential(*_conv(3, w1), *_conv(w1, w1)),
                nn.Sequential(nn.MaxPool2d(2), *_conv(w1, w2), *_conv(w2, w2)),
                nn.Sequential(nn.MaxPool2d(2), *_conv(w2, w3), *_conv(w3, w3), *_conv(w3, w3)),
                nn.Sequential(
                    nn.MaxPool2d(2),
                    *_conv(w3, w4, 2),
                    *_conv(w4, w4, 2),
                    *_conv(w4, w4, 2),
                ),
            ]
        )
        self.sides = nn.ModuleList([nn.Conv2d(w, 1, 1) for w in self.widths])
        self.fuse = nn.Conv2d(len(self.widths), 1, 1)
        nn.init.constant_(self.fuse.weight, 1.0 / len(self.widths))
        nn.init.constant_(self.fuse.bias, 0.0)

    def forward(self, x: torch.Tensor, probability: bool = False):
        sides = []
        for k, (stage, side) in enumerate(zip(self.stages, self.sides, strict=True)):
            x = stage(x)
            s = side(x)
            if k:
                s = F.interpolate(s, scale_factor=2**k, mode="bilinear", align_corners=False)
            sides.append(s)
        fused = self.fuse(torch.cat(sides, dim=1))
        if probability:
            return torch.sigmoid(fused)
        return fused, sides


class ProbabilityNet(nn.Module):
    """The exported graph: the fused probability only."""

    def __init__(self, net: EdgeNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x, probability=True)


# --- data ------------------------------------------------------------------------------------


def load_split(root: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """(RGB uint8 (H, W, 3), int32 (K, H, W) segmentations of the K annotators) per image."""
    out = []
    for path in sorted((root / "images").glob("*.jpg")):
        rgb = cv2.cvtColor(cv2.imread(str(path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        mat = scipy.io.loadmat(str(root / "groundTruth" / f"{path.stem}.mat"))["groundTruth"]
        segs = [mat[0, k]["Segmentation"][0, 0].astype(np.int32) for k in range(mat.shape[1])]
        out.append((rgb, np.stack(segs)))
    return out


def boundaries(segmentation: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """(H, W) labels → bool (H, W): the label changes to the right or below neighbour (pixels
    next to ``valid`` = False, outside the warped image, are not boundaries)."""
    b = np.zeros(segmentation.shape, bool)
    b[:, :-1] |= segmentation[:, :-1] != segmentation[:, 1:]
    b[:-1, :] |= segmentation[:-1, :] != segmentation[1:, :]
    if valid is not None:
        b &= valid
    return b


def consensus(segmentations: np.ndarray) -> np.ndarray:
    """(K, H, W) labels → float32 (H, W) share of annotators marking each pixel a boundary."""
    return np.mean([boundaries(s) for s in segmentations], axis=0).astype(np.float32)


def augment(
    image: np.ndarray, segmentations: np.ndarray, rng: np.random.Generator, crop: int = CROP
) -> tuple[np.ndarray, np.ndarray]:
    """One augmented crop: float32 (3, crop, crop) network input and (crop, crop) consensus."""
    h, w = image.shape[:2]
    scale = float(np.exp(rng.uniform(np.log(0.5), np.log(1.5))))
    angle = float(rng.uniform(0.0, 360.0))
    flip = bool(rng.integers(2))
    # Canvas: the scaled image's rotated bounding box, at least a crop wide; the borders
    # reflect the image (and its segmentations alike, so the labels stay true there).
    m = cv2.getRotationMatrix2D((w / 2.0, h / 2.0), angle, scale)
    cos, sin = abs(m[0, 0]), abs(m[0, 1])
    ow = max(crop, int(h * sin + w * cos))
    oh = max(crop, int(h * cos + w * sin))
    m[0, 2] += ow / 2.0 - w / 2.0
    m[1, 2] += oh / 2.0 - h / 2.0
    img = cv2.warpAffine(image, m, (ow, oh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    nearest = {"flags": cv2.INTER_NEAREST, "borderMode": cv2.BORDER_REFLECT}
    segs = [cv2.warpAffine(s.astype(np.float32), m, (ow, oh), **nearest) for s in segmentations]
    y = np.mean([boundaries(s) for s in segs], axis=0).astype(np.float32)
    y0 = int(rng.integers(0, max(1, oh - crop + 1)))
    x0 = int(rng.integers(0, max(1, ow - crop + 1)))
    img = img[y0 : y0 + crop, x0 : x0 + crop]
    y = y[y0 : y0 + crop, x0 : x0 + crop]
    if flip:
        img, y = img[:, ::-1], y[:, ::-1]
    x = img.astype(np.float32) / 255.0
    contrast = float(rng.uniform(0.8, 1.2))
    brightness = float(rng.uniform(-0.08, 0.08))
    x = np.clip((x - 0.5) * contrast + 0.5 + brightness, 0.0, 1.0) - np.float32(MEAN)
    return np.ascontiguousarray(x.transpose(2, 0, 1), np.float32), np.ascontiguousarray(y)


# --- loss and training -----------------------------------------------------------------------


def balanced_bce(logits: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """RCF's class-balanced cross-entropy of (N, 1, H, W) logits against consensus y, summed
    over pixels and averaged over the batch."""
    pos = (y >= POSITIVE_SHARE).float()
    neg = (y == 0).float()
    n_pos = pos.sum(dim=(1, 2, 3), keepdim=True)
    n_neg = neg.sum(dim=(1, 2, 3), keepdim=True)
    total = n_pos + n_neg
    weight = pos * (n_neg / total) + neg * (NEGATIVE_BALANCE * n_pos / total)
    loss = F.binary_cross_entropy_with_logits(logits, pos, weight=weight, reduction="sum")
    return loss / logits.shape[0]


def total_loss(net: EdgeNet, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    fused, sides = net(x)
    return sum(balanced_bce(s, y) for s in sides) + balanced_bce(fused, y)


def set_deterministic(threads: int = 2) -> None:
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    torch.backends.mkldnn.deterministic = True


def epoch_batches(data, seed: int, epoch: int, batch: int, crop: int = CROP, crops: int = 1):
    """The epoch's batches: every training image ``crops`` times, in a seeded order, each
    time augmented afresh."""
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(np.tile(np.arange(len(data)), crops))
    for start in range(0, len(order) - batch + 1, batch):
        pairs = [augment(*data[i], rng, crop) for i in order[start : start + batch]]
        xs, ys = zip(*pairs, strict=True)
        yield torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys)[:, None])


def learning_rate(base: float, epoch: int, epochs: int) -> float:
    """Cosine decay from ``base`` to 5 % of it over the run."""
    return base * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * epoch / max(1, epochs))))


def latest_checkpoint(out: Path) -> Path | None:
    found = sorted(out.glob("ckpt_*.pt"))
    return found[-1] if found else None


def train(
    data,
    out: Path,
    epochs: int,
    seed: int = 0,
    batch: int = 8,
    lr: float = 2e-3,
    crop: int = CROP,
    max_steps: int | None = None,
    crops: int = 1,
    widths: tuple[int, int, int, int] = EdgeNet.WIDTHS,
    threads: int = 2,
) -> EdgeNet:
    """Train (or resume) for ``epochs`` epochs, one checkpoint per epoch in ``out``.

    ``crops`` augmented crops of every image make an epoch; ``widths`` are the four stages'
    channel counts; ``threads`` is torch's thread count (the losses are reproducible for a
    given count). A resumed run takes its widths from the checkpoint."""
    set_deterministic(threads)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    ckpt = latest_checkpoint(out)
    if ckpt is not None:
        widths = tuple(torch.load(ckpt, weights_only=True).get("widths", EdgeNet.WIDTHS))
    net = EdgeNet(widths)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    start = 0
    if ckpt is not None:
        state = torch.load(ckpt, weights_only=True)
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start = int(state["epoch"]) + 1
    steps = 0
    for epoch in range(start, epochs):
        for group in opt.param_groups:
            group["lr"] = learning_rate(lr, epoch, epochs)
        net.train()
        wall, cpu = time.perf_counter(), time.process_time()
        losses = []
        for x, y in epoch_batches(data, seed, epoch, batch, crop, crops):
            opt.zero_grad(set_to_none=True)
            loss = total_loss(net, x, y)
            loss.backward()
            opt.step()
            losses.append(loss.item())
            steps += 1
            if max_steps is not None and steps >= max_steps:
                return net
        record = {
            "epoch": epoch,
            "loss": float(np.mean(losses)),
            "lr": opt.param_groups[0]["lr"],
            "wall_s": round(time.perf_counter() - wall, 2),
            "cpu_s": round(time.process_time() - cpu, 2),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "crops": crops,
            "threads": threads,
        }
        torch.save(
            {
                "model": net.state_dict(),
                "optimizer": opt.state_dict(),
                "epoch": epoch,
                "widths": list(net.widths),
            },
            out / f"ckpt_{epoch:04d}.pt",
        )
        with open(out / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")
        print(json.dumps(record), flush=True)
    return net


def export_onnx(net: EdgeNet, path: Path) -> None:
    """Write the fused-probability graph as ONNX (opset 13, dynamic height and width)."""
    net.eval()
    dummy = torch.zeros(1, 3, 64, 96)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        ProbabilityNet(net).eval(),
        (dummy,),
        str(path),
        input_names=["image"],
        output_names=["boundary"],
        dynamic_axes={"image": {2: "height", 3: "width"}, "boundary": {2: "height", 3: "width"}},
        opset_version=13,
        do_constant_folding=True,
        dynamo=False,
    )


def load_checkpoint(path: Path) -> EdgeNet:
    state = torch.load(path, weights_only=True)
    net = EdgeNet(tuple(state.get("widths", EdgeNet.WIDTHS)))
    net.load_state_dict(state["model"])
    return net.eval()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--out", type=Path, default=Path("/tmp/edges_run"))
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--crops", type=int, default=1, help="augmented crops per image per epoch")
    ap.add_argument(
        "--widths",
        type=lambda s: tuple(int(v) for v in s.split(",")),
        default=EdgeNet.WIDTHS,
        help="channels of the four stages, e.g. 16,32,64,96 (a resumed run keeps its own)",
    )
    ap.add_argument(
        "--threads", type=int, default=2, help="torch threads (losses repeat per count)"
    )
    ap.add_argument("--export", type=Path, help="write this checkpoint's model as ONNX here")
    ap.add_argument("--checkpoint", type=Path, help="export this checkpoint (default: newest)")
    args = ap.parse_args(argv)
    if args.export is not None:
        ckpt = args.checkpoint or latest_checkpoint(args.out)
        if ckpt is None:
            print(f"no checkpoint in {args.out}", file=sys.stderr)
            return 2
        export_onnx(load_checkpoint(ckpt), args.export)
        print(f"exported {ckpt} -> {args.export}")
        return 0
    data = load_split(args.data / "train")
    if len(args.widths) != 4 or min(args.widths) < 1:
        ap.error(f"--widths {args.widths}: four positive channel counts are needed")
    if args.crops < 1 or args.threads < 1:
        ap.error("--crops and --threads must be at least 1")
    train(
        data,
        args.out,
        args.epochs,
        args.seed,
        args.batch,
        args.lr,
        crops=args.crops,
        widths=args.widths,
        threads=args.threads,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
