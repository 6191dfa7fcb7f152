"""The colour co-occurrence cue: PMI of nearby colour clusters (engine/cooccurrence.py) and
its oriented form in the edge map (engine/edges.py)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import skimage.data

from engine import cooccurrence, edges


def texture_beside_flat(h: int = 96, w: int = 160) -> tuple[np.ndarray, np.ndarray]:
    """Cluster image: a checkerboard of 6-px squares of clusters 0 and 1 on the left 96
    columns, flat cluster 2 on the right; and the same as an RGB picture (0 red, 1 green,
    2 grey)."""
    yy, xx = np.mgrid[0:h, 0:w]
    labels = np.where(((yy // 6) + (xx // 6)) % 2 == 0, 0, 1).astype(np.int32)
    labels[:, 96:] = 2
    colours = np.array([[200, 40, 40], [40, 170, 60], [120, 120, 120]], np.uint8)
    return labels, colours[labels]


def test_pair_probabilities_are_a_symmetric_distribution_of_what_meets():
    labels, _ = texture_beside_flat()
    joint = cooccurrence.pair_probabilities(labels, 3, pair_sigma=8.0)
    assert joint.shape == (3, 3) and joint.dtype == np.float64
    assert np.array_equal(joint, joint.T)
    assert joint.sum() == pytest.approx(1.0, abs=1e-12)
    assert (joint >= 0).all()
    # the marginals are the clusters' shares of the picture: 0.3 / 0.3 / 0.4
    assert joint.sum(axis=1) == pytest.approx([0.3, 0.3, 0.4], abs=0.02)
    # the checkerboard's two colours meet all the time; red and grey only along one line
    assert joint[0, 1] > 10 * joint[0, 2]


def test_pmi_calls_colours_that_meet_everywhere_close_and_the_others_far():
    labels, _ = texture_beside_flat()
    m32 = cooccurrence.pmi_matrix(labels, 3, pair_sigma=8.0)
    assert m32.dtype == np.float32
    m = m32.astype(np.float64)
    assert np.allclose(m, m.T)
    # centred: it only acts on histogram differences, which sum to zero
    assert np.abs(m.sum(axis=0)).max() < 1e-5 and np.abs(m.sum(axis=1)).max() < 1e-5

    def distance(a: int, b: int) -> float:  # (e_a − e_b)ᵀ M (e_a − e_b)
        return m[a, a] + m[b, b] - 2 * m[a, b]

    assert distance(0, 1) < 0.01 * distance(0, 2)
    assert distance(0, 1) < 0.01 * distance(1, 2)
    assert distance(0, 2) > 1.0  # nats


def test_an_absent_cluster_gets_finite_values():
    labels = np.zeros((40, 40), np.int32)
    labels[:, 20:] = 1
    m = cooccurrence.pmi_matrix(labels, 4, pair_sigma=4.0)  # clusters 2, 3 never occur
    assert np.isfinite(m).all()


def test_the_cue_fires_on_the_texture_edge_and_not_inside_the_texture():
    _, image = texture_beside_flat()
    params = edges.PbParams()
    forms = edges.cue_scale_tensors(image, params)
    co = edges.max_over_orientation(*edges.average_scales(forms["colour co-occurrence"]))[0]
    lightness = edges.max_over_orientation(*edges.average_scales(forms["L"]))[0]
    rows = slice(20, 76)
    edge = co[rows, 94:98].max(axis=1).mean()
    inside = co[rows, 30:66].mean()
    assert edge > 0.5 and edge > 1000 * inside
    # the χ² lightness cue, which knows nothing of what meets, sees the checkerboard itself
    l_edge = lightness[rows, 94:98].max(axis=1).mean()
    assert lightness[rows, 30:66].mean() > 0.5 * l_edge


def test_the_cue_is_part_of_the_builtin_map_and_can_be_switched_off():
    image = skimage.data.coffee()[::4, ::4]
    with_cue = edges.builtin_strength(image)
    without = edges.builtin_strength(image, edges.PbParams(weight_pmi=0.0))
    assert with_cue.shape == without.shape == image.shape[:2]
    assert not np.array_equal(with_cue, without)
    assert 0.0 <= float(with_cue.min()) and float(with_cue.max()) <= 1.0


def test_the_pmi_matrix_is_the_same_in_a_fresh_process():
    image = skimage.data.astronaut()[::4, ::4]
    labels = edges.cluster_pixels(edges.cie_lab(image), 32)
    here = cooccurrence.pmi_matrix(labels, 32, 16.0)
    code = (
        "import numpy as np, skimage.data, sys\n"
        "from engine import cooccurrence, edges\n"
        "im = skimage.data.astronaut()[::4, ::4]\n"
        "lab = edges.cluster_pixels(edges.cie_lab(im), 32)\n"
        "sys.stdout.write(cooccurrence.pmi_matrix(lab, 32, 16.0).tobytes().hex())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert bytes.fromhex(out.stdout) == here.tobytes()
