"""Open meshes as they come (issue 23): closed built-in shapes cut by planes at random heights,
with the ear triangles (and pinched boundary vertices) such cuts leave; the working mesh that
``load_mesh`` splits them into, its record, and open cages that start and optimize on it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from test_boundary import optimized_watching_the_boundary

from layoutopt.cli import main
from layoutopt.correspond.map import map_pair
from layoutopt.correspond.transfer import transfer_field
from layoutopt.embedding.embedding import load_layout
from layoutopt.errors import MeshError
from layoutopt.io import write_obj
from layoutopt.optimize.multires import remesh_level
from layoutopt.start.initial import initial_embedding
from layoutopt.surface import shapes
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.points import SurfacePoints
from layoutopt.surface.split import split_boundary

#: (shape, seed, number of cutting planes): one plane leaves a disk, two parallel ones a band.
CUTS = [("sphere", 0, 1), ("sphere", 3, 1), ("rounded_cube", 1, 1), ("sphere", 2, 2)]


def frame(normal: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal rows ``e1, e2, normal``."""
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1), normal])


def cut(shape: str, seed: int, planes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """The built-in ``shape`` (centred, unit radius) without the faces whose centroid lies above
    a plane of random normal and height (or outside two parallel ones); the frame and heights."""
    V, F = shapes.builtin(shape)
    V = V - V.mean(0)
    V = V / np.linalg.norm(V, axis=1).max()
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=3)
    R = frame(normal / np.linalg.norm(normal))
    d = V[F].mean(axis=1) @ R[2]
    heights = sorted(rng.uniform(-0.5, 0.5, planes)) if planes == 2 else [rng.uniform(-0.3, 0.6)]
    if planes == 2 and heights[1] - heights[0] < 0.4:
        heights = [heights[0], heights[0] + 0.4]
    keep = d < heights[-1] if planes == 1 else (d > heights[0]) & (d < heights[1])
    used, Fk = np.unique(F[keep], return_inverse=True)
    return V[used], Fk.reshape(-1, 3), R, heights


def radial(mesh_V: np.ndarray, mesh_F: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Points of the star-shaped surface along the unit directions ``U``: the plane of the face
    whose centroid direction is nearest, along each ray (a cage slightly off the surface is
    what a user gives; the projection snaps it)."""
    C = mesh_V[mesh_F].mean(axis=1)
    N = np.cross(mesh_V[mesh_F[:, 1]] - C, mesh_V[mesh_F[:, 2]] - C)
    f = np.argmax(U @ (C / np.linalg.norm(C, axis=1, keepdims=True)).T, axis=1)
    t = np.einsum("ij,ij->i", C[f], N[f]) / np.einsum("ij,ij->i", U, N[f])
    return U * t[:, None]


def open_cage(V, F, R, heights, n=2) -> tuple[np.ndarray, list[list[int]]]:
    """An ``n x n`` grid on a cap (one height: the elliptic square-to-disk map, the disk onto the
    sphere's cap below the plane, like ``hemisphere_grid_cage``) or a ``4 n x 1`` band (two),
    on the surface along rays from the centre."""
    if len(heights) == 1:
        ids = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
        polys = [
            [int(ids[i, j]), int(ids[i + 1, j]), int(ids[i + 1, j + 1]), int(ids[i, j + 1])]
            for i in range(n)
            for j in range(n)
        ]
        X, Y = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1), indexing="ij")
        x, y = (X * np.sqrt(1 - Y**2 / 2)).ravel(), (Y * np.sqrt(1 - X**2 / 2)).ravel()
        r = np.hypot(x, y)
        alpha = np.arccos(-heights[0]) * np.minimum(r, 1.0)  # from the pole below the plane
        s = np.where(r > 0, np.sin(alpha) / np.where(r > 0, r, 1.0), 0.0)
        local = np.column_stack([y * s, x * s, -np.cos(alpha)])  # orientation: outward normals
    else:
        k = 4 * n
        u = 2 * np.pi * np.arange(k) / k
        z = np.repeat(heights, k).reshape(2, k).T
        rho = np.sqrt(1 - z**2)
        local = np.stack([rho * np.cos(u)[:, None], rho * np.sin(u)[:, None], z], -1).reshape(-1, 3)
        polys = [[2 * i, 2 * ((i + 1) % k), 2 * ((i + 1) % k) + 1, 2 * i + 1] for i in range(k)]
    U = local @ R
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    return radial(V, F, U), polys


def boundary_length(mesh: TriMesh) -> float:
    return float(mesh.edge_lengths[mesh.is_boundary_edge].sum())


@pytest.fixture(scope="module", params=CUTS, ids=[f"{s}-{k}-{p}" for s, k, p in CUTS])
def cut_case(request, tmp_path_factory):
    V, F, R, heights = cut(*request.param)
    path = tmp_path_factory.mktemp("cut") / "cut.obj"
    write_obj(path, V, F)
    return V, F, R, heights, path


# ---------------------------------------------------------------------------- the split
def test_cuts_leave_ears_that_the_split_removes_keeping_the_surface(cut_case):
    V, F, _, heights, path = cut_case
    user = TriMesh(V, F, name="cut")
    ears = (user.FF < 0).sum(axis=1) >= 2
    assert ears.sum() > 0  # the case is what it claims to be
    mesh = load_mesh(path, normalize=False)
    assert (
        mesh.split is not None and sorted(mesh.split.ears.tolist()) == np.flatnonzero(ears).tolist()
    )
    assert ((mesh.FF < 0).sum(axis=1) <= 1).all()  # no face with two boundary edges
    assert (mesh.genus, mesh.boundary_loops) == (user.genus, user.boundary_loops)
    assert mesh.boundary_loops == len(heights)
    assert mesh.total_area == pytest.approx(user.total_area, rel=1e-12)
    assert boundary_length(mesh) == pytest.approx(boundary_length(user), rel=1e-12)
    kept = np.setdiff1d(np.arange(len(F)), mesh.split.face_of[len(F) :])
    # the working mesh extends the user's, and its every point is a point of the user's faces
    assert np.array_equal(mesh.V[: len(V)], V) and np.array_equal(mesh.F[kept], F[kept])
    rng = np.random.default_rng(0)
    face = rng.integers(0, mesh.num_faces, 500)
    pts = SurfacePoints(face, rng.dirichlet(np.ones(3), 500))
    back = mesh.split.to_user(pts)
    assert (back.bary >= -1e-15).all() and np.allclose(back.bary.sum(1), 1.0, atol=1e-15)
    np.testing.assert_allclose(back.positions(user), pts.positions(mesh), atol=1e-12)
    # and the other way: points of the user's faces land in the working face holding them
    there = mesh.split.from_user(back)
    assert (there.bary >= -1e-12).all()
    np.testing.assert_allclose(there.positions(mesh), pts.positions(mesh), atol=1e-12)
    # the boundary polyline is the user's: the same boundary edges, vertex for vertex
    be = lambda m: sorted(map(tuple, m.E[m.is_boundary_edge].tolist()))  # noqa: E731
    assert be(mesh) == be(user)


def test_the_split_is_deterministic(cut_case):
    V, F, *_ = cut_case
    a, b = split_boundary(V, F), split_boundary(V.copy(), F.copy())
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.array_equal(a[2].ears, b[2].ears)
    assert a[0].tobytes() == b[0].tobytes()


def pinched(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, int, int]:
    """``F`` without the middle face of a boundary vertex's open fan (one with no boundary edge):
    the boundary then passes that vertex twice (two fans meet there); the faces, the vertex and
    the face dropped."""
    user = TriMesh(V, F, name="cut")
    bd = boundary_of(user)
    for h in range(len(bd)):
        fan, _ = bd.fan(h)
        if len(fan) >= 5 and (user.FF[fan[2]] >= 0).all():
            break
    v, drop = int(bd.end[h]), int(fan[2])
    return np.delete(F, drop, axis=0), v, drop


def test_a_pinched_boundary_vertex_is_duplicated_one_copy_per_fan(cut_case):
    V, F, *_ = cut_case
    user = TriMesh(V, F, name="cut")
    Fp, v, drop = pinched(V, F)
    with pytest.raises(MeshError, match=f"vertex {v} is non-manifold"):
        TriMesh(V, Fp)
    V2, F2, split = split_boundary(V, Fp)
    assert split.duplicate_of.tolist() == [v]
    mesh = TriMesh(V2, F2, split=split)  # validates: every vertex one fan
    assert np.array_equal(mesh.V[len(V)], V[v])
    assert (mesh.genus, mesh.boundary_loops) == (0, user.boundary_loops)
    assert ((mesh.FF < 0).sum(axis=1) <= 1).all()
    assert mesh.total_area == pytest.approx(user.total_area - user.face_areas[drop], rel=1e-12)
    field = np.arange(len(V), dtype=float)
    assert split.vertex_field(field)[len(V)] == v


# ---------------------------------------------------------------------------- start and optimize
def optimized_on_the_boundary(mesh: TriMesh, cage_path, loops: int, iterations: int = 20):
    """Start the cage on the mesh and optimize: the energies before and after, and the largest
    distance of a boundary node from the surface boundary, at the start and over the run."""
    emb = initial_embedding(mesh, cage_path).valid_embedding()
    assert emb.layout.num_boundary_loops == loops
    bd = boundary_of(mesh)
    opt, e0, worst = optimized_watching_the_boundary(emb, bd, iterations)
    assert len(worst) == iterations
    start = bd.distance(emb.node_positions()[emb.boundary_nodes]).max()
    return e0, opt.result.evaluation.energy, max(start, *worst)


def test_open_cages_on_cut_meshes_start_and_optimize_on_the_boundary(cut_case, tmp_path):
    V, F, R, heights, path = cut_case
    cage_path = tmp_path / "cage.obj"
    write_obj(cage_path, *open_cage(V, F, R, heights))
    e0, e1, worst = optimized_on_the_boundary(load_mesh(path), cage_path, len(heights))
    assert worst < 1e-12 and e1 < e0


def test_a_pinched_cut_starts_and_optimizes(tmp_path):
    V, F, R, heights = cut(*CUTS[1])
    Fp, _, _ = pinched(V, F)
    path, cage_path = tmp_path / "pinched.obj", tmp_path / "cage.obj"
    write_obj(path, V, Fp)
    write_obj(cage_path, *open_cage(V, F, R, heights))
    mesh = load_mesh(path)
    assert len(mesh.split.duplicate_of) == 1 and len(mesh.split.ears) > 0
    e0, e1, worst = optimized_on_the_boundary(mesh, cage_path, 1)
    assert worst < 1e-12 and e1 < e0


def test_every_new_vertex_reaches_the_users_interior(cut_case):
    # a new vertex among boundary vertices only would have a flat harmonic image
    V, F, *_ = cut_case
    for faces in (F, pinched(V, F)[0]):
        V2, F2, split = split_boundary(V, faces)
        mesh = TriMesh(V2, F2)
        interior = ~mesh.is_boundary_vertex
        E = mesh.E[interior[mesh.E].all(axis=1)]
        n = mesh.num_vertices
        A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
        comp = connected_components(A, directed=False)[1]
        first_new = split.num_vertices + len(split.duplicate_of)
        user_interior = np.flatnonzero(interior[:first_new])
        new = np.arange(first_new, n)
        assert np.isin(comp[new], comp[user_interior]).all()


def test_optimize_on_a_cut_mesh_from_the_command_line(tmp_path, capsys):
    V, F, R, heights = cut(*CUTS[2])
    path, cage_path = tmp_path / "cut.obj", tmp_path / "cage.obj"
    write_obj(path, V, F)
    write_obj(cage_path, *open_cage(V, F, R, heights))
    out = tmp_path / "run"
    args = ["--mesh", str(path), "--layout", str(cage_path)]
    assert main(["optimize", *args, "--out", str(out), "--iterations", "5", "--no-pictures"]) == 0
    records = json.loads((out / "history.json").read_text())["records"]
    assert len(records) == 5 and min(r["energy"] for r in records) < records[0]["energy"]
    # the embedding file is indexed by the split mesh, which loading the same file reproduces
    mesh = load_mesh(path)
    emb = load_layout(out / "optimized.json", mesh)[1]
    bd = boundary_of(mesh)
    assert bd.distance(emb.node_positions()[emb.boundary_nodes]).max() < 1e-12
    assert json.loads((out / "status.json").read_text())["state"] == "complete"


# ---------------------------------------------------------------------------- what remains refused
def test_a_cut_that_leaves_two_pieces_is_one_line_and_exit_2(tmp_path, capsys):
    V, F, _, _ = cut("sphere", 0, 1)
    far = V + [5.0, 0.0, 0.0]
    path = tmp_path / "two.obj"
    write_obj(path, np.concatenate([V, far]), np.concatenate([F, F + len(V)]))
    cage = tmp_path / "cage.obj"
    write_obj(cage, *open_cage(V, F, frame(np.array([0.0, 0.0, 1.0])), [0.0]))
    assert main(["check", "--mesh", str(path), "--layout", str(cage)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "2 connected components" in err


def test_a_cage_with_the_wrong_boundary_count_is_one_line_and_exit_2(cut_case, tmp_path, capsys):
    V, F, R, heights, path = cut_case
    if len(heights) == 1:
        Vc, polys = open_cage(V, F, R, [-0.2, 0.2])
    else:
        Vc, polys = open_cage(V, F, R, heights[-1:])
    cage = tmp_path / "cage.obj"
    write_obj(cage, Vc, polys)
    code = main(["check", "--mesh", str(path), "--layout", str(cage)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "boundary loop" in err


# ---------------------------------------------------------------------------- indexed outputs
def test_maps_and_fields_on_a_split_mesh_are_indexed_like_the_users_mesh(tmp_path):
    V, F, R, heights = cut(*CUTS[0])
    path = tmp_path / "cut.obj"
    write_obj(path, V, F)
    cage = tmp_path / "cage.obj"
    write_obj(cage, *open_cage(V, F, R, heights))
    mesh = load_mesh(path)
    user = mesh.user
    assert mesh.split is not None and np.array_equal(user.F, F) and len(user.V) == len(V)
    emb = initial_embedding(mesh, cage).valid_embedding()
    maps = map_pair(emb, emb)  # the identity map through the layout's patch coordinates
    assert np.array_equal(maps.F_a, F) and np.array_equal(maps.F_b, F)
    vertices, centroids = maps.vertices_ab, maps.centroids_ab
    assert len(vertices.X) == len(V) and len(centroids.X) == len(F)
    assert vertices.points.face.max() < len(F) and centroids.points.face.max() < len(F)
    np.testing.assert_allclose(vertices.points.positions(user), user.V, atol=1e-9)
    np.testing.assert_allclose(centroids.points.positions(user), user.face_centroids, atol=1e-9)
    # a field of the user's mesh goes through the map as it is
    height = user.V @ R[2]
    np.testing.assert_allclose(transfer_field(maps, height), height, atol=1e-9)
    labels = np.arange(len(F)) % 7
    assert np.array_equal(transfer_field(maps, labels, on="faces"), labels)
    # and onto the working mesh: copies and interpolation at the split's new vertices
    on_working = mesh.split.vertex_field(height)
    np.testing.assert_allclose(on_working, mesh.V @ R[2], atol=1e-15)


def test_a_coarse_level_of_a_cut_mesh_has_no_ear(tmp_path):
    V, F, _, _ = cut(*CUTS[0])
    path = tmp_path / "cut.obj"
    write_obj(path, V, F)
    mesh = load_mesh(path)
    coarse = remesh_level(mesh, 800)
    assert coarse.boundary_loops == 1 and ((coarse.FF < 0).sum(axis=1) <= 1).all()
    assert coarse.total_area == pytest.approx(mesh.total_area, rel=0.02)
