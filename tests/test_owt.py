"""The oriented watershed: the detector's response across a line, the lines' directions, and
the frame strips it demotes."""

from __future__ import annotations

import higra as hg
import numpy as np
import pytest

from engine import edges
from engine.errors import InputError
from engine.hierarchy import build_hierarchy
from engine.owt import (
    crack_normals,
    frame_parallel_edges,
    frame_width,
    oriented_frontier,
)
from tests.edges_support import shapes_image, small_astronaut
from tests.hierarchy_support import assert_shapes_recovered, check_fields, cut_with, regions_at


def test_oriented_strength_is_the_form_at_that_angle():
    img = small_astronaut(96)  # below the analysis size: the form is at the image's size
    params = edges.DEFAULT_PB
    a, b, c = (x.astype(np.float64) for x in edges.pb_tensor(img, params))
    oriented = edges.oriented_edges(img)
    rng = np.random.default_rng(1)
    index = rng.integers(0, a.size, 500)
    angle = rng.uniform(0.0, np.pi, 500)
    cs, sn = np.cos(angle), np.sin(angle)
    i = np.unravel_index(index, a.shape)
    form = a[i] * cs * cs + 2.0 * b[i] * cs * sn + c[i] * sn * sn
    expected = np.clip(form, 0.0, 1.0) ** params.gamma
    got = edges.oriented_strength(oriented, angle, index)
    np.testing.assert_allclose(got, expected, atol=2e-3)
    # across the detector's own normal it is the map itself, and never more than it
    own = edges.oriented_strength(oriented, oriented.normal.reshape(-1)[index], index)
    np.testing.assert_allclose(own, oriented.strength.reshape(-1)[index], rtol=1e-4, atol=1e-6)
    assert np.all(got <= oriented.strength.reshape(-1)[index] + 1e-6)


def test_crack_normals_are_perpendicular_to_the_lines():
    n = 80
    yy, xx = np.mgrid[0:n, 0:n]
    labels = ((yy - 40) ** 2 + (xx - 40) ** 2 <= 25**2).astype(np.int32)
    labels[:, 70:] = 2  # and a straight vertical line at x = 69.5
    u, v = hg.get_4_adjacency_graph(labels.shape).edge_list()
    flat = labels.reshape(-1)
    on = flat[u] != flat[v]
    angle = crack_normals(labels.shape, u[on], v[on])
    ys = (u[on] // n + v[on] // n) / 2.0
    xs = (u[on] % n + v[on] % n) / 2.0
    straight = (xs > 65) & (ys > 8) & (ys < n - 8)
    off_axis = np.minimum(angle[straight], np.pi - angle[straight])
    assert straight.sum() > 50 and off_axis.max() < np.deg2rad(2)
    circle = (np.hypot(ys - 40, xs - 40) < 30) & (xs < 62)
    radial = np.mod(np.arctan2(ys[circle] - 40, xs[circle] - 40), np.pi)
    diff = np.abs(angle[circle] - radial)
    diff = np.minimum(diff, np.pi - diff)
    assert np.median(diff) < np.deg2rad(6) and np.percentile(diff, 95) < np.deg2rad(20)


def test_frame_band_marks_only_cracks_parallel_to_the_nearest_side():
    shape = (40, 60)
    mask = frame_parallel_edges(shape, 3)
    u, v = hg.get_4_adjacency_graph(shape).edge_list()
    ru, cu, rv, cv = u // 60, u % 60, v // 60, v % 60
    vertical_crack = ru == rv  # left-right neighbours: the crack between them is vertical
    near_side = np.minimum(cu, 59 - cv) < 3
    near_top = np.minimum(ru, 39 - rv) < 3
    expected = np.where(vertical_crack, near_side, near_top)
    assert np.array_equal(mask, expected)
    assert not frame_parallel_edges(shape, 0).any()
    assert frame_width((321, 481)) == 4 and frame_width((683, 1024)) == 8


def frame_strip_image(n: int = 480) -> tuple[np.ndarray, np.ndarray]:
    """A disc on grey with a dark 3-px strip along the left side (a scanner's border line);
    at this size the frame band is 4 px."""
    truth = np.zeros((n, n), np.int32)
    yy, xx = np.mgrid[0:n, 0:n]
    truth[(yy - n // 2) ** 2 + (xx - n // 2) ** 2 <= (n // 5) ** 2] = 1
    truth[:, :3] = 2
    grey = np.array([150, 70, 20], np.float64)[truth]
    img = np.clip(grey[..., None] + np.random.default_rng(0).normal(0, 2, (n, n, 3)), 0, 255)
    return img.astype(np.uint8), truth


def test_a_strip_along_the_frame_joins_its_neighbour_first():
    img, truth = frame_strip_image()
    oriented = edges.oriented_edges(img)
    plain = build_hierarchy(oriented.strength, normal=oriented.normal)
    owt = build_hierarchy(oriented.strength, oriented=oriented)
    check_fields(owt, truth.shape)
    strip = truth == 2

    def strip_boundary(h):  # the strength of the strip's boundary with the background
        lab = h.labels
        a, b = lab[:, 2], lab[:, 4]
        pairs = {(min(x, y), max(x, y)) for x, y in zip(a.tolist(), b.tolist(), strict=True)}
        keys = dict(
            zip(
                zip(h.pair_a.tolist(), h.pair_b.tolist(), strict=True),
                h.pair_strength.tolist(),
                strict=True,
            )
        )
        return max((keys.get(p, 0.0) for p in pairs if p[0] != p[1]), default=0.0)

    disc_level = float(np.median(owt.pair_strength[owt.pair_strength > 0.3]))
    assert strip_boundary(plain) > 0.3  # without the frame band the strip stands out
    assert strip_boundary(owt) < 0.5 * strip_boundary(plain)
    # the disc's boundary is untouched: at the level with two regions, the disc is one
    found = cut_with(owt, 2)
    assert found is not None and disc_level > 0
    disc = truth == 1
    r = found == np.bincount(found[disc]).argmax()
    assert (disc & r).sum() / (disc | r).sum() > 0.97
    assert np.bincount(found[strip]).argmax() == np.bincount(found[truth == 0]).argmax()


def test_known_shapes_are_recovered_with_the_oriented_watershed():
    img, truth = shapes_image()
    oriented = edges.oriented_edges(img)
    h = build_hierarchy(oriented.strength, oriented=oriented)
    check_fields(h, truth.shape)
    assert_shapes_recovered(h, truth)
    # regions are nested and one at the top, as without it
    counts = [regions_at(h, lam)[0] for lam in np.linspace(0.0, 1.0, 21)]
    assert all(x >= y for x, y in zip(counts, counts[1:], strict=False)) and counts[-1] == 1


def test_oriented_frontier_is_the_blend_on_lines_and_zero_on_the_frame():
    img, truth = shapes_image(64)
    oriented = edges.oriented_edges(img)
    crest = np.full(2 * 64 * 63, 0.4)
    graph = hg.get_4_adjacency_graph(truth.shape)
    w = oriented_frontier(truth, oriented, crest, 0.65)
    u, v = graph.edge_list()
    flat = truth.reshape(-1)
    on = flat[u] != flat[v]
    frame = frame_parallel_edges(truth.shape, frame_width(truth.shape))
    assert frame.any() and np.all(w[frame] == 0.0)
    assert np.allclose(w[~on & ~frame], 0.65 * 0.4)
    assert np.all(w[on & ~frame] > 0.65 * 0.4)  # plus the response across each line


def test_oriented_edges_of_another_shape_are_refused():
    img, _ = shapes_image(64)
    oriented = edges.oriented_edges(img)
    other = edges.oriented_edges(img[:, :60])
    with pytest.raises(InputError, match="strength shape"):
        build_hierarchy(oriented.strength, oriented=other)
    bad_minor = edges.OrientedEdges(oriented.strength, oriented.normal, other.minor, 0.5)
    with pytest.raises(InputError, match="minor shape"):
        build_hierarchy(oriented.strength, oriented=bad_minor)
