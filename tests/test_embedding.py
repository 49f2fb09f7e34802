"""Embedding state: cage projection, counts, exact JSON round trip, moves, error messages."""

import json

import numpy as np
import pytest

from layoutopt import Embedding, TriMesh, load_layout
from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, torus_grid_cage
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface import shapes


def test_cube_cage_on_a_sphere(sphere_mesh):
    Vc, polys = cube_cage(k=1, fit_to=sphere_mesh.V)
    layout, emb = embed_cage(sphere_mesh, Vc, polys, transform=False)
    assert (layout.num_corners, layout.num_arcs, layout.num_patches, layout.genus) == (8, 12, 6, 0)
    # nodes are on the surface, near the cage vertices' closest points
    P = emb.node_positions()
    assert np.allclose(np.linalg.norm(P, axis=1), np.linalg.norm(P, axis=1).mean(), rtol=0.02)
    assert build_overlay(emb).is_valid


def test_cage_file_in_original_coordinates_is_normalized_with_the_mesh(tmp_path):
    V, F = shapes.icosphere(3, radius=7.0)
    V = V + [10.0, 0.0, -3.0]
    write_mesh(tmp_path / "s.obj", V, F)
    Vc, polys = cube_cage(k=1, fit_to=V)
    save_cage(tmp_path / "c.obj", Vc, polys)
    import layoutopt

    mesh = layoutopt.load_mesh(tmp_path / "s.obj")
    layout, emb = load_layout(tmp_path / "c.obj", mesh)
    assert mesh.total_area == pytest.approx(1.0)
    assert layout.num_patches == 6 and build_overlay(emb).is_valid


def test_reversed_cage_is_reoriented(sphere_mesh):
    Vc, polys = cube_cage(k=1, fit_to=sphere_mesh.V)
    layout, emb = embed_cage(sphere_mesh, Vc, [p[::-1] for p in polys], transform=False)
    assert build_overlay(emb).is_valid, build_overlay(emb).reason


def test_json_round_trip_is_exact(tmp_path, sphere_cube):
    _, emb = sphere_cube
    emb.save(tmp_path / "e.json")
    back = Embedding.load(tmp_path / "e.json", emb.mesh)
    assert np.array_equal(back.nodes.face, emb.nodes.face)
    assert np.array_equal(back.nodes.bary, emb.nodes.bary)
    assert back.layout.polygons == emb.layout.polygons
    for s0, s1 in zip(back.sleeves, emb.sleeves):
        assert np.array_equal(s0, s1)
    assert np.array_equal(back.paths.t, emb.paths.t)
    assert back.to_dict() == emb.to_dict()


def test_json_errors_name_the_problem(tmp_path, sphere_cube, sphere_mesh):
    _, emb = sphere_cube
    with pytest.raises(EmbeddingError, match="not found"):
        Embedding.load(tmp_path / "none.json", sphere_mesh)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(EmbeddingError, match="not valid JSON"):
        Embedding.load(tmp_path / "bad.json", sphere_mesh)
    emb.save(tmp_path / "e.json")
    other = TriMesh(*shapes.icosphere(2))
    with pytest.raises(EmbeddingError, match="different mesh"):
        Embedding.load(tmp_path / "e.json", other)
    (tmp_path / "partial.json").write_text(
        json.dumps({"format": "layoutopt-embedding", "version": 1})
    )
    with pytest.raises(EmbeddingError, match="partial.json: malformed embedding"):
        Embedding.load(tmp_path / "partial.json", sphere_mesh)
    data = json.loads((tmp_path / "e.json").read_text())
    data["sleeves"][3] = data["sleeves"][3][:1] + data["sleeves"][5][-1:]
    (tmp_path / "broken.json").write_text(json.dumps(data))
    with pytest.raises(EmbeddingError, match="broken.json"):
        Embedding.load(tmp_path / "broken.json", sphere_mesh)


def test_surface_with_boundary_is_rejected():
    mesh = TriMesh(*shapes.plane(6, 6))
    Vc, polys = cube_cage(k=1, fit_to=np.vstack([mesh.V, mesh.V + [0, 0, 1]]))
    with pytest.raises(LayoutError, match="1 boundary loop"):
        embed_cage(mesh, Vc, polys, transform=False)


def test_genus_mismatch_is_rejected(sphere_mesh):
    Vc, polys = torus_grid_cage(4, 3)
    with pytest.raises(LayoutError, match="genus 1 differs from the surface's genus 0"):
        embed_cage(sphere_mesh, Vc, polys, transform=False)


def test_coincident_nodes_are_rejected(sphere_mesh):
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=sphere_mesh.V)
    Vc = Vc.copy()
    Vc[8] = Vc[0] * 1.0001  # a sample on top of its corner
    with pytest.raises(EmbeddingError, match="same surface point"):
        embed_cage(sphere_mesh, Vc, polys, transform=False)


def test_moved_transports_vectors_and_zero_move_is_identity(sphere_cube):
    _, emb = sphere_cube
    n = emb.layout.num_nodes
    same, carried = emb.moved_with_transport(np.zeros((n, 2)), np.ones((n, 2)))
    assert np.array_equal(same.nodes.face, emb.nodes.face)
    assert np.allclose(same.nodes.bary, emb.nodes.bary, atol=1e-15)
    assert np.allclose(carried, 1.0)
    d = 2e-3 * np.random.default_rng(0).normal(size=(n, 2))
    moved, carried = emb.moved_with_transport(d, d)
    # transport is a rotation: lengths are kept
    assert np.allclose(np.linalg.norm(carried, axis=1), np.linalg.norm(d, axis=1))
    step = np.linalg.norm(moved.node_positions() - emb.node_positions(), axis=1)
    assert np.allclose(step, np.linalg.norm(d, axis=1), rtol=0.05)
    with pytest.raises(EmbeddingError, match="finite"):
        emb.moved(np.full((n, 2), np.nan))
