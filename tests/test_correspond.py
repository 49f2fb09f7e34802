"""Maps between two surfaces through one layout (issue 14, paper Section 7.6).

The reference pair is a sphere and an ellipsoid made by stretching it (axes 1.6 : 1 : 0.7), both
normalized: vertex ``i`` of one corresponds to vertex ``i`` of the other. A cube layout on the
sphere is carried to the ellipsoid (landmarks at the six poles) and the map's error is the
distance between the image of vertex ``i`` and vertex ``i`` (the surfaces have unit area).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from cli_helpers import cli

from evaluation.correspondence import geodesic_errors, vertex_points_of
from layoutopt import TriMesh
from layoutopt.correspond.align import align_surfaces
from layoutopt.correspond.common import check_pair, common_layout
from layoutopt.correspond.map import (
    PatchCoordinates,
    load_map_pair,
    map_pair,
    map_points,
    save_map_pair,
    vertex_points,
)
from layoutopt.correspond.transfer import co_segmentation, transfer_field
from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import LayoutError, LayoutoptError, MeshError
from layoutopt.io import write_mesh, write_ply
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, split_into_triangles
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.surface import shapes
from layoutopt.surface.points import SurfacePoints

STRETCH = np.array([1.6, 1.0, 0.7])
#: Bounds on the map error (distance to the true image, unit area, max / mean), measured 0.036 /
#: 0.017 for the initial embeddings (A warped onto B, then projected) and 0.053 / 0.020 after 60
#: iterations on each surface with B's corners held (0.055 / 0.020 without the hold): the six
#: patches are large, and inside them the harmonic maps of the sphere and the ellipsoid differ
#: from the stretch (docs/evaluation.md, "Non-isometric pairs"). The rigid projection measured
#: 0.117 / 0.070 at the start and 0.094 / 0.049 after the same iterations.
INITIAL_MAX, INITIAL_MEAN = 0.05, 0.025
OPTIMIZED_MAX, OPTIMIZED_MEAN = 0.08, 0.03


@pytest.fixture(scope="module")
def surfaces():
    V, F = shapes.icosphere(3)
    return TriMesh(V, F).normalized(), TriMesh(V * STRETCH, F).normalized()


def poles(mesh: TriMesh) -> np.ndarray:
    idx = [int(np.argmax(s * mesh.V[:, k])) for k in range(3) for s in (1, -1)]
    return np.array([idx, idx]).T


@pytest.fixture(scope="module")
def pairs(surfaces):
    sphere, ellipsoid = surfaces
    _, emb = embed_cage(sphere, *cube_cage(k=1, samples_per_arc=1, fit_to=sphere.V), False)
    cfg, none = OptimizerConfig(iterations=60), OptimizerConfig(iterations=0)
    start = common_layout(emb, ellipsoid, poles(sphere), none, none)
    return start, common_layout(emb, ellipsoid, poles(sphere), cfg, cfg)


def errors(pair, ellipsoid) -> np.ndarray:
    maps = map_pair(pair.a, pair.b)
    return np.linalg.norm(maps.vertices_ab.X - ellipsoid.V, axis=1)


@pytest.mark.slow
def test_map_error_against_the_known_stretch(pairs, surfaces):
    """The warp of A onto B places B's start close to the truth and keeps the optimized map
    closer than the rigid projection's, at the start and after optimizing."""
    sphere, ellipsoid = surfaces
    start, optimized = pairs
    e0, e1 = errors(start, ellipsoid), errors(optimized, ellipsoid)
    assert e0.max() < INITIAL_MAX and e0.mean() < INITIAL_MEAN
    assert e1.max() < OPTIMIZED_MAX and e1.mean() < OPTIMIZED_MEAN
    _, emb = embed_cage(sphere, *cube_cage(k=1, samples_per_arc=1, fit_to=sphere.V), False)
    cfg, none = OptimizerConfig(iterations=60), OptimizerConfig(iterations=0)
    rigid = [
        errors(common_layout(emb, ellipsoid, poles(sphere), c, c, rigid=True), ellipsoid)
        for c in (none, cfg)
    ]
    assert e0.mean() < 0.5 * rigid[0].mean() and e1.mean() < rigid[1].mean()


def test_images_lie_on_the_other_surface(pairs, surfaces):
    maps = map_pair(pairs[1].a, pairs[1].b)
    m = maps.vertices_ab
    np.testing.assert_allclose(m.points.positions(surfaces[1]), m.X, atol=1e-12)
    assert (m.points.bary >= 0).all()
    np.testing.assert_allclose(m.points.bary.sum(1), 1.0)
    assert ((m.st >= 0) & (m.st <= 1)).all()


def test_map_composed_with_its_inverse_is_the_identity(pairs, surfaces):
    sphere, ellipsoid = surfaces
    ca, cb = PatchCoordinates(pairs[1].a), PatchCoordinates(pairs[1].b)
    forth = map_points(ca, cb, vertex_points(sphere))
    back = map_points(cb, ca, forth.points)
    np.testing.assert_allclose(back.X, sphere.V, atol=1e-9)
    # and from the other side, starting at B's vertices
    forth = map_points(cb, ca, vertex_points(ellipsoid))
    back = map_points(ca, cb, forth.points)
    np.testing.assert_allclose(back.X, ellipsoid.V, atol=1e-9)


def test_patch_coordinates_of_the_layout_corners(pairs):
    """Each corner node is the corner (0,0), (1,0), (1,1) or (0,1) of its patches' squares."""
    emb = pairs[1].a
    coords = PatchCoordinates(emb)
    corners = np.flatnonzero(emb.layout.is_corner)
    patch, st = coords.to_patch(emb.nodes[corners])
    assert np.all(np.minimum(st, 1 - st) < 1e-9)


def test_transfer_of_constant_and_linear_fields(pairs, surfaces, tmp_path):
    sphere, ellipsoid = surfaces
    maps = map_pair(pairs[1].a, pairs[1].b)
    save_map_pair(tmp_path / "maps.npz", maps)
    maps = load_map_pair(tmp_path / "maps.npz")
    ones = transfer_field(maps, np.full(sphere.num_vertices, 2.5))
    np.testing.assert_allclose(ones, 2.5, rtol=0, atol=1e-12)
    labels = transfer_field(maps, np.full(sphere.num_faces, 7))
    assert labels.dtype.kind == "i" and (labels == 7).all()
    # A per-vertex coordinate field is interpolated, not snapped: B -> A gives each vertex of A
    # the value at its image on B, within the map error of the true one.
    z = transfer_field(maps, ellipsoid.V[:, 2], direction="ba")
    assert np.abs(z - ellipsoid.V[:, 2]).max() < OPTIMIZED_MAX


def test_co_segmentation_agrees_with_the_known_correspondence(pairs, surfaces):
    sphere, ellipsoid = surfaces
    maps = map_pair(pairs[1].a, pairs[1].b)
    la, lb = co_segmentation(maps, sphere, k=6)
    assert set(np.unique(la)) == set(np.unique(lb)) == set(range(6))
    # the face lists are one: face j of B should get face j's label (measured: 0.93)
    assert (la == lb).mean() > 0.9


def test_transfer_refuses_a_field_of_the_wrong_length(pairs):
    maps = map_pair(pairs[0].a, pairs[0].b)
    with pytest.raises(LayoutoptError, match="the field has 5 entries"):
        transfer_field(maps, np.ones(5))


@pytest.mark.slow
def test_alignment_recovers_a_rotation():
    V, F = shapes.icosphere(3)
    A = TriMesh(V * [1.5, 1.0, 0.6], F).normalized()
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    B = TriMesh(A.V @ R.T, F).normalized()
    al = align_surfaces(A, B)
    # An ellipsoid is symmetric under the axis flips: any of those is a right answer.
    np.testing.assert_allclose(np.abs(al.apply(B.V)), np.abs(A.V), atol=2e-3)
    assert al.error < 1e-3


def test_alignment_from_a_given_rotation_refines_it():
    """ICP from the identity undoes most of a 0.2 rad turn of an ellipsoid (closest points slide
    slowly along a smooth surface: measured 0.183 rad after the fixed step count)."""
    V, F = shapes.icosphere(3)
    A = TriMesh(V * [1.5, 1.0, 0.6], F).normalized()
    c, s = np.cos(0.2), np.sin(0.2)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    B = TriMesh(A.V @ R.T, F).normalized()
    al = align_surfaces(A, B, rotation=np.eye(3))
    assert al.method == "given rotation + ICP"
    left = np.arccos(np.clip((np.trace(al.R @ R) - 1) / 2, -1, 1))  # angle of R_found R
    assert left < 0.03


def test_a_layout_with_triangle_patches_is_refused(surfaces):
    sphere = surfaces[0]
    Vc, polys = split_into_triangles(*cube_cage(fit_to=sphere.V))
    _, emb = embed_cage(sphere, Vc, polys, False)
    with pytest.raises(LayoutError, match="patch .* has 3 corners: .* needs a quad layout"):
        PatchCoordinates(emb)


def test_pair_of_different_genus_is_refused(surfaces):
    V, F = shapes.torus(20, 10)
    with pytest.raises(MeshError, match="genus 0 .* genus 1"):
        check_pair(surfaces[0], TriMesh(V, F).normalized())


def test_geodesic_errors_match_libigl_on_the_whole_mesh(surfaces):
    import igl

    mesh = surfaces[1]
    targets = np.array([0, 40, 300, 641])
    d = geodesic_errors(mesh, vertex_points_of(mesh, np.full(4, 5)), targets)
    full = igl.exact_geodesic(mesh.V, mesh.F, VS=np.array([5]), VT=targets)
    np.testing.assert_allclose(d, full, rtol=1e-12)
    # a point inside face 17: the reference inserts it into the whole mesh
    pts = SurfacePoints(np.full(4, 17), np.tile([0.2, 0.3, 0.5], (4, 1)))
    d = geodesic_errors(mesh, pts, targets)
    a, b, c = mesh.F[17]
    n = mesh.num_vertices
    F = np.vstack([np.delete(mesh.F, 17, axis=0), [[a, b, n], [b, c, n], [c, a, n]]])
    V = np.vstack([mesh.V, pts.positions(mesh)[:1]])
    full = igl.exact_geodesic(V, F, VS=np.array([n]), VT=targets)
    np.testing.assert_allclose(d, full, rtol=1e-12)


def test_write_ply_face_colors(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    V, F = shapes.icosphere(1)
    rgb = np.arange(3 * len(F), dtype=np.uint8).reshape(-1, 3)
    write_ply(tmp_path / "m.ply", V, F, face_colors=rgb)
    m = trimesh.load(tmp_path / "m.ply", process=False)
    np.testing.assert_array_equal(m.faces, F)
    np.testing.assert_allclose(m.vertices, V)
    np.testing.assert_array_equal(m.visual.face_colors[:, :3], rgb)


# ---------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("correspond")
    V, F = shapes.icosphere(2)
    write_mesh(d / "sphere.obj", V, F)
    write_mesh(d / "ellipsoid.obj", V * STRETCH, F)
    write_mesh(d / "torus.obj", *shapes.torus(20, 10))
    save_cage(d / "cube.obj", *cube_cage(k=1, samples_per_arc=1, fit_to=V))
    idx = poles(TriMesh(V, F))[:, 0]
    (d / "poles.csv").write_text("# A, B\n" + "".join(f"{i}, {i}\n" for i in idx))
    (d / "bad.csv").write_text("0, 0\n1, 1\n2, 9999\n")
    return d


def correspond(files, out, mesh_b="ellipsoid.obj", *extra):
    return (
        "correspond",
        "--mesh-a",
        files / "sphere.obj",
        "--mesh-b",
        files / mesh_b,
        "--layout",
        files / "cube.obj",
        "--out",
        out,
        "--iterations",
        0,
        "--no-picture",
        *extra,
    )


def test_cli_correspond_then_transfer(files, tmp_path, capsys):
    out = tmp_path / "run"
    code, err = cli(
        capsys, *correspond(files, out, "ellipsoid.obj", "--landmarks", files / "poles.csv")
    )
    assert code == 0, err
    for name in ("embedding_a.json", "embedding_b.json", "maps.npz", "labels_b.npy"):
        assert (out / name).is_file()
    assert (out / "segmentation_b.ply").stat().st_size > 0
    np.save(tmp_path / "f.npy", np.full(162, 4.0))
    code, err = cli(
        capsys, "transfer", "--map", out, "--field", tmp_path / "f.npy", "--out", tmp_path / "g.npy"
    )
    assert code == 0, err
    np.testing.assert_allclose(np.load(tmp_path / "g.npy"), 4.0)
    code, err = cli(
        capsys,
        "transfer",
        "--map",
        out,
        "--field",
        tmp_path / "f.npy",
        "--out",
        tmp_path / "h.npy",
        "--on",
        "faces",
    )
    assert code == 2 and err.count("\n") == 1 and "the source surface 320 faces" in err


@pytest.mark.parametrize(
    "mesh_b, extra, message",
    [
        ("torus.obj", (), "genus 0 and .* genus 1: one layout cannot be embedded on both"),
        (
            "ellipsoid.obj",
            ("--landmarks", "bad.csv"),
            "landmark 2: vertex 9999 is outside surface B",
        ),
        ("ellipsoid.obj", ("--landmarks", "missing.csv"), "landmark file not found"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(files, tmp_path, capsys, mesh_b, extra, message):
    extra = [files / e if e.endswith(".csv") else e for e in extra]
    code, err = cli(capsys, *correspond(files, tmp_path / "out", mesh_b, *extra))
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("layoutopt: error: ")
    assert re.search(message, err), err
