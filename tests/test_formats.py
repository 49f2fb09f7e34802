"""Quad meshes and cages written by extension: OBJ, PLY and VTK open in pymeshlab, trimesh and
pyvista with the same counts and their patch ids; an unknown suffix is refused in one line
before any work."""

from __future__ import annotations

import numpy as np
import pymeshlab
import pytest
import pyvista as pv
import trimesh
from cli_helpers import cli

from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import LayoutoptError
from layoutopt.formats import polygon_mesh_format, write_polygon_mesh
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.quality import MEASURES, quad_quality
from layoutopt.quads.sizes import chord_sizes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.shapes import builtin


@pytest.fixture(scope="module")
def quads():
    """Quads extracted from a cube layout on the rounded cube (6 patches, 3 x 3 per patch)."""
    mesh = TriMesh(*builtin("rounded_cube"), name="rounded cube").normalized()
    _, emb = embed_cage(mesh, *cube_cage(1, fit_to=mesh.V), transform=False)
    return extract_quads(emb, chord_sizes(emb.layout, [3, 3, 3]))


def cell_types(grid) -> np.ndarray:
    """VTK's cell type of each cell (5 triangle, 9 quad)."""
    return np.asarray(grid.cast_to_unstructured_grid().celltypes)


def patch_partition(labels) -> set[frozenset]:
    """The faces grouped by label, whatever the labels' numbers."""
    labels = np.asarray(labels).ravel()
    return {frozenset(np.flatnonzero(labels == k).tolist()) for k in np.unique(labels)}


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_obj_and_ply_open_in_all_three_libraries_with_the_same_counts(quads, tmp_path, suffix):
    path = tmp_path / f"q{suffix}"
    quads.save(path)
    n, m = quads.num_vertices, quads.num_quads
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    # pymeshlab and trimesh triangulate polygons on loading: two triangles per quad
    assert (ms.current_mesh().vertex_number(), ms.current_mesh().face_number()) == (n, 2 * m)
    tm = trimesh.load(path, process=False, force="mesh")
    assert (len(tm.vertices), len(tm.faces)) == (n, 2 * m)
    grid = pv.read(path)
    assert (grid.n_points, grid.n_cells) == (n, m)
    assert set(cell_types(grid)) == {9}  # VTK_QUAD: quads stay quads
    if suffix == ".obj":
        # OBJ groups (g patch_<id>) come back as pyvista's GroupIds, in the file's face order
        order = np.argsort(quads.quad_patch, kind="stable")
        assert patch_partition(grid.cell_data["GroupIds"]) == patch_partition(
            quads.quad_patch[order]
        )
        assert "g patch_5" in path.read_text()
    else:
        raw = tm.metadata["_ply_raw"]["face"]["data"]
        np.testing.assert_array_equal(raw["patch"], quads.quad_patch)
        np.testing.assert_allclose(
            raw["scaled_jacobian"],
            quad_quality(quads.transform.invert(quads.V), quads.Q).scaled_jacobian,
        )


@pytest.mark.parametrize("suffix", [".vtk", ".vtu"])
def test_vtk_keeps_patch_ids_and_quality_as_cell_data(quads, tmp_path, suffix):
    """pyvista reads VTK (pymeshlab and trimesh read neither .vtk nor .vtu)."""
    path = tmp_path / f"q{suffix}"
    quads.save(path)
    grid = pv.read(path)
    assert (grid.n_points, grid.n_cells) == (quads.num_vertices, quads.num_quads)
    np.testing.assert_array_equal(grid.cell_data["patch"], quads.quad_patch)
    np.testing.assert_allclose(grid.points, quads.transform.invert(quads.V))
    q = quad_quality(quads.transform.invert(quads.V), quads.Q)
    for name in MEASURES:
        np.testing.assert_allclose(grid.cell_data[name], getattr(q, name))


def test_mixed_polygons_as_ply(tmp_path):
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]], dtype=float)
    faces = [[0, 1, 2, 3], [1, 4, 2]]
    write_polygon_mesh(tmp_path / "m.ply", V, faces, patch=np.array([7, 2]))
    grid = pv.read(tmp_path / "m.ply")
    assert sorted(cell_types(grid)) == [5, 9]  # a triangle and a quad
    # trimesh reads face properties only where all faces have one size (its reader's limit)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(tmp_path / "m.ply"))
    assert (ms.current_mesh().vertex_number(), ms.current_mesh().face_number()) == (5, 3)


def test_an_unknown_suffix_is_refused_in_one_line():
    with pytest.raises(LayoutoptError, match=r"q\.stl: unknown quad mesh format '\.stl'"):
        polygon_mesh_format("q.stl", "quad mesh")
    assert polygon_mesh_format("L.JSON", "layout", also=(".json",)) == ".json"


@pytest.mark.parametrize(
    "command",
    [
        ["quads", "--embedding", "none.json", "--quads", "10", "--out", "{out}/q.stl"],
        ["layout", "--method", "cube", "--out", "{out}/L.stl"],
    ],
)
def test_the_cli_refuses_an_unknown_suffix_before_reading_anything(capsys, tmp_path, command):
    # the mesh does not exist: the suffix is checked first, so that is not the error reported
    args = [a.format(out=tmp_path) for a in command] + ["--mesh", str(tmp_path / "none.obj")]
    code, err = cli(capsys, *args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "unknown" in err and "'.stl'" in err
    assert list(tmp_path.iterdir()) == []


def test_layout_writes_a_cage_as_vtk_with_one_patch_id_per_face(capsys, tmp_path):
    mesh = tmp_path / "cube.obj"
    trimesh.Trimesh(*builtin("rounded_cube")).export(mesh)
    out = tmp_path / "L.vtk"
    code, _ = cli(capsys, "layout", "--mesh", mesh, "--method", "cube", "--out", out)
    assert code == 0
    cage = pv.read(out)
    assert (cage.n_points, cage.n_cells) == (8, 6)  # the cube's corners and sides
    np.testing.assert_array_equal(cage.cell_data["patch"], np.arange(6))
