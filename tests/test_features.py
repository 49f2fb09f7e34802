"""Feature curves (layoutopt.surface.features) and the measures of how quads keep them
(layoutopt.quads.features), on generated CAD-like shapes whose creases are known exactly."""

import numpy as np
import pytest
from quad_cases import cube_quads

from layoutopt.quads.features import (
    crease_samples,
    distance_to_segments,
    feature_summary,
    quad_folds,
    straddling_quads,
)
from layoutopt.quads.quality import quad_triangles
from layoutopt.surface import shapes
from layoutopt.surface.features import (
    FEATURE_ANGLE,
    FeatureError,
    chain_features,
    detect_features,
    dihedral_angles,
    read_feature_edges,
    significant_creases,
)
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.remesh import isotropic_remesh


def voxel_quads(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of a union of unit cubes as quads, counter-clockwise from outside.

    ``cells`` is a boolean 3-d array; cube ``(i, j, k)`` is ``[i, i+1] x [j, j+1] x [k, k+1]``.
    Faces between two filled cubes are left out, so coplanar neighbours share flat edges and the
    creases are exactly the edges of the solid.
    """
    filled = np.pad(cells, 1)
    quads = []
    for axis in range(3):
        b, c = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1, -1):
            shifted = np.roll(filled, -sign, axis=axis)
            for cell in np.argwhere(filled & ~shifted):
                base = cell - 1
                base[axis] += sign > 0
                corners = []
                # e_b x e_c = e_axis: (b, c) order is outward on the + side, (c, b) on the - side.
                for u, v in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    p = base.copy()
                    p[b] += u if sign > 0 else v
                    p[c] += v if sign > 0 else u
                    corners.append(tuple(p))
                quads.append(corners)
    P, inv = np.unique(np.array(quads).reshape(-1, 3), axis=0, return_inverse=True)
    return P.astype(np.float64), inv.reshape(-1, 4)


def triangulated(V, Q) -> TriMesh:
    """Quads split into four triangles at their centroids (the centroids lie flat)."""
    return TriMesh(*quad_triangles(V, Q))


def closed_cylinder(segments: int = 24, rings: int = 4, radius: float = 1.0, height: float = 2.0):
    """The cylinder of :func:`shapes.cylinder` closed by two flat fans: two sharp rims."""
    V, F = shapes.cylinder(segments, rings, radius, height)
    n = len(V)
    # Vertex (s, r) has id s * (rings + 1) + r: r = 0 is the bottom rim, r = rings the top.
    bottom = np.arange(segments) * (rings + 1)
    top = bottom + rings
    nxt = np.roll(np.arange(segments), -1)
    caps = [
        np.stack([np.full(segments, n), bottom[nxt], bottom], axis=1),
        np.stack([np.full(segments, n + 1), top, top[nxt]], axis=1),
    ]
    V = np.vstack([V, [[0, 0, 0], [0, 0, height]]])
    F = np.vstack([F, *caps])
    mesh = TriMesh(V, F)
    if mesh.face_normals[-1, 2] < 0:  # the side's orientation decides the caps'
        mesh = TriMesh(V, F[:, ::-1])
    return mesh, bottom, top


def edge_set(E) -> set:
    return {tuple(sorted(e)) for e in np.asarray(E).tolist()}


# ----------------------------------------------------------------------------- detection


def test_box_creases_are_its_twelve_edges():
    n = 3
    V, Q = cube_quads(n)
    curves = detect_features(triangulated(V, Q))
    mesh = triangulated(V, Q)
    # Cube-edge points have two coordinates in {0, n}; the other vertices (on a face, and the
    # quads' centroids) have at most one, so these are exactly the edges along the cube's edges.
    along = (np.isin(mesh.V[mesh.E], [0.0, n]).sum(axis=2) >= 2).all(axis=1)
    expected = edge_set(mesh.E[along])
    assert edge_set(curves.edges) == expected and len(expected) == 12 * n
    assert curves.length == pytest.approx(12.0 * n, abs=1e-12)
    assert len(curves.corners) == 8
    assert set(map(tuple, V[curves.corners].tolist())) == {
        (x, y, z) for x in (0, n) for y in (0, n) for z in (0, n)
    }


def test_box_chains_run_corner_to_corner_along_each_edge():
    n = 3
    V, Q = cube_quads(n)
    curves = detect_features(triangulated(V, Q))
    assert len(curves.chains) == 12 and not curves.closed.any()
    ends = set()
    for chain in curves.chains:
        assert len(chain) == n + 1
        X = V[chain]
        # Straight, unit steps, from corner to corner of the cube.
        steps = np.diff(X, axis=0)
        assert np.allclose(np.linalg.norm(steps, axis=1), 1.0, atol=1e-12)
        assert np.allclose(steps, steps[0], atol=1e-12)
        assert {chain[0], chain[-1]} <= set(curves.corners.tolist())
        ends.add(frozenset((chain[0], chain[-1])))
    assert len(ends) == 12


def test_cylinder_rims_are_two_closed_loops():
    segments, radius = 24, 1.0
    mesh, bottom, top = closed_cylinder(segments, radius=radius)
    curves = detect_features(mesh)
    rim = lambda ids: edge_set(np.stack([ids, np.roll(ids, -1)], axis=1))  # noqa: E731
    assert edge_set(curves.edges) == rim(bottom) | rim(top)
    chord = 2.0 * radius * np.sin(np.pi / segments)
    assert curves.length == pytest.approx(2 * segments * chord, abs=1e-12)
    assert len(curves.corners) == 0
    assert len(curves.chains) == 2 and curves.closed.all()
    for chain in curves.chains:
        assert chain[0] == chain[-1] and len(chain) == segments + 1
        assert set(chain.tolist()) in (set(bottom.tolist()), set(top.tolist()))
    # The side's dihedral angles are 360 / segments = 15 degrees: below the default threshold.
    assert np.sort(dihedral_angles(mesh))[-2 * segments - 1] == pytest.approx(15.0, abs=1e-9)


def test_l_prism_creases_corners_and_chains():
    cells = np.zeros((2, 2, 1), bool)
    cells[0, 0] = cells[1, 0] = cells[0, 1] = True  # the L: [0,2]x[0,1] and [0,1]x[1,2]
    V, Q = voxel_quads(np.repeat(np.repeat(np.repeat(cells, 2, 0), 2, 1), 2, 2) | False)
    V = V / 2.0  # cells of 1/2: the L of side 2 and height 1
    curves = detect_features(triangulated(V, Q))
    # The L outline has 6 vertices, perimeter 8, at z = 0 and z = 1, and 6 vertical edges.
    assert curves.length == pytest.approx(8 + 8 + 6, abs=1e-12)
    assert len(curves.corners) == 12
    outline = {(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)}
    assert {tuple(p[:2]) for p in V[curves.corners].tolist()} == outline
    assert {p[2] for p in V[curves.corners].tolist()} == {0.0, 1.0}
    lengths = sorted(
        float(np.linalg.norm(np.diff(V[c], axis=0), axis=1).sum()) for c in curves.chains
    )
    assert lengths == pytest.approx([1.0] * 6 + [1.0] * 8 + [2.0] * 4, abs=1e-12)
    assert not curves.closed.any()


def test_smooth_sphere_has_no_crease():
    curves = detect_features(TriMesh(*shapes.icosphere(3)))
    assert curves.num_edges == 0 and curves.length == 0.0 and len(curves.chains) == 0


def test_cad_shapes_keep_every_crease_through_the_fold_filter():
    cells = np.zeros((2, 2, 1), bool)
    cells[0, 0] = cells[1, 0] = cells[0, 1] = True
    V, Q = voxel_quads(np.repeat(np.repeat(np.repeat(cells, 2, 0), 2, 1), 2, 2))
    shapes_ = [triangulated(*cube_quads(2)), closed_cylinder()[0], triangulated(V / 2.0, Q)]
    for mesh in shapes_:
        # the reference: every edge above the threshold, no filter, chained by chain_features
        ref = chain_features(mesh, mesh.E[dihedral_angles(mesh) > FEATURE_ANGLE])
        got = detect_features(mesh)
        assert ref.num_edges > 0 and edge_set(got.edges) == edge_set(ref.edges)
        assert np.array_equal(got.corners, ref.corners) and len(got.chains) == len(ref.chains)


def test_bumpy_sphere_has_no_crease_left():
    mesh = TriMesh(*shapes.noisy(*shapes.icosphere(3), 0.3, seed=0))
    # the noise does fold the sphere above the threshold: the filter has something to drop
    assert (dihedral_angles(mesh) > FEATURE_ANGLE).sum() > 100
    assert detect_features(mesh).num_edges == 0
    raw = detect_features(mesh, min_length=0.0, min_mean_angle=0.0, max_corner_fraction=1.0)
    assert edge_set(raw.edges) == edge_set(mesh.E[dihedral_angles(mesh) > FEATURE_ANGLE])
    # each rule drops pieces on its own: the noise's folds are short and blunt
    assert detect_features(mesh, min_mean_angle=0.0).num_edges < raw.num_edges
    assert detect_features(mesh, min_length=0.0).num_edges < raw.num_edges


@pytest.mark.parametrize("noise", [1.5, 2.5])
def test_heavy_noise_is_no_feature(noise):
    mesh = TriMesh(*shapes.noisy(*shapes.icosphere(3), noise, seed=1))
    # one long network, sharp on average: only the corner rule tells it from a CAD part's edges
    kept = detect_features(mesh, max_corner_fraction=1.0)
    assert kept.num_edges > 1000 and len(kept.corners) > 0.4 * len(np.unique(kept.edges))
    assert detect_features(mesh).num_edges == 0


def test_a_coarse_box_whose_crease_vertices_are_all_corners_keeps_its_edges():
    # one quad a side (a raw CAD export): every crease vertex is a corner, as in noise, but the
    # faces beside the creases are flat
    V, Q = cube_quads(1)
    curves = detect_features(triangulated(V, Q))
    assert curves.num_edges == 12 and len(curves.corners) == 8 and len(curves.chains) == 12


def test_a_blunt_fold_on_a_box_face_goes_with_its_corners():
    V, Q = cube_quads(3)
    box = triangulated(V, Q)
    W = box.V.copy()
    tip = np.flatnonzero((W == [1.5, 1.5, 3.0]).all(axis=1))  # the top face's middle centroid
    W[tip, 2] += 0.3  # a tent: its four spokes fold by 42.7 degrees, a piece 3.07 long
    mesh = TriMesh(W, box.F)
    raw = detect_features(mesh, min_length=0.0, min_mean_angle=0.0, max_corner_fraction=1.0)
    assert raw.num_edges == 40 and len(raw.corners) == 13  # the tip and the spokes' ends
    got, ref = detect_features(mesh), detect_features(box)
    assert edge_set(got.edges) == edge_set(ref.edges) and np.array_equal(got.corners, ref.corners)
    assert len(got.corners) == 8 and len(got.chains) == 12


def test_piece_length_and_mean_angle_thresholds():
    V, Q = cube_quads(3)
    mesh = triangulated(V, Q)
    diagonal = np.sqrt(3.0) * 3
    # a box edge is 3 / diagonal = 0.577 diagonals; the twelve form one piece of 6.9
    assert detect_features(mesh, min_length=6.9).num_edges == 36
    assert detect_features(mesh, min_length=36.0 / diagonal + 1e-9).num_edges == 0
    assert detect_features(mesh, min_mean_angle=90.0 + 1e-6).num_edges == 0
    # one box edge alone is a piece of three crease edges, 3 long: kept at a minimum of exactly
    # its length, dropped just above
    edge = np.flatnonzero(dihedral_angles(mesh) > FEATURE_ANGLE)
    X = mesh.V[mesh.E[edge]]
    along_x = edge[(X[:, :, 1] == 0).all(axis=1) & (X[:, :, 2] == 0).all(axis=1)]
    assert len(along_x) == 3
    keep = significant_creases(mesh, along_x, np.full(3, 90.0), min_length=3.0 / diagonal)
    assert keep.all()
    keep = significant_creases(mesh, along_x, np.full(3, 90.0), min_length=3.0 / diagonal + 1e-9)
    assert not keep.any()
    assert significant_creases(mesh, along_x[:0], np.zeros(0)).shape == (0,)


def test_turn_angle_splits_a_chain():
    V, Q = cube_quads(2)
    mesh = triangulated(V, Q)
    # The bottom square's rim: a closed crease loop of 8 edges with a 90 degree turn at each of
    # its 4 corners (valence 2 in this edge subset).
    X = mesh.V[mesh.E]
    E = mesh.E[(X[:, :, 2] == 0).all(axis=1) & (np.isin(X, [0, 2]).sum(axis=2) >= 2).all(axis=1)]
    assert len(E) == 8
    split = chain_features(mesh, E)
    assert len(split.chains) == 4 and len(split.corners) == 4
    loop = chain_features(mesh, E, turn_angle=95.0)
    assert len(loop.chains) == 1 and loop.closed.all() and len(loop.chains[0]) == 9


def test_remeshing_keeps_the_crease_length():
    V0, F0 = quad_triangles(*cube_quads(3))
    before = detect_features(TriMesh(V0, F0))
    V1, F1 = isotropic_remesh(V0, F0, target_length=0.3)
    after = detect_features(TriMesh(V1, F1))
    assert after.num_edges > before.num_edges  # the rims were split, not only kept
    assert after.length == pytest.approx(before.length, rel=1e-9)
    assert len(after.corners) == 8 and len(after.chains) == 12


# ----------------------------------------------------------------------------- user edge lists


def test_user_edge_list_text_and_npy(tmp_path):
    V, Q = cube_quads(3)
    mesh = triangulated(V, Q)
    ref = detect_features(mesh)
    text = "# the cube's edges\n\n" + "\n".join(f"{b} {a}" for a, b in ref.edges) + "\n"
    (tmp_path / "e.txt").write_text(text)
    np.save(tmp_path / "e.npy", ref.edges)
    for name in ("e.txt", "e.npy"):
        got = read_feature_edges(tmp_path / name, mesh)
        assert edge_set(got.edges) == edge_set(ref.edges) and got.length == ref.length


@pytest.mark.parametrize(
    "content, message",
    [
        ("0 1\n1 99999\n", "line 2: vertex 99999 out of range"),
        ("0 -1\n", "line 1: vertex -1 out of range"),
        ("{a} {b}\n{far}\n", "line 2: {far} is not an edge of the mesh"),
        ("{a} {b}\n{b} {a}\n", "line 2: edge {b} {a} given twice"),
        ("{a} {b}\n1 2 3\n", "line 2: expected two vertex indices"),
        ("{a} x\n", "line 1: expected two vertex indices"),
    ],
)
def test_bad_edge_list_is_refused_naming_the_line(tmp_path, content, message):
    V, Q = cube_quads(3)
    mesh = triangulated(V, Q)
    a, b = mesh.E[0]
    far = f"{mesh.E[0, 0]} {int(np.argmax(np.linalg.norm(V - V[mesh.E[0, 0]], axis=1)))}"
    fill = {"a": a, "b": b, "far": far}
    p = tmp_path / "e.txt"
    p.write_text(content.format(**fill))
    with pytest.raises(FeatureError) as exc:
        read_feature_edges(p, mesh)
    assert message.format(**fill) in str(exc.value) and "\n" not in str(exc.value)


def test_bad_npy_is_refused(tmp_path):
    mesh = triangulated(*cube_quads(2))
    np.save(tmp_path / "f.npy", np.zeros((3, 3), np.int64))
    with pytest.raises(FeatureError, match=r"expected a \(k, 2\) integer array"):
        read_feature_edges(tmp_path / "f.npy", mesh)
    np.save(tmp_path / "g.npy", np.array([[0, 10**6]]))
    with pytest.raises(FeatureError, match="row 0: vertex 1000000 out of range"):
        read_feature_edges(tmp_path / "g.npy", mesh)


# ----------------------------------------------------------------------------- measures


def test_cube_grid_quads_cover_the_creases():
    V, Q = cube_quads(3)
    mesh = triangulated(V, Q)
    s = feature_summary(V, Q, mesh.V, detect_features(mesh))
    assert s["feature_coverage"] == 1.0 and s["feature_distance_max"] == pytest.approx(0, abs=1e-12)
    assert s["folded_30"] == 0 and s["folded_60"] == 0 and s["straddling"] == 0
    assert s["feature_length"] == pytest.approx(36.0, abs=1e-12) and s["feature_corners"] == 8


@pytest.mark.parametrize("delta", [0.3, 0.5])
def test_quads_shifted_off_the_creases_cover_a_known_share(delta):
    """The cube's quads moved up by ``delta`` (mean edge 1, tolerance 0.1). The 4 bottom
    creases are ``delta`` from every quad edge. Each of the 4 vertical creases (length 3) lies on
    a shifted vertical edge above ``z = delta``, and within 0.1 of its end above
    ``z = delta - 0.1``. The 4 top creases are ``delta`` from the shifted top's edges but are
    crossed by the 4 shifted vertical grid lines of their side (``x = 0..3``): covered within 0.1
    of each, 2 * 0.1 at the two inner ones, 0.1 at the two ends, 0.6 per crease. Coverage
    ``(4 (3 - delta + 0.1) + 4 * 0.6) / 36``, largest distance ``delta``. Below ``delta`` the
    distances are spread evenly, 4 per unit distance from the vertical creases' lower ends and
    24 from the top ones beside the grid lines, over 4 (3 - delta) at distance 0: the median
    (length 18) is at ``(18 - 4 (3 - delta)) / 28``."""
    V, Q = cube_quads(3)
    mesh = triangulated(V, Q)
    s = feature_summary(V + [0, 0, delta], Q, mesh.V, detect_features(mesh))
    # Sampling resolves the covered length to a piece (0.025) per end of a covered stretch.
    expected = (4 * (3 - delta + 0.1) + 4 * 0.6) / 36
    assert s["feature_coverage"] == pytest.approx(expected, abs=28 * 0.025 / 36)
    assert s["feature_distance_max"] == pytest.approx(delta, abs=1e-12)
    median = (18 - 4 * (3 - delta)) / 28
    assert s["feature_distance_median"] == pytest.approx(median, abs=0.025)


def roof_quads(n: int, ys: np.ndarray, slope: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A grid of quads over ``x = 0..n`` and the rows ``ys`` on the roof ``z = -slope |y|``,
    whose ridge is the x axis."""
    x, y = np.meshgrid(np.arange(n + 1.0), ys, indexing="ij")
    V = np.stack([x, y, -slope * np.abs(y)], axis=-1).reshape(-1, 3)
    k = len(ys)
    i, j = np.meshgrid(np.arange(n), np.arange(k - 1), indexing="ij")
    a = (i * k + j).ravel()
    return V, np.stack([a, a + k, a + k + 1, a + 1], axis=1)


@pytest.mark.parametrize(
    "ys, expected",
    [(np.array([-1.5, -0.5, 0.5, 1.5]), 4), (np.array([-2.0, -1.0, 0.0, 1.0, 2.0]), 0)],
    ids=["ridge-inside-a-row", "ridge-on-grid-lines"],
)
def test_straddling_quads_are_the_ones_the_ridge_runs_through(ys, expected):
    """Quads rows ``-0.5..0.5`` over a ridge chamfer it: each of their 4 quads holds the nearest
    points of the ridge, half a cell from the long edges; with a grid line on the ridge none."""
    V, Q = roof_quads(4, ys)
    X = np.stack([np.linspace(0.05, 3.95, 79), np.zeros(79), np.zeros(79)], axis=1)
    ids = straddling_quads(V, Q, X, 0.1)
    assert len(ids) == expected
    if expected:
        row = V[Q[ids]][:, :, 1]
        assert np.allclose(row.min(axis=1), -0.5) and np.allclose(row.max(axis=1), 0.5)


def test_no_features_leaves_coverage_empty():
    V, Q = cube_quads(2)
    s = feature_summary(V, Q, V, None)
    assert s["feature_coverage"] is None and s["feature_length"] == 0.0 and s["folded_30"] == 0
    assert s["straddling"] is None


def kite(phi_deg: float) -> np.ndarray:
    """A quad ``a b c d`` folded along its diagonal ``a c`` by ``phi``; the other split folds by
    ``psi`` with ``cos psi = (1 + cos phi)^2 / (2 sin^2 phi + (1 + cos phi)^2)`` (by hand)."""
    p = np.radians(phi_deg)
    return np.array([[-1, 0, 0], [0, -1, 0], [1, 0, 0], [0, np.cos(p), np.sin(p)]], float)


@pytest.mark.parametrize("phi", [0.0, 20.0, 45.0, 70.0, 90.0, 150.0])
def test_fold_of_a_kite_is_its_diagonal_bend_from_any_start(phi):
    P = kite(phi)
    for shift in range(4):
        Q = np.roll(np.arange(4), shift)[None]
        assert quad_folds(P, Q)[0] == pytest.approx(phi, abs=1e-9)
    c, s = np.cos(np.radians(phi)), np.sin(np.radians(phi))
    psi = np.degrees(np.arccos((1 + c) ** 2 / (2 * s**2 + (1 + c) ** 2)))
    assert psi <= phi + 1e-9  # the other split bends less: the larger is the a c split's


def test_folded_counts():
    phis = [10.0, 29.0, 31.0, 59.0, 61.0, 120.0]
    V = np.concatenate([kite(p) + [3.0 * i, 0, 0] for i, p in enumerate(phis)])
    Q = np.arange(4 * len(phis)).reshape(-1, 4)
    s = feature_summary(V, Q, V, None)
    assert (s["folded_30"], s["folded_60"]) == (4, 2)


def test_distance_to_segments_matches_brute_force():
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    B = A + 0.3 * (B - A)
    X = rng.normal(size=(200, 3))
    brute = np.empty(len(X))
    for i, x in enumerate(X):
        t = np.clip(np.einsum("ij,ij->i", x - A, B - A) / ((B - A) ** 2).sum(1), 0, 1)
        brute[i] = np.linalg.norm(x - (A + t[:, None] * (B - A)), axis=1).min()
    assert np.allclose(distance_to_segments(X, A, B), brute, atol=1e-12)


def test_crease_samples_weights_sum_to_the_length():
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 2.5, 0]], float)
    X, w = crease_samples(P, np.array([[0, 1], [1, 2]]), 0.3)
    assert w.sum() == pytest.approx(3.5, abs=1e-12) and len(X) == 4 + 9 + 3
