"""Transfer of embeddings between triangulations of one surface (paper Section 7.3): validity,
corners, energies, and homotopy classes kept where a fresh shortest path would change them.

Figures measured when these tests were written (w_align = 0): cube layout on a sphere, optimized
40 iterations on 3k faces then moved to 12k: distortion 1.288 -> 1.305; twisted 3 x 3 torus grid,
1.6k -> 9.2k faces: 5.82 -> 6.02 without samples; QuadriFlow layout on the genus-2 shape, 3k ->
11.5k faces: 1.2498 -> 1.2513.
"""

import numpy as np
import pytest

from layoutopt import TriMesh
from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.embedding.resample import resample
from layoutopt.embedding.transfer import transfer
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.errors import EmbeddingError, MeshError
from layoutopt.layout.init import quadriflow_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage, torus_grid_cage
from layoutopt.optimize.multires import remesh_level
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.transfer import transfer_valid
from layoutopt.surface import shapes

NO_ALIGN = ObjectiveWeights(w_align=0.0)


def distortion(emb: Embedding) -> float:
    ev = Objective(emb.mesh, NO_ALIGN).evaluate(emb, grad=False)
    assert ev.valid, ev.reason
    return ev.energy


def assert_same_corners(a: Embedding, b: Embedding, tol: float) -> None:
    """Same layout, every node within ``tol`` of its old position (the meshes' gap)."""
    assert a.layout.polygons == b.layout.polygons
    d = np.linalg.norm(a.node_positions() - b.node_positions(), axis=1)
    assert d.max() < tol, d.max()


@pytest.fixture(scope="module")
def sphere_levels():
    src = TriMesh(*shapes.icosphere(5), name="sphere").normalized()
    return remesh_level(src, 3000), remesh_level(src, 12000)


@pytest.mark.slow
def test_sphere_3k_to_12k(sphere_levels):
    coarse, fine = sphere_levels
    assert abs(coarse.num_faces - 3000) < 300 and abs(fine.num_faces - 12000) < 1200
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=coarse.V)
    _, emb = embed_cage(coarse, perturb_cage(Vc, polys, 0.3, seed=1), polys, transform=False)
    opt = Optimizer(emb, OptimizerConfig(iterations=40, weights=NO_ALIGN))
    opt.run()
    emb = opt.last.embedding
    moved = transfer_valid(emb, fine)
    assert moved.mesh is fine and build_overlay(moved).is_valid
    # nodes move by the gap between the two polyhedra (about 0.03 of a coarse edge here)
    assert_same_corners(emb, moved, 0.1 * coarse.mean_edge_length)
    # the geodesics shorten a little on the finer polyhedron; the distortion barely changes
    assert moved.paths.lengths.sum() == pytest.approx(emb.paths.lengths.sum(), rel=0.01)
    assert distortion(moved) == pytest.approx(distortion(emb), rel=0.03)


def twisted_torus_grid(n: int, m: int, twist: int, samples: int):
    """``torus_grid_cage(n, m)`` composed with the Dehn twist ``(u, v) -> (u, v + twist u)``:
    with ``twist == n`` every arc around the major circle also winds once around the tube."""
    P, polys = torus_grid_cage(n, m, samples_per_arc=samples)
    u = np.arctan2(P[:, 1], P[:, 0]) % (2 * np.pi)
    v = np.arctan2(P[:, 2], np.hypot(P[:, 0], P[:, 1]) - 1.0) + twist * u
    rho = 1.0 + 0.4 * np.cos(v)
    return np.stack([rho * np.cos(u), rho * np.sin(u), 0.4 * np.sin(v)], axis=1), polys


def windings(emb: Embedding) -> np.ndarray:
    """(A, 2) turns of each arc's polyline around the torus axis (u) and around the tube (v)."""
    out = []
    for a in range(emb.layout.num_arcs):
        X = emb.mesh.transform.invert(emb.arc_geometry(a)[0])
        u = np.unwrap(np.arctan2(X[:, 1], X[:, 0]))
        v = np.unwrap(np.arctan2(X[:, 2], np.hypot(X[:, 0], X[:, 1]) - 1.0))
        out.append((u[-1] - u[0], v[-1] - v[0]))
    return np.array(out) / (2 * np.pi)


def test_torus_arcs_keep_winding_once_around_the_tube():
    fine = TriMesh(*shapes.torus(96, 48), name="fine torus").normalized()
    Vc, Fc = shapes.torus(40, 20)
    coarse = TriMesh(fine.transform.apply(Vc), Fc, name="coarse torus", transform=fine.transform)
    P, polys = twisted_torus_grid(3, 3, twist=3, samples=11)
    _, sampled = embed_cage(coarse, fine.transform.apply(P), polys, transform=False)
    # one segment per arc: each segment of the arcs along the major circle winds once around the
    # tube, which a fresh shortest path between its ends does not
    emb = resample(sampled, spacing=100.0, min_segments=1)
    assert emb.layout.num_segments == emb.layout.num_arcs == 18
    assert build_overlay(emb).is_valid
    w0 = windings(emb)
    around = np.abs(w0[:, 0]) > 0.2
    assert around.sum() == 9
    assert np.allclose(np.abs(w0[around]), [1 / 3, 1], atol=0.01)
    assert np.allclose(np.abs(w0[~around]), [0, 1 / 3], atol=0.01)

    moved = transfer_valid(emb, fine)
    assert np.abs(windings(moved) - w0).max() < 0.01
    assert_same_corners(emb, moved, 0.25 * coarse.mean_edge_length)
    assert distortion(moved) == pytest.approx(distortion(emb), rel=0.05)
    # the check above can fail: fresh shortest paths between the same nodes unwind the arcs
    seg = moved.layout.segments
    fresh = moved.solver.shortest_paths(moved.nodes[seg[:, 0]], moved.nodes[seg[:, 1]])
    w_fresh = windings(Embedding(fine, moved.layout, moved.nodes, paths=fresh, solver=moved.solver))
    assert np.abs(w_fresh[around, 1]).max() < 0.05

    # with samples every 30 degrees the same holds, and the energy is closer still
    moved_s = transfer_valid(sampled, fine)
    assert np.abs(windings(moved_s) - windings(sampled)).max() < 0.01
    assert distortion(moved_s) == pytest.approx(distortion(sampled), rel=0.02)


@pytest.mark.slow
def test_genus2_quadriflow_layout_3k_to_12k():
    fine = TriMesh(*shapes.genus2(target_faces=12000), name="genus2").normalized()
    coarse = remesh_level(fine, 3000)
    assert coarse.genus == fine.genus == 2
    Vc, polys = quadriflow_cage(coarse.V, coarse.F, 200, seed=0, name="genus2")
    _, emb = embed_cage(coarse, Vc, polys, transform=False)
    assert build_overlay(emb).is_valid
    moved = transfer_valid(emb, fine)
    assert_same_corners(emb, moved, 0.25 * coarse.mean_edge_length)
    assert distortion(moved) == pytest.approx(distortion(emb), rel=0.01)


def test_an_invalid_result_names_the_crossing_arcs(sphere_levels):
    coarse, fine = sphere_levels
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=coarse.V)
    Vc[[0, 7]] = Vc[[7, 0]]  # scrambled corners tangle the arcs; the transfer keeps the tangle
    _, emb = embed_cage(coarse, Vc, polys, transform=False)
    assert build_overlay(emb).reason.startswith("arcs cross")
    with pytest.raises(EmbeddingError, match=r"^transfer to sphere at \d+ faces .*arcs cross: "
                       r"segments \d+ \(arc \d+\) and \d+ \(arc \d+\)") as err:  # fmt: skip
        transfer_valid(emb, fine)
    assert "\n" not in str(err.value)


def test_meshes_in_different_frames_are_refused(sphere_levels):
    coarse, fine = sphere_levels
    Vc, polys = cube_cage(k=1, fit_to=coarse.V)
    _, emb = embed_cage(coarse, Vc, polys, transform=False)
    raw = TriMesh(*shapes.icosphere(4, radius=3.0), name="raw sphere")  # not normalized
    with pytest.raises(MeshError, match=r"not one surface in one frame: areas 0\.99\d* and 11"):
        transfer(emb, raw)
    shifted = TriMesh(fine.V + [0.2, 0.0, 0.0], fine.F, name="shifted sphere")
    with pytest.raises(MeshError, match="area centroids 0.2 apart"):
        transfer(emb, shifted)
