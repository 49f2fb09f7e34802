"""Automatic layouts that follow the creases (issue 22, item 2): the tags and merge rules of
:class:`~layoutopt.layout.init.auto_creases.CreaseRules`, the removal of curve vertices by
retiling, and ``auto_layout`` / ``layout --method auto`` (features on by default) on generated CAD-like shapes
whose creases are known."""

from math import comb

import numpy as np
import pytest
from cli_helpers import cli
from quad_cases import cube_quads
from test_features import closed_cylinder, triangulated, voxel_quads

from layoutopt.cli import main
from layoutopt.embedding.creases import feature_arcs
from layoutopt.embedding.embedding import embed_cage
from layoutopt.io import write_mesh
from layoutopt.layout.cage import check_cage, load_cage
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.auto_creases import EDGE_MARGIN, CreaseRules, _tilings
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.quads.features import distance_to_segments, feature_summary
from layoutopt.start.creases import CREASE_SNAP, snap_to_creases
from layoutopt.start.validate import cage_conflicts
from layoutopt.surface import shapes
from layoutopt.surface.creases import attach_creases, creases_of
from layoutopt.surface.features import detect_features
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.remesh import isotropic_remesh

N = 4


@pytest.fixture(scope="module")
def box():
    """The cube ``[0, 4]^3`` as 4 x 4 quads a side, its triangulation the surface: the quads
    are a fine mesh whose edges lie on the creases exactly."""
    V, Q = cube_quads(N)
    mesh = triangulated(V, Q)
    return mesh, detect_features(mesh), V, Q


def on_box_edge(X: np.ndarray) -> np.ndarray:
    """Points with at least two coordinates at 0 or N: on an edge of the cube."""
    return (np.isclose(X, 0) | np.isclose(X, N)).sum(axis=1) >= 2


def test_tags_are_the_cube_edges_and_corners(box):
    mesh, curves, V, Q = box
    rules = CreaseRules(mesh, curves, V, Q)
    corner = (np.isclose(V, 0) | np.isclose(V, N)).all(axis=1)
    assert rules.corners_found == 8
    assert np.array_equal(rules.T[:, 1] >= 0, corner)
    assert np.array_equal(rules.X[corner], V[corner])
    assert np.array_equal(rules.T[:, 0] >= 0, on_box_edge(V) & ~corner)
    # the vertices on edges moved along them, at most EDGE_MARGIN of a mesh edge (1 here)
    E = curves.edges
    d = distance_to_segments(rules.X, mesh.V[E[:, 0]], mesh.V[E[:, 1]])
    assert d[on_box_edge(V)].max() < 1e-12
    assert np.abs(rules.X - V).max() <= EDGE_MARGIN + 1e-12
    # each vertex's curve is the one its edge of the cube belongs to: the 3 vertices inside an
    # edge share it, and the 12 edges have 12 curves
    tagged = np.flatnonzero(rules.T[:, 0] >= 0)
    direction = np.argmin([np.isclose(V[tagged], 0) | np.isclose(V[tagged], N)], axis=2)[0]
    key = {
        (int(d), tuple(np.round(V[v], 6)[np.arange(3) != d])): int(rules.T[v, 0])
        for v, d in zip(tagged, direction)
    }
    assert len(set(key.values())) == 12 and len(key) == 12


def test_merges_keep_to_the_curves(box):
    mesh, curves, V, Q = box
    rules = CreaseRules(mesh, curves, V, Q)
    em = EditableQuadMesh(rules.X, Q, T=rules.T)
    corners = np.flatnonzero(rules.T[:, 1] >= 0)
    tagged = np.flatnonzero(rules.T[:, 0] >= 0)
    free = np.flatnonzero((rules.T < 0).all(axis=1))
    assert rules.merge(em, int(corners[0]), int(corners[1])) is False
    assert rules.merge(em, int(free[0]), int(free[1])) is None
    x, _, t = rules.merge(em, int(free[0]), int(tagged[0]))
    assert np.array_equal(x, rules.X[tagged[0]]) and np.array_equal(t, rules.T[tagged[0]])
    far = next(int(v) for v in tagged if int(v) not in em.neighbours(int(tagged[0])))
    assert rules.merge(em, int(tagged[0]), far) is False
    # along a crease edge the corner's place wins
    c = int(corners[0])
    w = next(iter(rules.crease_neighbours(em, c)))
    x, _, t = rules.merge(em, w, c)
    assert np.array_equal(x, V[c]) and t[1] == rules.T[c, 1]


def test_removing_two_edge_vertices_leaves_a_closed_cage_with_the_new_crease_edge(box):
    mesh, curves, V, Q = box
    rules = CreaseRules(mesh, curves, V, Q)
    em = EditableQuadMesh(rules.X, Q, T=rules.T)
    c = int(np.flatnonzero(rules.T[:, 1] >= 0)[0])
    v1 = next(iter(rules.crease_neighbours(em, c)))
    v2 = next(iter(rules.crease_neighbours(em, v1) - {c}))
    n = next(iter(rules.crease_neighbours(em, v2) - {v1}))
    tilings = rules.removal_tilings(em, ("crease", min(v1, v2), max(v1, v2)))
    assert tilings
    for old, new in tilings:
        assert len(new) == len(old) - 2
        em.begin()
        assert em.replace_quads(old, new)
        X, Qc, _ = em.arrays()
        stats = check_cage(X, Qc.tolist(), genus=0)
        assert stats["faces"] == 6 * N * N - 2 and stats["corners"] == len(V) - 2
        assert not em.vf[v1] and not em.vf[v2] and n in em.neighbours(c)
        assert rules.crease_edge(em, c, n)
        em.rollback()


@pytest.mark.parametrize("sides, expected", [(4, 1), (6, 3), (8, 12), (10, 55)])
def test_tilings_are_every_quadrangulation(sides, expected):
    # quadrangulations of a (2k + 2)-gon: comb(3k, k) / (2k + 1)
    k = sides // 2 - 1
    assert expected == comb(3 * k, k) // (2 * k + 1)
    tilings = _tilings(list(range(sides)))
    assert len(tilings) == expected
    assert len({tuple(sorted(tuple(q) for q in t)) for t in tilings}) == expected
    for t in tilings:
        edges = [(q[i], q[(i + 1) % 4]) for q in t for i in range(4)]
        outline = {(i, (i + 1) % sides) for i in range(sides)}
        inner = [e for e in edges if e not in outline]
        # counter-clockwise quads: each outline edge once as given, each inner edge both ways
        assert outline <= set(edges) and all((b, a) in inner for a, b in inner)
    assert _tilings(list(range(5))) == [] and _tilings(list(range(12))) == []


def crease_layout(mesh: TriMesh, patches: int, features: bool = True):
    curves = detect_features(mesh)
    lay = auto_layout(
        mesh.V,
        mesh.F,
        patches=patches,
        fine_quads=400,
        features=curves if features else None,
        check=lambda Vc, polys: cage_conflicts(mesh, Vc, polys, transform=False),
    )
    return lay, feature_summary(lay.Vc, np.array(lay.polygons), mesh.V, curves), curves


def box_mesh() -> TriMesh:
    V, Q = cube_quads(6)
    return triangulated(V, Q).normalized()


def on_cube_edge(mesh: TriMesh, X: np.ndarray) -> np.ndarray:
    """Points on an edge of the (normalized) box ``mesh``: two coordinates at its extremes."""
    lo, hi = mesh.V.min(axis=0), mesh.V.max(axis=0)
    return (np.isclose(X, lo, atol=1e-9) | np.isclose(X, hi, atol=1e-9)).sum(axis=1) >= 2


def test_auto_layout_of_the_box_lies_on_its_edges():
    mesh = box_mesh()
    lay, s, curves = crease_layout(mesh, 24)
    assert lay.reached and lay.counts["corners_kept"] == 8 == lay.counts["feature_corners"]
    assert s["feature_coverage"] > 0.99 and s["folded_30"] == 0
    # every feature corner is a cage corner
    d = np.linalg.norm(lay.Vc[:, None] - mesh.V[curves.corners][None], axis=2).min(axis=0)
    assert d.max() < 1e-12
    # snapped, the cage's arcs along the edges are feature arcs covering all 12 curves
    attach_creases(mesh, curves)
    assert cage_conflicts(mesh, lay.Vc, lay.polygons, transform=False, snap=CREASE_SNAP) is None
    _, emb = embed_cage(mesh, lay.Vc, lay.polygons, transform=False)
    snapped, ids, notice = snap_to_creases(emb, CREASE_SNAP)
    assert notice == "" and len(ids) == len(lay.Vc) - 8 - (~on_cube_edge(mesh, lay.Vc)).sum()
    arcs, _, curve = feature_arcs(creases_of(mesh), snapped.layout, snapped.nodes)
    assert set(curve[arcs].tolist()) == set(range(12))
    attach_creases(mesh, None)
    # without the curves the same request covers far less of them
    _, plain, _ = crease_layout(mesh, 24, features=False)
    assert plain["feature_coverage"] < 0.5


@pytest.mark.slow
def test_auto_layout_of_an_l_prism_and_a_cylinder_follows_their_creases():
    cells = np.zeros((2, 2, 1), bool)
    cells[0, 0] = cells[1, 0] = cells[0, 1] = True
    V, Q = voxel_quads(np.repeat(np.repeat(np.repeat(cells, 3, 0), 3, 1), 3, 2))
    lay, s, _ = crease_layout(triangulated(V / 3.0, Q).normalized(), 40)
    assert lay.counts["corners_kept"] == 12 and s["feature_coverage"] > 0.99
    # closed rims, no corner: the cage's chords of the circles stay near them
    cyl, _, _ = closed_cylinder(segments=32, rings=8)
    cyl = TriMesh(*isotropic_remesh(cyl.V, cyl.F, target_faces=2000)).normalized()
    lay, s, _ = crease_layout(cyl, 30)
    assert lay.counts["feature_corners"] == 0 and s["feature_coverage"] > 0.7


def test_without_creases_the_layout_is_unchanged_bitwise():
    V, F = shapes.icosphere(3)
    mesh = TriMesh(V, F).normalized()
    curves = detect_features(mesh)
    assert curves.num_edges == 0
    a = auto_layout(mesh.V, mesh.F, patches=30, fine_quads=400, features=curves)
    b = auto_layout(mesh.V, mesh.F, patches=30, fine_quads=400)
    assert np.array_equal(a.Vc, b.Vc) and a.polygons == b.polygons
    assert "corners_kept" not in a.counts


@pytest.mark.slow
def test_cli_layout_creases(tmp_path, capsys):
    mesh = box_mesh()
    path = tmp_path / "box.obj"
    write_mesh(path, mesh.V, mesh.F)
    out = tmp_path / "cage.obj"
    args = ["layout", "--mesh", str(path), "--out", str(out), "--patches", "24"]
    assert main([*args, "--feature-angle", "40"]) == 0
    assert "feature corners kept 8 of 8" in capsys.readouterr().out
    Vc, _ = load_cage(out)
    corners = mesh.V[detect_features(mesh).corners]  # the file holds mesh.V
    assert np.linalg.norm(Vc[:, None] - corners[None], axis=2).min(axis=0).max() < 1e-9


def test_cli_layout_without_features_ignores_the_creases(tmp_path, capsys):
    path = tmp_path / "box.obj"
    box = triangulated(*cube_quads(1))
    write_mesh(path, box.V, box.F)
    args = ["layout", "--mesh", str(path), "--out", str(tmp_path / "c.obj"), "--patches", "12"]
    assert main([*args, "--no-features"]) == 0
    assert "feature corners" not in capsys.readouterr().out
    # the two knobs are one choice: an angle for no features is refused in one line
    code, err = cli(capsys, *args, "--no-features", "--feature-angle", "40")
    assert code == 2 and "--feature-angle" in err and "--no-features" in err
    assert len(err.strip().splitlines()) == 1
