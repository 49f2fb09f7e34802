"""Repair of invalid initial embeddings (paper Section 7.1 "Noise", Appendix C): valid results with
the same corners, cyclic orders measured independently of the overlay, paths reproduced by the
piecewise geodesics, thinning, the optimizer taking over, the command line."""

import json

import numpy as np
import pytest

from layoutopt import TriMesh
from layoutopt.cli import main
from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.errors import LayoutError
from layoutopt.io import write_mesh
from layoutopt.layout.cage import cage_arcs, save_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage, torus_grid_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.initial import initial_embedding, thinned
from layoutopt.start.repair import arc_order, repair_embedding, route_arcs
from layoutopt.surface import shapes

#: A node spacing for the thinning tests (the optimizer's own default depends on the layout).
SPACING = 0.03


def measured_rotation(emb: Embedding, c: int) -> list[int]:
    """Segments at corner ``c`` counter-clockwise (seen from outside) by the direction of each
    path's first straight piece in the corner's face: the cyclic order, measured from geometry."""
    lay = emb.layout
    n = emb.mesh.face_normals[emb.nodes.face[c]]
    segs = [int(s) for s in lay.rotation[c]]
    dirs = []
    for s in segs:
        pts = emb.paths.path(s).points3d()
        if lay.segments[s][0] != c:
            pts = pts[::-1]
        d = pts[1] - pts[0]
        dirs.append(d - (d @ n) * n)
    e1 = dirs[0] / np.linalg.norm(dirs[0])
    e2 = np.cross(n, e1)
    angle = [np.arctan2(d @ e2, d @ e1) % (2 * np.pi) for d in dirs]
    order = [segs[i] for i in np.argsort(angle)]
    i = order.index(segs[0])
    return order[i:] + order[:i]


def broken_corners(emb: Embedding) -> list[int]:
    rot = emb.layout.rotation
    return [int(c) for c in rot if measured_rotation(emb, c) != [int(s) for s in rot[c]]]


def same_corners(a: Embedding, b: Embedding) -> bool:
    ca, cb = np.flatnonzero(a.layout.is_corner), np.flatnonzero(b.layout.is_corner)
    return np.array_equal(a.nodes.face[ca], b.nodes.face[cb]) and np.array_equal(
        a.nodes.bary[ca], b.nodes.bary[cb]
    )


@pytest.fixture(scope="module")
def noisy_sphere_cube():
    """A cube cage on a sphere with normal noise up to 1x the mean edge length (Figure 8's
    setup): its plain projection has crossing arcs."""
    V, F = shapes.icosphere(3)
    mesh = TriMesh(*shapes.noisy(V, F, 1.0, seed=0), name="noisy sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    return emb


def test_noisy_sphere_projection_is_repaired_and_optimizes(noisy_sphere_cube):
    emb = noisy_sphere_cube
    assert build_overlay(emb).reason.startswith("arcs cross")
    rep = repair_embedding(emb)
    assert build_overlay(rep).is_valid
    assert same_corners(emb, rep) and rep.layout.patches == emb.layout.patches
    assert broken_corners(rep) == []
    # the optimizer takes over from the thinned repair: every accepted iterate is valid and the
    # energy comes down
    start = initial_embedding(emb.mesh, emb)
    assert start.repaired and not start.projected_valid and "arcs cross" in start.projected_reason
    opt = Optimizer(start.valid_embedding(), OptimizerConfig(iterations=40))
    e0 = opt.last.evaluation.energy
    opt.run()
    assert opt.last.evaluation.energy < 0.8 * e0
    assert build_overlay(opt.last.embedding).is_valid


def test_dense_repair_reproduces_the_routed_paths(noisy_sphere_cube):
    routed = route_arcs(noisy_sphere_cube)
    rep, pieces = routed.embedding_with_pieces()
    assert (pieces[:, 2] - pieces[:, 1] == 1).all()  # a node at every path vertex
    # every point of every segment's geodesic lies on its routed edge, up to the nodes' push
    # off mesh edges (at most 3 NODE_MARGIN of a face's size: half a percent of an edge)
    tol = 5e-3 * rep.mesh.mean_edge_length
    for s, (a, i, j) in enumerate(pieces):
        A, B = routed.points[a][i], routed.points[a][j]
        X = rep.paths.path(s).points3d()
        w = np.clip((X - A) @ (B - A) / ((B - A) @ (B - A)), 0, 1)
        assert np.linalg.norm(A + w[:, None] * (B - A) - X, axis=1).max() < tol
    assert (rep.paths.vertex < 0).all()  # no vertex passages: paths avoid mesh vertices


def test_thinning_keeps_validity_and_drops_nodes(noisy_sphere_cube):
    routed = route_arcs(noisy_sphere_cube)
    dense = routed.embedding()
    for spacing in (SPACING, 0.12):
        thin = thinned(routed, spacing)
        assert build_overlay(thin).is_valid and same_corners(dense, thin)
        # a node goes only where the routed path between its neighbours is within the spacing,
        # and a geodesic is no longer than the path it shortens
        assert thin.paths.lengths.max() <= max(spacing, dense.paths.lengths.max()) + 1e-12
    assert thin.layout.num_nodes < 0.5 * dense.layout.num_nodes


def test_corner_rotated_past_its_neighbour_is_repaired():
    mesh = TriMesh(*shapes.icosphere(3), name="sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    arc = cage_arcs(polys, len(Vc))[0]
    c, n = int(arc[0]), int(arc[-1])
    X = Vc.copy()
    X[c] = Vc[n] + 0.4 * (Vc[n] - Vc[c])  # corner c moved along its arc, beyond corner n
    _, emb = embed_cage(mesh, X, polys, transform=False)
    assert not build_overlay(emb).is_valid
    assert sorted(broken_corners(emb)) == sorted([c, n])  # measured, not the overlay's word
    rep = repair_embedding(emb)
    assert build_overlay(rep).is_valid and same_corners(emb, rep)
    assert broken_corners(rep) == []


@pytest.mark.parametrize("seed", [1, 4])
def test_torus_grid_with_crossing_projection_is_repaired(seed):
    mesh = TriMesh(*shapes.torus(48, 24), name="torus").normalized()
    P, polys = torus_grid_cage(6, 3)
    X = mesh.transform.apply(perturb_cage(P, polys, 0.6, seed=seed))
    _, emb = embed_cage(mesh, X, polys, transform=False)
    assert build_overlay(emb).reason.startswith("arcs cross")
    rep = repair_embedding(emb)
    assert build_overlay(rep).is_valid and same_corners(emb, rep)


def test_arc_order_is_tree_then_generators_then_cotree():
    for (V, F), (Vc, polys), genus in [
        (shapes.icosphere(2), cube_cage(k=2), 0),
        (shapes.torus(24, 12), torus_grid_cage(4, 3), 1),
    ]:
        _, emb = embed_cage(TriMesh(V, F), Vc, polys, transform=False)
        lay = emb.layout
        lengths = np.bincount(lay.segment_arc, weights=emb.paths.lengths)
        tree, generators, cotree = arc_order(lay, lengths)
        assert sorted(tree + generators + cotree) == list(range(lay.num_arcs))
        assert len(tree) == lay.num_corners - 1 and len(cotree) == lay.num_patches - 1
        assert len(generators) == 2 * genus
        # the tree connects every corner without a cycle
        root = {int(c): int(c) for c in np.flatnonzero(lay.is_corner)}
        for a in tree:
            u, v = _find(root, int(lay.arcs[a][0])), _find(root, int(lay.arcs[a][-1]))
            assert u != v
            root[u] = v
        assert lengths[tree].tolist() == sorted(lengths[tree].tolist())


def _find(root: dict, x: int) -> int:
    while root[x] != x:
        x = root[x]
    return x


def test_genus_mismatch_is_still_a_one_line_error(tmp_path, capsys):
    V, F = shapes.icosphere(3)
    write_mesh(tmp_path / "sphere.obj", V, F)
    save_cage(tmp_path / "torus.obj", *torus_grid_cage(4, 3))
    mesh = TriMesh(V, F)
    with pytest.raises(LayoutError, match="layout genus 1 differs from the surface's genus 0"):
        embed_cage(mesh, *torus_grid_cage(4, 3), transform=True)
    args = ["--mesh", str(tmp_path / "sphere.obj"), "--layout", str(tmp_path / "torus.obj")]
    assert main(["optimize", *args, "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "genus 1 differs" in err and err.count("\n") == 1
    assert not (tmp_path / "run" / "optimized.json").exists()


def test_check_reports_the_repair(tmp_path, capsys):
    V, F = shapes.icosphere(3, radius=2.0)
    write_mesh(tmp_path / "sphere.obj", V, F)
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=V)
    save_cage(tmp_path / "cube.obj", Vc, polys)
    Vc = Vc.copy()
    Vc[[0, 7]] = Vc[[7, 0]]  # scrambled corners: crossing arcs
    save_cage(tmp_path / "bad.obj", Vc, polys)
    base = ["check", "--mesh", str(tmp_path / "sphere.obj"), "--layout"]
    assert main([*base, str(tmp_path / "bad.obj")]) == 0
    out = capsys.readouterr().out
    assert "initial embedding: invalid: arcs cross" in out
    assert "repair: succeeded" in out and "optimize starts from it" in out
    assert main([*base, str(tmp_path / "bad.obj"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert not rep["embedding"]["valid"]
    assert rep["repair"]["needed"] and rep["repair"]["succeeded"] and rep["repair"]["nodes"] > 8
    assert main([*base, str(tmp_path / "cube.obj")]) == 0
    assert "repair: not needed" in capsys.readouterr().out
