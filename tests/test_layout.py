"""Layout model: arcs, patches, rotation system, genus, validation messages, cage files."""

import numpy as np
import pytest

from layoutopt.errors import LayoutError
from layoutopt.layout.cage import load_cage, save_cage
from layoutopt.layout.layout import Layout

CUBE_V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) - 0.5
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def subdivided_cube_edges(samples: int):
    """The cube cage with ``samples`` valence-2 nodes inserted on every edge."""
    V = [tuple(v) for v in CUBE_V]
    mid: dict[tuple[int, int], list[int]] = {}
    polys = []
    for f in CUBE_F:
        poly = []
        for a, b in zip(f, f[1:] + f[:1]):
            if (b, a) in mid:
                ids = mid[(b, a)][::-1]
            else:
                ids = []
                for k in range(1, samples + 1):
                    w = k / (samples + 1)
                    V.append(tuple((1 - w) * CUBE_V[a] + w * CUBE_V[b]))
                    ids.append(len(V) - 1)
                mid[(a, b)] = ids
            poly += [a] + ids
        polys.append(poly)
    return np.array(V), polys


def test_cube_counts_and_genus():
    L = Layout(8, CUBE_F)
    assert (L.num_corners, L.num_arcs, L.num_patches, L.genus) == (8, 12, 6, 0)
    assert L.is_quad.all() and L.num_segments == 12


def test_samples_split_arcs_into_segments():
    V, polys = subdivided_cube_edges(3)
    L = Layout(len(V), polys)
    assert (L.num_corners, L.num_samples, L.num_arcs, L.num_patches) == (8, 36, 12, 6)
    assert L.num_segments == 48
    for a, segs in enumerate(L.arc_segments):
        chain = L.arcs[a]
        assert L.is_corner[chain[[0, -1]]].all() and not L.is_corner[chain[1:-1]].any()
        assert (L.segments[segs, 0] == chain[:-1]).all() and (
            L.segments[segs, 1] == chain[1:]
        ).all()
    # each arc has one patch on each side, and they differ
    sides = L.segment_sides()
    assert (sides >= 0).all() and (sides[:, 0] != sides[:, 1]).all()


def test_rotation_is_counter_clockwise_seen_from_outside():
    V, polys = subdivided_cube_edges(1)
    L = Layout(len(V), polys)
    for c, segs in L.rotation.items():
        assert len(segs) == 3
        n = V[c] / np.linalg.norm(V[c])  # outward normal of the cube corner
        dirs = []
        for s in segs:
            a, b = L.segments[s]
            other = b if a == c else a
            d = V[other] - V[c]
            dirs.append(d - (d @ n) * n)
        # consecutive directions turn positively about the outward normal
        for i in range(3):
            assert np.cross(dirs[i], dirs[(i + 1) % 3]) @ n > 0


def test_torus_grid_has_genus_one():
    n, m = 4, 3
    idx = lambda i, j: (i % n) * m + (j % m)  # noqa: E731
    polys = [
        [idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)]
        for i in range(n)
        for j in range(m)
    ]
    L = Layout(n * m, polys)
    assert L.genus == 1 and L.num_patches == 12 and L.num_arcs == 24


@pytest.mark.parametrize(
    "polys, match",
    [
        ([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4]], "one side only"),
        (
            [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]],
            "same direction",
        ),
        ([[0, 1, 3, 2]] * 2, "same direction"),
        ([[0, 1, 1, 2]], "visits a node twice"),
        ([[0, 1, 9, 2]], "outside"),
    ],
)
def test_invalid_cages_are_rejected_with_a_reason(polys, match):
    with pytest.raises(LayoutError, match=match) as info:
        Layout(8, polys)
    assert "\n" not in str(info.value)


def test_disconnected_and_cornerless_layouts_are_rejected():
    two = CUBE_F + [[v + 8 for v in f] for f in CUBE_F]
    with pytest.raises(LayoutError, match="not connected"):
        Layout(16, two)
    with pytest.raises(LayoutError, match="no corner"):
        Layout(3, [[0, 1, 2], [2, 1, 0]])


def test_cage_obj_round_trip(tmp_path):
    V, polys = subdivided_cube_edges(2)
    save_cage(tmp_path / "c.obj", V, polys)
    V2, polys2 = load_cage(tmp_path / "c.obj")
    assert np.array_equal(V, V2) and polys == polys2
    with pytest.raises(LayoutError, match="not found"):
        load_cage(tmp_path / "missing.obj")
    (tmp_path / "bad.obj").write_text("v 0 0 zero\nf 1 2 3\n")
    with pytest.raises(LayoutError, match=r"bad.obj:1: vertex coordinates are not numbers"):
        load_cage(tmp_path / "bad.obj")
