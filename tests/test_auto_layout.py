"""Automatic layouts: the quad-mesh operations, the distance and shape kernels, and
``auto_layout`` on a rounded cube with a thin finger and on the genus-2 shape."""

from __future__ import annotations

import igl
import numpy as np
import pytest
from quad_cases import cube_quads, quadriflow_quads

from layoutopt.cli import main
from layoutopt.errors import LayoutError
from layoutopt.io import write_mesh
from layoutopt.layout.cage import cage_deviation, check_cage, load_cage
from layoutopt.layout.init import quadriflow_cage
from layoutopt.layout.init._auto_kernels import misshapen_quads, points_to_quads
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.start.validate import cage_conflicts
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.remesh import isotropic_remesh

ZERO = np.zeros(3)


def finger_cube(faces: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """A rounded cube ``[-1, 1]^3`` (rounding 0.3) with a finger of radius 0.15 on its top face
    up to z = 2.35: signed distances of a rounded box and a capsule, smoothly united, contoured
    by marching cubes and remeshed (as :func:`layoutopt.surface.shapes.genus2` is made)."""
    h = 0.05
    axes = [np.arange(-1.2, 1.2 + h, h), np.arange(-1.2, 1.2 + h, h), np.arange(-1.2, 2.5 + h, h)]
    G = np.meshgrid(*axes, indexing="ij")
    P = np.stack([g.ravel(order="F") for g in G], axis=1)  # x fastest, as libigl wants
    q = np.abs(P) - 0.7
    box = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0) - 0.3
    axis_point = np.zeros_like(P)
    axis_point[:, 2] = np.clip(P[:, 2], 0.5, 2.2)
    finger = np.linalg.norm(P - axis_point, axis=1) - 0.15
    k = 0.1
    mix = np.clip(0.5 + 0.5 * (finger - box) / k, 0.0, 1.0)
    S = finger * (1.0 - mix) + box * mix - k * mix * (1.0 - mix)
    V, F, _ = igl.marching_cubes(S, P, *(len(a) for a in axes), 0.0)
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    if np.einsum("ij,ij->", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])) < 0:
        F = F[:, ::-1].copy()
    return isotropic_remesh(V, F, target_faces=faces, name="finger cube")


def checker(V, F):
    mesh = TriMesh(V, F).normalized()
    return lambda Vc, polys: cage_conflicts(mesh, Vc, polys, transform=True)


def deviation_by_vtk(V, F, Vc, polys) -> float:
    """Surface-to-cage distance relative to the diagonal, measured by VTK's cell locator (an
    independent closest-point code), the cage's quads fan-triangulated as ``cage_deviation``
    does."""
    import pyvista as pv

    T = np.array([[3, p[0], p[i], p[i + 1]] for p in polys for i in (1, 2)])
    _, closest = pv.PolyData(np.asarray(Vc, float), T.ravel()).find_closest_cell(
        V, return_closest_point=True
    )
    d = np.linalg.norm(closest - V, axis=1)
    return float(d.max() / np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def irregular_from_polys(polys) -> dict[int, int]:
    edges = {tuple(sorted(e)) for p in polys for e in zip(p, p[1:] + p[:1])}
    valence = np.bincount(np.array(sorted(edges)).ravel())
    keys, counts = np.unique(valence[valence != 4], return_counts=True)
    return dict(zip(keys.tolist(), counts.tolist()))


def snapshot(em: EditableQuadMesh):
    return [None if q is None else list(q) for q in em.quads], [set(s) for s in em.vf], em.X.copy()


# ---------------------------------------------------------------- quad-mesh operations
def test_diagonal_collapse_merges_opposite_corners():
    X, Q = cube_quads(3)
    # The centre quad of a cube side: its corners are regular, the merged one gets 4 + 4 - 2.
    f = int(np.flatnonzero((np.bincount(Q.ravel())[Q] == 4).all(axis=1))[0])
    a, b, c, d = Q[f]
    em = EditableQuadMesh(X, Q)
    assert em.collapse_diagonal(f, 0, 0.5 * (X[a] + X[c]), ZERO)
    qm = QuadMesh(*em.arrays()[:2])
    assert qm.num_quads == len(Q) - 1 and qm.euler_characteristic == 2
    assert (em.valence(a), em.valence(b), em.valence(d)) == (6, 3, 3)
    assert not em.vf[c]
    np.testing.assert_allclose(em.X[a], 0.5 * (X[a] + X[c]))


def test_diagonal_collapse_dissolves_the_doublet_it_makes():
    X, Q = cube_quads(2)
    val = np.bincount(Q.ravel())
    # A quad at a cube corner, collapsed along the diagonal that spares the corner: the corner
    # drops to valence 2 and its two quads become one.
    f, k = next((f, k) for f in range(len(Q)) for k in (0, 1) if val[Q[f][(k + 3) % 4]] == 3)
    em = EditableQuadMesh(X, Q)
    assert em.collapse_diagonal(f, k, X[Q[f][k]], ZERO)
    qm = QuadMesh(*em.arrays()[:2])
    assert qm.num_quads == len(Q) - 2 and qm.euler_characteristic == 2
    assert qm.valence.min() == 3
    assert qm.valence_histogram() == {3: 9, 5: 1}


def test_refused_collapse_changes_nothing():
    X, Q = cube_quads(1)  # any collapse of a cube leaves valence-2 vertices that cannot go
    em = EditableQuadMesh(X, Q)
    before = snapshot(em)
    assert not em.collapse_diagonal(0, 0, X[Q[0, 0]], ZERO)
    after = snapshot(em)
    assert before[0] == after[0] and before[1] == after[1]
    np.testing.assert_array_equal(before[2], after[2])
    assert em.num_quads == 6


def test_rollback_undoes_an_accepted_operation():
    X, Q = cube_quads(3)
    em = EditableQuadMesh(X, Q)
    before = snapshot(em)
    em.begin()
    assert em.collapse_diagonal(4, 0, 0.5 * (X[Q[4, 0]] + X[Q[4, 2]]), ZERO)
    em.rollback()
    after = snapshot(em)
    assert before[0] == after[0] and before[1] == after[1] and em.num_quads == len(Q)
    np.testing.assert_array_equal(before[2], after[2])


def test_polychord_collapse_of_a_cube_ring():
    X, Q = cube_quads(3)
    em = EditableQuadMesh(X, Q)
    ring = em.chord(0, 0)
    assert len(ring) == 12 and len({g for g, _ in ring}) == 12  # a ring around the cube
    assert em.collapse_chord(ring, {v: (x, ZERO) for v, x in em.chord_positions(ring).items()})
    qm = QuadMesh(*em.arrays()[:2])
    # A 3 x 3 x 3 box minus one ring is a 3 x 3 x 2 box: 2 * 9 + 4 * 6 quads, 8 corners.
    assert qm.num_quads == 42 and qm.euler_characteristic == 2
    assert qm.valence_histogram() == {3: 8}


def test_self_intersecting_polychord_is_refused():
    X, Q = quadriflow_quads("rounded_cube", 200)
    qm = QuadMesh(X, Q)
    crossing = [
        c for c in range(qm.num_chords) if len(set(qm.polychord(c)[0])) < len(qm.polychord(c)[0])
    ]
    assert crossing, "QuadriFlow's rounded cube has a self-intersecting polychord"
    quads, edges = qm.polychord(crossing[0])
    f, (a, b) = int(quads[0]), qm.edges[edges[0]]
    k = next(i for i in range(4) if {Q[f, i], Q[f, (i + 1) % 4]} == {a, b})
    em = EditableQuadMesh(X, Q)
    ring = em.chord(f, k)
    assert len(ring) == len(quads)
    before = snapshot(em)
    assert not em.collapse_chord(ring, {v: (X[v], ZERO) for v in range(len(X))})
    assert snapshot(em)[0] == before[0]


def test_edge_rotation_moves_valence():
    X, Q = cube_quads(3)
    em = EditableQuadMesh(X, Q)
    # An edge whose two quads have only regular corners: L = [u, v, a, b], R = [v, u, c, d].
    for u, v in ((q[i], q[(i + 1) % 4]) for q in Q.tolist() for i in range(4)):
        fl, i = em.quad_with_edge(u, v)
        fr, j = em.quad_with_edge(v, u)
        if all(em.valence(w) == 4 for w in em.quads[fl] + em.quads[fr]):
            break
    a, c = em.quads[fl][(i + 2) % 4], em.quads[fr][(j + 2) % 4]
    assert em.rotate_edge(u, v, +1)
    assert (em.valence(u), em.valence(v), em.valence(a), em.valence(c)) == (3, 3, 5, 5)
    assert v not in em.neighbours(u) and c in em.neighbours(a)
    qm = QuadMesh(*em.arrays()[:2])
    assert qm.num_quads == len(Q) and qm.euler_characteristic == 2


def test_edge_rotation_refused_at_a_valence_three_vertex():
    X, Q = cube_quads(2)
    corner = int(np.flatnonzero(np.bincount(Q.ravel()) == 3)[0])
    em = EditableQuadMesh(X, Q)
    other = next(iter(em.neighbours(corner)))
    assert not em.rotate_edge(corner, other, +1) and not em.rotate_edge(corner, other, -1)


# ---------------------------------------------------------------- kernels
def test_point_to_quad_distances_match_libigl():
    rng = np.random.default_rng(3)
    C = rng.normal(size=(40, 4, 3))
    P = rng.normal(size=(200, 3)) * 2
    d2, arg = points_to_quads(P, C)
    idx = np.arange(160).reshape(40, 4)
    T = np.concatenate([idx[:, [0, 1, 2]], idx[:, [0, 2, 3]]])
    ref, tri, _ = igl.point_mesh_squared_distance(P, C.reshape(-1, 3), T)
    np.testing.assert_allclose(d2, ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(arg, np.asarray(tri) % 40)


def test_misshapen_quads():
    X = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.3, 0.3, 0], [0.5, -0.05, 0]], float
    )
    N = np.tile([0.0, 0.0, 1.0], (len(X), 1))
    Q = np.array(
        [
            [0, 1, 2, 3],  # a square
            [0, 3, 2, 1],  # the same square facing away from the surface
            [0, 1, 4, 3],  # a dart: reflex at vertex 4
            [0, 5, 1, 2],  # convex, but about 169 degrees at vertex 5
        ]
    )
    np.testing.assert_array_equal(misshapen_quads(X, N, Q, 160.0, -0.3), [False, True, True, True])
    assert not misshapen_quads(X, N, Q[3:], 175.0, -0.3)[0]
    # A corner whose surface normal points against the quad.
    N[2] = [0.0, 0.0, -1.0]
    assert misshapen_quads(X, N, Q[:1], 160.0, -0.3)[0]


# ---------------------------------------------------------------- auto_layout
@pytest.fixture(scope="module")
def finger():
    V, F = finger_cube()
    lay = auto_layout(V, F, patches=60, check=checker(V, F), name="finger cube")
    return V, F, lay


@pytest.mark.slow
def test_finger_cube_layout(finger):
    V, F, lay = finger
    assert all(len(p) == 4 for p in lay.polygons)
    assert lay.num_patches == len(lay.polygons) <= 60 and lay.reached
    # The bound (default 0.05) holds, measured here independently, and the reported deviation
    # is libigl's measure of the same cage.
    dev = deviation_by_vtk(V, F, lay.Vc, lay.polygons)
    assert dev <= 0.05 + 1e-9
    assert lay.deviation == pytest.approx(dev, rel=1e-6)
    stats = check_cage(lay.Vc, lay.polygons, genus=0)
    assert stats["samples"] == 0 and stats["euler"] == 2
    assert lay.irregular_valence == irregular_from_polys(lay.polygons)
    assert cage_conflicts(TriMesh(V, F).normalized(), lay.Vc, lay.polygons, True) is None
    # The finger (z from 1 to 2.35) carries corners along its length, up to its upper half ...
    tip = lay.Vc[lay.Vc[:, 2] > 1.3]
    assert len(tip) >= 6 and tip[:, 2].max() > 2.0
    # ... where a coarse QuadriFlow cage of as many patches bridges it.
    Vq, polys = quadriflow_cage(V, F, 60)
    assert cage_deviation(V, F, Vq, polys) > 0.1


def test_finger_cube_tighter_bound():
    V, F = finger_cube(2000)
    lay = auto_layout(V, F, patches=20, max_deviation=0.03)
    assert deviation_by_vtk(V, F, lay.Vc, lay.polygons) <= 0.03 + 1e-9
    # Twenty patches cannot follow the finger within 0.03: the bound stopped the collapses.
    assert lay.num_patches > 20 and not lay.reached


@pytest.mark.slow
def test_genus2_layout():
    V, F = shapes.genus2(target_faces=3000)
    lay = auto_layout(V, F, patches=80, max_deviation=0.04, check=checker(V, F))
    assert deviation_by_vtk(V, F, lay.Vc, lay.polygons) <= 0.04 + 1e-9
    stats = check_cage(lay.Vc, lay.polygons, genus=2)
    assert stats["euler"] == -2 and stats["samples"] == 0
    assert QuadMesh(lay.Vc, np.array(lay.polygons)).genus == 2
    assert lay.num_patches <= 80
    assert cage_conflicts(TriMesh(V, F).normalized(), lay.Vc, lay.polygons, True) is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"patches": 2}, "patches must be at least 6, got 2"),
        ({"max_deviation": 0.0}, "max_deviation must be positive, got 0.0"),
        ({"max_deviation": -0.1}, "max_deviation must be positive"),
        ({"max_deviation": float("nan")}, "max_deviation must be positive"),
    ],
)
def test_bad_requests_are_one_line(kwargs, message):
    V, F = shapes.icosphere(2)
    with pytest.raises(LayoutError, match=message) as info:
        auto_layout(V, F, name="sphere", **kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_unreachable_bound_and_open_surface():
    V, F = shapes.icosphere(3)
    with pytest.raises(LayoutError, match="already deviates .* more than max_deviation 0.0001"):
        auto_layout(V, F, max_deviation=1e-4, fine_quads=300, name="sphere")
    with pytest.raises(LayoutError, match="closed surface"):
        auto_layout(*shapes.plane(6, 6))


@pytest.mark.slow
def test_check_failures_cap_the_edges_there_and_rerun():
    V, F = shapes.icosphere(3)
    first = []

    def once(Vc, polys):
        if first:
            return None
        first.append((Vc.copy(), polys))
        return np.array([0]), "arcs cross (simulated)"

    lay = auto_layout(V, F, patches=30, fine_quads=400, check=once)
    assert lay.counts["repairs"] == 1 and lay.counts["caps"] >= 3
    # Near the edges at the corner that failed (none joins two failing corners here), the
    # rerun's edges are at most half as long as those were.
    Vc, polys = first[0]
    failed = [(p[i - 1], p[i]) for p in polys for i in range(4) if 0 in (p[i - 1], p[i])]
    ends = np.array([(p[i - 1], p[i]) for p in lay.polygons for i in range(4)])
    A, B = lay.Vc[ends[:, 0]], lay.Vc[ends[:, 1]]
    for a, b in failed:
        length = np.linalg.norm(Vc[a] - Vc[b])
        near = np.linalg.norm(0.5 * (A + B) - 0.5 * (Vc[a] + Vc[b]), axis=1) <= length
        assert near.any() and np.linalg.norm(A - B, axis=1)[near].max() <= 0.5 * length + 1e-12
    assert len(lay.polygons) >= len(polys)
    with pytest.raises(LayoutError, match="refused after 0 repair.*: cyclic order differs"):
        auto_layout(
            V, F, patches=30, fine_quads=400, check=lambda *a: (np.zeros(0), "cyclic order differs")
        )


@pytest.mark.slow
def test_cli_auto(tmp_path, capsys):
    V, F = shapes.icosphere(3)
    mesh = tmp_path / "sphere.obj"
    write_mesh(mesh, V, F)
    out = tmp_path / "cage.obj"
    assert (
        main(
            [
                "layout",
                "--mesh",
                str(mesh),
                "--out",
                str(out),
                "--method",
                "auto",
                "--patches",
                "30",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "auto layout:" in text and "deviation" in text and "irregular corners" in text
    Vc, polys = load_cage(out)
    assert check_cage(Vc, polys, genus=0)["faces"] == len(polys) <= 30
    assert cage_deviation(V, F, Vc, polys) <= 0.05


@pytest.mark.parametrize(
    "option, message",
    [
        (["--patches", "2"], "patches must be at least 6, got 2"),
        (["--max-deviation", "0"], "max_deviation must be positive, got 0.0"),
    ],
)
def test_cli_bad_requests_one_line(tmp_path, capsys, option, message):
    V, F = shapes.icosphere(2)
    mesh = tmp_path / "sphere.obj"
    write_mesh(mesh, V, F)
    args = ["layout", "--mesh", str(mesh), "--out", str(tmp_path / "c.obj"), "--method", "auto"]
    assert main(args + option) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "c.obj").exists()
