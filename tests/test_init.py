"""Layout initialization: procedural cages, perturbation, cage checks and QuadriFlow cages."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from layoutopt import load_mesh
from layoutopt.errors import LayoutError
from layoutopt.layout.cage import cage_arcs, cage_deviation, check_cage
from layoutopt.layout.init import cube_cage, perturb_cage, quadriflow_cage, torus_grid_cage
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.remesh import isotropic_remesh


def polygon_counts(num_vertices, polys):
    """V, E, F and per-vertex valence counted directly from the polygons."""
    edges = {tuple(sorted(e)) for p in polys for e in zip(p, p[1:] + p[:1])}
    valence = np.bincount(np.array(sorted(edges)).ravel(), minlength=num_vertices)
    return num_vertices, len(edges), len(polys), valence


def newell_normal(P):
    """Area vector of a closed polygon (k, 3)."""
    return 0.5 * np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)


# ---------------------------------------------------------------- cube
def test_cube_cage_single_patch_per_side():
    Vc, polys = cube_cage()
    V, E, F, valence = polygon_counts(len(Vc), polys)
    assert (V, E, F) == (8, 12, 6)
    assert V - E + F == 2
    assert (valence == 3).all()
    assert all(len(p) == 4 for p in polys)
    stats = check_cage(Vc, polys, genus=0)
    assert stats["corners"] == 8 and stats["arcs"] == 12 and stats["samples"] == 0
    np.testing.assert_allclose(np.abs(Vc), 1.0)


def test_cube_cage_k3():
    Vc, polys = cube_cage(k=3)
    V, E, F, valence = polygon_counts(len(Vc), polys)
    assert F == 54
    assert V - E + F == 2
    assert np.bincount(valence).tolist()[3:] == [8, V - 8]
    assert check_cage(Vc, polys, genus=0)["arcs"] == E


def test_cube_cage_patches_face_outward():
    Vc, polys = cube_cage(k=2, samples_per_arc=1)
    for p in polys:
        P = Vc[p]
        assert np.dot(newell_normal(P), P.mean(axis=0)) > 0


def test_cube_cage_samples_per_arc():
    s = 3
    Vc, polys = cube_cage(k=1, samples_per_arc=s)
    V, E, F, valence = polygon_counts(len(Vc), polys)
    assert V - E + F == 2
    assert (valence == 3).sum() == 8
    assert (valence == 2).sum() == 12 * s
    assert all(len(p) == 4 * (s + 1) for p in polys)
    arcs = cage_arcs(polys, len(Vc))
    assert len(arcs) == 12
    for a in arcs:
        assert len(a) == s + 2
        # Samples are evenly spaced on the straight cube edge.
        steps = np.linalg.norm(np.diff(Vc[a], axis=0), axis=1)
        np.testing.assert_allclose(steps, 2.0 / (s + 1))


def test_cube_cage_fit_to_bounding_box():
    V, _ = shapes.rounded_cube(8, half_size=0.7)
    V = V * [1.0, 2.0, 0.5] + [3.0, -1.0, 2.0]
    Vc, _ = cube_cage(k=2, fit_to=V)
    np.testing.assert_allclose(Vc.min(axis=0), V.min(axis=0))
    np.testing.assert_allclose(Vc.max(axis=0), V.max(axis=0))


def test_cage_deviation_of_box_around_sphere():
    V, F = shapes.icosphere(3)
    Vc, polys = cube_cage(k=2, fit_to=V)
    # Every sphere vertex is inside the fitted box: its distance to the cage is the distance to
    # the nearest box side.
    lo, hi = V.min(axis=0), V.max(axis=0)
    expected = np.minimum(hi - V, V - lo).min(axis=1).max() / np.linalg.norm(hi - lo)
    assert cage_deviation(V, F, Vc, polys) == pytest.approx(expected, rel=1e-9)


# ---------------------------------------------------------------- torus
def test_torus_grid_cage_matches_torus():
    R, r, n, m = 1.3, 0.5, 6, 4
    Vc, polys = torus_grid_cage(n, m, R, r, samples_per_arc=2)
    V, E, F, valence = polygon_counts(len(Vc), polys)
    assert F == n * m
    assert V - E + F == 0
    assert (valence == 4).sum() == n * m
    assert check_cage(Vc, polys, genus=1)["arcs"] == 2 * n * m
    # Points lie on the torus and patches face away from the tube's core circle.
    rho = np.hypot(Vc[:, 0], Vc[:, 1])
    np.testing.assert_allclose(np.hypot(rho - R, Vc[:, 2]), r)
    for p in polys:
        P = Vc[p]
        c = P.mean(axis=0)
        core = R * np.array([c[0], c[1], 0.0]) / np.hypot(c[0], c[1])
        assert np.dot(newell_normal(P), c - core) > 0


def test_torus_grid_cage_fits_torus_mesh():
    V, F = shapes.torus()
    Vc, polys = torus_grid_cage(8, 4)
    d2, _, _ = igl.point_mesh_squared_distance(Vc, V, F)
    assert np.sqrt(d2).max() < 0.02
    assert check_cage(Vc, polys, genus=TriMesh(V, F).genus)["genus"] == 1


def test_torus_grid_cage_needs_simple_graph():
    with pytest.raises(LayoutError):
        torus_grid_cage(2, 4)


# ---------------------------------------------------------------- perturbation
def test_perturb_cage_moves_corners_and_carries_samples():
    Vc, polys = cube_cage(k=2, samples_per_arc=3)
    amount = 0.4
    Vp = perturb_cage(Vc, polys, amount, seed=3)
    arcs = cage_arcs(polys, len(Vc))
    chord = np.mean([np.linalg.norm(Vc[a[-1]] - Vc[a[0]]) for a in arcs])
    D = Vp - Vc
    corners = np.unique([a[i] for a in arcs for i in (0, -1)])
    lengths = np.linalg.norm(D[corners], axis=1)
    assert lengths.max() <= amount * chord + 1e-12
    assert lengths.min() > 0
    for a in arcs:
        # Samples of a straight, evenly sampled arc move by the linear blend of the end moves.
        t = np.linspace(0.0, 1.0, len(a))[:, None]
        np.testing.assert_allclose(D[a], (1 - t) * D[a[0]] + t * D[a[-1]], atol=1e-12)
    np.testing.assert_array_equal(perturb_cage(Vc, polys, amount, seed=3), Vp)
    np.testing.assert_array_equal(perturb_cage(Vc, polys, 0.0), Vc)


# ---------------------------------------------------------------- cage checks
def test_check_cage_rejects_inconsistent_orientation():
    Vc, polys = cube_cage()
    polys[2] = polys[2][::-1]
    with pytest.raises(LayoutError, match="same direction"):
        check_cage(Vc, polys)


def test_check_cage_rejects_open_cage():
    Vc, polys = cube_cage()
    with pytest.raises(LayoutError, match="closed"):
        check_cage(Vc, polys[:-1])


def test_check_cage_rejects_unused_vertex_and_bad_polygon():
    Vc, polys = cube_cage()
    with pytest.raises(LayoutError, match="belongs to no patch"):
        check_cage(np.vstack([Vc, [[5.0, 5.0, 5.0]]]), polys)
    with pytest.raises(LayoutError, match="visits a node twice"):
        check_cage(Vc, [*polys[:-1], [0, 1, 0, 2]])


def test_check_cage_rejects_components_and_pinched_vertex():
    Vc, polys = cube_cage()
    n = len(Vc)
    two = [*polys, *([v + n for v in p] for p in polys)]
    with pytest.raises(LayoutError, match="not connected"):
        check_cage(np.vstack([Vc, Vc + 3.0]), two)
    # Glue the second cube's vertex 0 onto the first's: one vertex, two fans of patches.
    glued = [*polys, *([0 if v == 0 else v + n - 1 for v in p] for p in polys)]
    Vg = np.vstack([Vc, np.delete(Vc, 0, axis=0) + 2.0])
    with pytest.raises(LayoutError, match="non-manifold"):
        check_cage(Vg, glued)


def test_check_cage_genus_mismatch_and_cornerless_loop():
    Vc, polys = cube_cage()
    with pytest.raises(LayoutError, match="genus 0"):
        check_cage(Vc, polys, genus=1)
    # Two patches glued along one loop: every vertex has valence 2, so no arc has a corner.
    ring = np.stack([np.cos(np.arange(5)), np.sin(np.arange(5)), np.zeros(5)], axis=1)
    with pytest.raises(LayoutError, match="no corner"):
        check_cage(ring, [[0, 1, 2, 3, 4], [4, 3, 2, 1, 0]])


# ---------------------------------------------------------------- QuadriFlow
@pytest.fixture(scope="module")
def bunny6k():
    mesh = load_mesh(shapes.bundled_bunny_path())
    return isotropic_remesh(mesh.V, mesh.F, target_faces=6000)


def test_quadriflow_cage_on_bunny(bunny6k):
    V, F = bunny6k
    target = 150
    Vc, polys = quadriflow_cage(V, F, target, seed=0)
    # After the request correction QuadriFlow lands within about 15% of the target.
    assert abs(len(polys) - target) <= 0.15 * target
    assert all(len(p) == 4 for p in polys)
    nv, ne, nf, valence = polygon_counts(len(Vc), polys)
    assert nv - ne + nf == 2
    assert valence.min() >= 3
    assert check_cage(Vc, polys, genus=0)["faces"] == len(polys)
    # Same coordinates as the surface, and patches oriented like it.
    diag = np.linalg.norm(V.max(0) - V.min(0))
    d2, _, _ = igl.point_mesh_squared_distance(Vc, V, F)
    assert np.sqrt(d2).max() < 0.05 * diag
    C = np.array([Vc[p].mean(axis=0) for p in polys])
    _, face, _ = igl.point_mesh_squared_distance(C, V, F)
    normals = TriMesh(V, F).face_normals[face]
    agree = np.mean([np.dot(newell_normal(Vc[p]), nrm) > 0 for p, nrm in zip(polys, normals)])
    assert agree > 0.95


def test_quadriflow_cage_hugs_a_sphere():
    V, F = shapes.icosphere(4)
    Vc, polys = quadriflow_cage(V, F, 150)
    # No feature is skipped: the cage stays within a few percent of the surface.
    assert cage_deviation(V, F, Vc, polys) < 0.03


@pytest.mark.parametrize(("name", "genus"), [("torus", 1), ("genus2", 2)])
def test_quadriflow_cage_keeps_genus(name, genus):
    V, F = shapes.builtin(name)
    Vc, polys = quadriflow_cage(V, F, 120, seed=1)
    assert check_cage(Vc, polys, genus=genus)["samples"] == 0
    nv, ne, nf, _ = polygon_counts(len(Vc), polys)
    assert nv - ne + nf == 2 - 2 * genus


def test_quadriflow_cage_deterministic():
    V, F = shapes.builtin("torus")
    a = quadriflow_cage(V, F, 100, seed=4)
    b = quadriflow_cage(V, F, 100, seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]


def test_quadriflow_cage_rejects_open_surface_and_tiny_target():
    V, F = shapes.plane(8, 8)
    with pytest.raises(LayoutError, match="closed surface"):
        quadriflow_cage(V, F, 50)
    V, F = shapes.icosphere(2)
    with pytest.raises(LayoutError, match="at least 6"):
        quadriflow_cage(V, F, 2)


def test_quadriflow_cage_reports_failures(monkeypatch):
    from pyQuadriFlow import pyQuadriFlow

    V, F = shapes.icosphere(3)

    def crash(*args):
        raise Exception("QuadriFlow internal error: simulated")

    monkeypatch.setattr(pyQuadriFlow, "pyquadriflow", crash)
    with pytest.raises(LayoutError, match="QuadriFlow failed"):
        quadriflow_cage(V, F, 50, max_runs=2)

    # A quad mesh of the wrong topology (a torus grid for a sphere) is rejected, not returned.
    Vt, polys = torus_grid_cage(4, 4)
    monkeypatch.setattr(
        pyQuadriFlow, "pyquadriflow", lambda *a: {"vertices": Vt.tolist(), "faces": polys}
    )
    with pytest.raises(LayoutError, match="genus 1"):
        quadriflow_cage(V, F, 16, max_runs=2)
