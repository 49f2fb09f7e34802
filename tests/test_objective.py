"""Objective: the exact gradient of the whole chain (nodes -> paths -> overlay -> energy)
against central finite differences of *moved* embeddings, where the combinatorics stay put."""

import numpy as np
import pytest
from gradient_checks import central_difference

from layoutopt import load_mesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.errors import EmbeddingError
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.remesh import isotropic_remesh

H = 1e-6


def same_combinatorics(a, b) -> bool:
    pa, pb = a.paths, b.paths
    oa, ob = build_overlay(a), build_overlay(b)
    return (
        np.array_equal(a.nodes.face, b.nodes.face)
        and np.array_equal(pa.edges, pb.edges)
        and np.array_equal(pa.vertex, pb.vertex)
        and np.array_equal(oa.F, ob.F)
        and np.array_equal(oa.vkind, ob.vkind)
    )


def axis_difference(obj, emb, i, j, h):
    """Central difference of the energy along node ``i``'s tangent axis ``j``, or None when the
    move changes the combinatorics (then the energy is not the same smooth function)."""
    return central_difference(
        obj,
        emb,
        i,
        np.eye(2)[j],
        h,
        accept=lambda plus, minus: same_combinatorics(emb, plus) and same_combinatorics(emb, minus),
    )


def check_gradient(emb, weights, nodes, min_checked, hold=None):
    """Exact gradient vs central differences at h = 1e-6, Richardson-extrapolated with h / 2:
    nodes near slivers make the energy strongly curved, and the O(h^2) term of a plain central
    difference would dominate the comparison there. The gate is 1e-5 relative, plus the round-off
    floor of a difference quotient (ten ulps of the energy over the step)."""
    obj = Objective(emb.mesh, weights, hold=hold)
    ev = obj.evaluate(emb)
    assert ev.valid, ev.reason
    floor = 10 * np.finfo(float).eps * abs(ev.energy) / (H / 2)
    checked = 0
    for i in nodes:
        for j in range(2):
            fd1 = axis_difference(obj, emb, i, j, H)
            fd2 = axis_difference(obj, emb, i, j, H / 2)
            if fd1 is None or fd2 is None:
                continue
            fd = (4 * fd2 - fd1) / 3
            g = ev.grad[i, j]
            assert abs(fd - g) <= 1e-5 * max(abs(g), abs(fd)) + floor, (i, j, fd, g)
            checked += 1
    assert checked >= min_checked


def test_gradient_perturbed_cube_on_sphere(sphere_cube):
    _, emb = sphere_cube
    check_gradient(emb, ObjectiveWeights(), range(emb.layout.num_nodes), 10)


def test_gradient_torus_grid_with_alignment(torus_grid):
    _, emb = torus_grid
    nodes = np.random.default_rng(0).choice(emb.layout.num_nodes, 15, replace=False)
    check_gradient(emb, ObjectiveWeights(w_align=0.1), nodes, 8)


@pytest.mark.slow
def test_gradient_quadriflow_layout_on_bunny():
    import pymeshlab  # noqa: F401  (the bunny ships with it)

    bunny = load_mesh(shapes.bundled_bunny_path(), normalize=False)
    V, F = isotropic_remesh(bunny.V, bunny.F, target_faces=6000)
    mesh = TriMesh(V, F)
    mesh = mesh.normalized()
    Vc, polys = quadriflow_cage(mesh.V, mesh.F, 150)
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    nodes = np.random.default_rng(1).choice(emb.layout.num_nodes, 12, replace=False)
    check_gradient(emb, ObjectiveWeights(), nodes, 8)


def test_hencky_gradient(sphere_cube):
    _, emb = sphere_cube
    check_gradient(emb, ObjectiveWeights(kind="hencky"), range(0, emb.layout.num_nodes, 2), 5)


def test_public_distortion_api(sphere_cube):
    from layoutopt.energy import embedding_distortion

    layout, emb = sphere_cube
    value, grad = embedding_distortion(emb.mesh, layout, emb)
    ev = Objective(emb.mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(emb)
    assert value == ev.energy == ev.terms["dist"] and grad.shape == (layout.num_nodes, 2)
    assert np.array_equal(grad, ev.grad)
    # the arguments must belong together
    other = TriMesh(emb.mesh.V, emb.mesh.F)
    with pytest.raises(EmbeddingError, match="not the embedding's mesh"):
        embedding_distortion(other, layout, emb)
