"""Guarded tangential relaxation of quad meshes on their surface (layoutopt.quads.relax)."""

import json

import igl
import numpy as np
import pytest
from cli_helpers import cli
from quad_cases import cube_quads

from layoutopt.cli import main
from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import MeshError
from layoutopt.io import read_obj_polygons, write_mesh
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.quads.extract import sidecar_path
from layoutopt.quads.quality import quad_quality
from layoutopt.quads.relax import (
    DEVIATION,
    FIXED,
    FREE,
    fitted_squares,
    relax_quads,
    scaled_jacobians,
)
from layoutopt.surface import shapes
from layoutopt.surface.creases import attach_creases
from layoutopt.surface.features import detect_features
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.shapes import rounded_cube


def grid_quads(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(n + 1)^2`` vertex ids of an ``n x n`` grid, row-major in ``(i, j)``, and its quads
    (counter-clockwise seen from +z for ``x`` along ``i``, ``y`` along ``j``)."""
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    Q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return idx, Q


def distorted_unit_square(n: int) -> tuple[np.ndarray, np.ndarray]:
    """An ``n x n`` quad grid of the unit square, graded (``x = u^2``) and sheared inside; its
    boundary vertices lie on the square's boundary."""
    u = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(u**2, u, indexing="ij")
    X = X + 0.2 * np.sin(np.pi * X) * np.sin(2.0 * np.pi * Y)
    _, Q = grid_quads(n)
    return np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3), Q


@pytest.fixture(scope="module")
def square():
    return TriMesh(*shapes.plane(12, 12), name="square")


def test_relaxation_evens_a_distorted_grid_on_a_plane(square):
    V, Q = distorted_unit_square(10)
    before = quad_quality(V, Q)
    r = relax_quads(V, Q, square, rounds=10)
    after = quad_quality(r.V, Q)
    assert after.aspect_ratio.mean() < before.aspect_ratio.mean() - 0.5  # 2.17 -> 1.40
    assert after.scaled_jacobian.mean() > before.scaled_jacobian.mean()
    assert after.scaled_jacobian.min() > before.scaled_jacobian.min()
    assert np.abs(r.V[:, 2]).max() == 0.0
    assert (r.V[:, :2] >= -1e-15).all() and (r.V[:, :2] <= 1.0 + 1e-15).all()
    assert r.moved.max() == 117  # every vertex but the 4 corners in some rounds


def test_boundary_vertices_slide_along_the_boundary_and_corners_stay(square):
    V, Q = distorted_unit_square(10)
    r = relax_quads(V, Q, square, rounds=5)
    on_x = np.isin(V[:, 0], (0.0, 1.0))
    on_y = np.isin(V[:, 1], (0.0, 1.0))
    corner = on_x & on_y
    assert corner.sum() == 4 and (r.kind[corner] == FIXED).all()
    assert np.array_equal(r.V[corner], V[corner])
    assert (r.kind[(on_x | on_y) & ~corner] >= 0).all()
    assert (r.kind[~(on_x | on_y)] == FREE).all()
    # the fixed coordinate stays exactly, the other one moves along the side
    assert np.array_equal(r.V[on_x, 0], V[on_x, 0]) and np.array_equal(r.V[on_y, 1], V[on_y, 1])
    side = on_y & ~corner  # graded along x: the relaxation evens the spacing
    assert np.abs(r.V[side, 0] - V[side, 0]).max() > 0.01


def test_vertices_stay_on_a_curved_surface_and_quality_improves():
    sphere = TriMesh(*shapes.icosphere(3), name="sphere")
    Vq, Q = cube_quads(6)
    # the cube's lattice pushed onto the sphere: the central projection crowds the cube's corners
    P = Vq - 3.0
    P = P / np.linalg.norm(P, axis=1, keepdims=True)
    _, _, P = igl.point_mesh_squared_distance(P, sphere.V, sphere.F)
    before = quad_quality(P, Q)
    r = relax_quads(P, Q, sphere, rounds=5)
    after = quad_quality(r.V, Q)
    d2, _, _ = igl.point_mesh_squared_distance(r.V, sphere.V, sphere.F)
    assert np.sqrt(d2.max()) < 1e-12
    assert after.aspect_ratio.mean() < before.aspect_ratio.mean()
    assert after.scaled_jacobian.mean() > before.scaled_jacobian.mean()
    assert (r.kind == FREE).all() and r.moved.sum() > 0


def test_the_guard_refuses_a_step_that_would_invert_a_quad(square):
    # Vertex v's target (its corners of its quads' best-fit squares) lies beyond its north
    # neighbour: the plain step folds the two quads between them. v is in the first colour, so
    # it moves before its neighbours.
    n = 8
    idx, Q = grid_quads(n)
    h = 1.0 / n
    u = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(u, u, indexing="ij")
    V = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    v, east, west, north = idx[4, 4], idx[5, 4], idx[3, 4], idx[4, 5]
    V[east, 1] += 0.95 * h
    V[west, 1] += 0.95 * h
    V[north, 1] -= 0.95 * h
    assert quad_quality(V, Q).scaled_jacobian.min() > 0.0
    at = np.flatnonzero((Q == v).any(axis=1))
    corner = fitted_squares(V[Q[at]])[np.arange(len(at)), np.argmax(Q[at] == v, axis=1)]
    plain = V.copy()
    plain[v] = corner.mean(axis=0)
    assert plain[v, 1] > V[north, 1]
    assert quad_quality(plain, Q).scaled_jacobian.min() <= 0.0
    for rounds in (1, 3, 10):
        r = relax_quads(V, Q, square, rounds=rounds)
        sj = quad_quality(r.V, Q).scaled_jacobian
        assert sj.min() > 0.0
        P = r.V[Q]
        normal = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
        assert (normal[:, 2] > 0).all()  # no quad turned over


def test_crease_vertices_slide_along_their_crease_and_feature_corners_stay():
    n = 4
    Vq, Q = cube_quads(n)
    F = np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]])
    cube = TriMesh(Vq, F, name="cube")
    attach_creases(cube, detect_features(cube))
    on_edge = (np.isin(Vq, (0.0, n)).sum(axis=1)) >= 2
    corner = np.isin(Vq, (0.0, n)).all(axis=1)
    # graded along the cube's edges and inside the sides: every coordinate strictly inside
    # (0, n) is squeezed towards 0
    V = np.where(np.isin(Vq, (0.0, n)), Vq, n * (Vq / n) ** 1.5)
    r = relax_quads(V, Q, cube, rounds=5)
    assert (r.kind[corner] == FIXED).all() and np.array_equal(r.V[corner], V[corner])
    assert (r.kind[on_edge & ~corner] >= 0).all()
    assert (r.kind[~on_edge] == FREE).all()
    extreme = np.isclose(r.V, 0.0, atol=1e-12) | np.isclose(r.V, n, atol=1e-12)
    assert (extreme.sum(axis=1)[on_edge] >= 2).all()  # still on a cube edge
    assert (extreme.sum(axis=1) >= 1).all()  # still on the surface
    moved = np.linalg.norm(r.V - V, axis=1)
    assert moved[on_edge & ~corner].min() > 0.01
    before = quad_quality(V, Q).aspect_ratio.mean()
    assert quad_quality(r.V, Q).aspect_ratio.mean() < before


def test_the_guard_keeps_quads_from_cutting_a_sharp_edge_without_a_crease_graph():
    # A cube without crease graph: its edge vertices are free, and the neighbour mean would
    # round the cube off; no quad may stray from the surface (centre, edge midpoints) beyond its
    # own distance or DEVIATION mean edges.
    n = 4
    Vq, Q = cube_quads(n)
    cube = TriMesh(Vq, np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]]), name="cube")
    V = np.where(np.isin(Vq, (0.0, n)), Vq, n * (Vq / n) ** 1.5)

    def stray(X):
        P = X[Q]
        M = np.concatenate([P.mean(axis=1)[:, None], 0.5 * (P + np.roll(P, -1, axis=1))], axis=1)
        d2, _, _ = igl.point_mesh_squared_distance(M.reshape(-1, 3), cube.V, cube.F)
        return np.sqrt(d2).reshape(-1, 5).max(axis=1)

    r = relax_quads(V, Q, cube, rounds=5)
    assert (r.kind == FREE).all() and r.moved.sum() > 0
    mean_edge = np.linalg.norm(V[Q] - V[np.roll(Q, -1, axis=1)], axis=2).mean()
    assert (stray(r.V) <= np.maximum(stray(V), DEVIATION * mean_edge) + 1e-12).all()
    assert stray(V).max() < 1e-12 and stray(r.V).max() > 1e-3  # it did use the allowance


def test_the_guards_scaled_jacobian_is_verdicts():
    # non-planar, some inverted: the vectorized guard measures what `evaluate` (pyvista) reports
    rng = np.random.default_rng(0)
    square_corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    P = square_corners[None] + 0.3 * rng.standard_normal((200, 4, 3))
    verdict = quad_quality(P.reshape(-1, 3), np.arange(800).reshape(-1, 4)).scaled_jacobian
    assert (verdict < 0).any() and (verdict > 0.5).any()
    assert np.allclose(scaled_jacobians(P), verdict, rtol=0, atol=1e-12)


def test_fitted_squares_are_squares_nearest_a_quad():
    # a rectangle 2 x 1 tilted in 3D: its nearest square has the same centre and plane and side
    # 1.5 (corners (+-1, +-0.5) against a (+-1, +-1): a = sum(1.5 +- 0.5 i) / 8 = 0.75)
    R = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    c, s = np.cos(0.3), np.sin(0.3)
    P = (R @ np.array([[1, 0, 0], [0, c, s], [0, -s, c]]))[None] + 5.0
    S = fitted_squares(P)[0]
    side = np.linalg.norm(np.roll(S, -1, axis=0) - S, axis=1)
    assert np.allclose(side, side[0]) and np.isclose(side[0], 1.5)
    assert np.allclose(S.mean(axis=0), P[0].mean(axis=0))
    d1, d2 = S[2] - S[0], S[3] - S[1]
    assert abs(d1 @ d2) < 1e-12 and np.isclose(np.linalg.norm(d1), np.linalg.norm(d2))
    normal = np.cross(P[0, 1] - P[0, 0], P[0, 3] - P[0, 0])
    assert np.allclose((S - P[0, 0]) @ normal, 0.0)
    assert np.allclose(fitted_squares(S[None])[0], S)  # a square is its own


def test_zero_rounds_keep_the_mesh_and_bad_input_is_refused(square):
    V, Q = distorted_unit_square(4)
    assert np.array_equal(relax_quads(V, Q, square, rounds=0).V, V)
    with pytest.raises(MeshError, match="rounds"):
        relax_quads(V, Q, square, rounds=-1)
    with pytest.raises(MeshError, match="quad indices"):
        relax_quads(V, Q + 100, square, rounds=1)


@pytest.fixture(scope="module")
def cube_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("relax_cli")
    V, F = rounded_cube(10)
    write_mesh(d / "m.obj", V, F)
    _, emb = embed_cage(load_mesh(d / "m.obj"), *cube_cage(1, fit_to=V), transform=True)
    emb.save(d / "e.json")
    return d


def test_cli_relax_keeps_connectivity_and_records_the_rounds(cube_files, tmp_path, capsys):
    base = ["quads", "--mesh", str(cube_files / "m.obj"), "--embedding"]
    base += [str(cube_files / "e.json"), "--quiet"]
    plain, relaxed, again = tmp_path / "p.obj", tmp_path / "r.obj", tmp_path / "a.obj"
    assert main([*base, "--out", str(plain), "--quads", "216", "--relax", "0"]) == 0
    assert main([*base, "--out", str(relaxed), "--quads", "216", "--relax", "3"]) == 0
    assert "relaxed: 3 round(s)" in capsys.readouterr().out
    V0, P0 = read_obj_polygons(plain)
    V1, P1 = read_obj_polygons(relaxed)
    assert [list(p) for p in P0] == [list(p) for p in P1]
    assert np.abs(V1 - V0).max() > 1e-3
    side0 = json.loads(sidecar_path(plain).read_text())
    side1 = json.loads(sidecar_path(relaxed).read_text())
    assert side0["relax"] == {"rounds": 0}
    assert side1["relax"]["rounds"] == 3 and len(side1["relax"]["moved"]) == 3
    assert side1["chords"] == side0["chords"]
    # the chord integers of a relaxed mesh carry over as they are
    assert main([*base, "--out", str(again), "--same-grids-as", str(relaxed), "--relax", "3"]) == 0
    V2, P2 = read_obj_polygons(again)
    assert [list(p) for p in P2] == [list(p) for p in P1] and np.array_equal(V2, V1)
    code, err = cli(capsys, *base, "--out", again, "--quads", "216", "--relax", "-1")
    assert code == 2 and "argument --relax: must be >= 0" in err
