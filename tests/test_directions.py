"""4-RoSy fields: connection Laplacian, Poincare-Hopf, alignment with principal directions."""

import gc
import weakref

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from layoutopt import MeshError, TriMesh, load_mesh
from layoutopt.surface import shapes
from layoutopt.surface.directions import (
    connection_laplacian,
    curvature_guide,
    edge_directions,
    rosy4_field,
    singularities,
    smoothest_field,
)


def ellipsoid() -> TriMesh:
    V, F = shapes.icosphere(3)
    return TriMesh(V * [1.0, 0.7, 0.5], F)


def sphere_like() -> list[TriMesh]:
    meshes = [TriMesh(*shapes.icosphere(3)), ellipsoid()]
    if hasattr(shapes, "rounded_cube"):
        meshes.append(TriMesh(*shapes.rounded_cube(12)))
    return meshes


def global_angle4(mesh: TriMesh, field) -> np.ndarray:
    """4th power of each face's representative direction, as an angle in the xy plane of space."""
    D = field.directions()
    return np.exp(4j * np.arctan2(D[:, 1], D[:, 0]))


def angle_in_frames(mesh: TriMesh, T: np.ndarray) -> np.ndarray:
    """(m,) angle of 3D tangent vectors ``T`` (m, 3) in each face's frame."""
    R = mesh.face_frames
    return np.arctan2(np.einsum("ij,ij->i", T, R[:, 1]), np.einsum("ij,ij->i", T, R[:, 0]))


def cross_error_deg(z: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Angle between the cross ``z`` and the cross of direction ``theta``, in degrees (<= 45)."""
    return np.degrees(np.abs(np.angle(z * np.exp(-4j * theta))) / 4)


def test_connection_laplacian_is_hermitian_psd():
    for mesh in (TriMesh(*shapes.icosphere(1)), TriMesh(*shapes.plane(4, 3, jitter=0.3))):
        A = connection_laplacian(mesh).toarray()
        assert np.abs(A - A.conj().T).max() == 0.0
        assert np.linalg.eigvalsh(A).min() > -1e-10


@pytest.mark.parametrize("which", ["curvature", "smoothest"])
def test_sphere_like_meshes_have_total_index_two(which):
    for mesh in sphere_like():
        field = rosy4_field(mesh) if which == "curvature" else smoothest_field(mesh)
        v, idx = field.singularities()
        assert len(v) > 0
        assert np.all(np.abs(idx) > 0) and np.allclose(idx * 4, np.rint(idx * 4))
        assert idx.sum() == mesh.euler_characteristic == 2


def test_ellipsoid_field_has_eight_quarter_singularities():
    # The principal line fields of a triaxial ellipsoid have 4 umbilics of index 1/2; the
    # smoothed cross field splits each into two singularities of index 1/4.
    _, idx = rosy4_field(ellipsoid()).singularities()
    assert len(idx) == 8 and np.all(idx == 0.25)


def test_torus_field_follows_meridians_and_parallels():
    mesh = TriMesh(*shapes.torus(48, 24))
    field = rosy4_field(mesh)
    v, idx = field.singularities()
    assert idx.sum() == mesh.euler_characteristic == 0
    # principal directions of a torus of revolution: parallels (around z) and meridians
    C = mesh.V[mesh.F].mean(axis=1)
    parallel = np.stack([-C[:, 1], C[:, 0], np.zeros(len(C))], axis=1)
    err = cross_error_deg(field.z, angle_in_frames(mesh, parallel))
    assert np.mean(err < 10.0) > 0.9
    assert len(v) == 0


def test_smoothest_torus_field_satisfies_poincare_hopf():
    mesh = TriMesh(*shapes.torus(32, 16))
    _, idx = smoothest_field(mesh).singularities()
    assert idx.sum() == 0


def test_developable_cylinder_has_a_parallel_field_with_boundary():
    mesh = TriMesh(*shapes.cylinder(24, 8))
    field = smoothest_field(mesh)
    # Intrinsically flat: the smoothest field is parallel (zero energy) although the surface
    # bends in space, which checks the unfolding connection.
    assert field.smoothness_energy() < 1e-9
    assert len(field.singularities()[0]) == 0
    aligned = rosy4_field(mesh)
    axis = np.broadcast_to([0.0, 0.0, 1.0], (mesh.num_faces, 3))
    assert np.mean(cross_error_deg(aligned.z, angle_in_frames(mesh, axis)) < 5.0) > 0.9


def test_plane_smoothest_field_is_constant_with_zero_energy():
    mesh = TriMesh(*shapes.plane(8, 6, size=(2.0, 1.5), jitter=0.3))
    field = rosy4_field(mesh)  # no curvature anywhere: falls back to the smoothest field
    assert field.smoothness_energy() < 1e-10
    w = global_angle4(mesh, field)
    assert np.abs(w - w[0]).max() < 1e-6
    assert len(field.singularities()[0]) == 0


def test_constant_guide_on_a_plane_is_reproduced():
    mesh = TriMesh(*shapes.plane(6, 6, jitter=0.2))
    direction = np.broadcast_to([np.cos(0.3), np.sin(0.3), 0.0], (mesh.num_faces, 3))
    guide = np.exp(4j * angle_in_frames(mesh, direction))
    field = rosy4_field(mesh, w_curvature=5.0, guide=guide)
    assert np.abs(field.z - guide).max() < 1e-9
    assert np.abs(global_angle4(mesh, field) - np.exp(1.2j)).max() < 1e-9


@pytest.mark.parametrize("turns", [1, -1, 2, -2])
def test_index_of_a_prescribed_planar_singularity(turns):
    # The 4th power turns `turns` times around the centre vertex: index turns / 4 there, 0 elsewhere
    # (|turns| <= 2 keeps the jumps between the 6 faces around the centre below pi).
    mesh = TriMesh(*shapes.plane(10, 10, size=(2.0, 2.0)))
    centre = int(np.argmin(np.linalg.norm(mesh.V - [1.0, 1.0, 0.0], axis=1)))
    C = mesh.V[mesh.F].mean(axis=1) - mesh.V[centre]
    phi = np.arctan2(C[:, 1], C[:, 0])
    x_axis = np.broadcast_to([1.0, 0.0, 0.0], (mesh.num_faces, 3))
    z = np.exp(1j * (turns * phi + 4 * angle_in_frames(mesh, x_axis)))
    v, idx = singularities(mesh, z)
    assert v.tolist() == [centre] and idx.tolist() == [turns / 4]


def test_directions_are_unit_tangent_representatives():
    mesh = ellipsoid()
    field = rosy4_field(mesh)
    D = field.directions()
    assert np.allclose(np.linalg.norm(D, axis=1), 1.0)
    assert np.abs(np.einsum("ij,ij->i", D, mesh.face_normals)).max() < 1e-12
    assert np.allclose(np.exp(4j * angle_in_frames(mesh, D)), field.z)
    assert np.allclose(np.abs(field.z), 1.0)


def test_field_is_invariant_under_rigid_motion_and_scaling():
    mesh = ellipsoid()
    rot = Rotation.random(random_state=3).as_matrix()
    moved = TriMesh(2.5 * mesh.V @ rot.T + [0.3, -2.0, 1.0], mesh.F)
    for make in (rosy4_field, smoothest_field):
        assert np.abs(make(mesh).z - make(moved).z).max() < 1e-8
    assert np.abs(curvature_guide(mesh) - curvature_guide(moved)).max() < 1e-8


def test_stronger_alignment_follows_the_guide_more_closely():
    V, F = shapes.torus(32, 16)
    V = V + np.random.default_rng(1).uniform(-0.01, 0.01, V.shape)
    mesh = TriMesh(V, F)
    q = curvature_guide(mesh)
    misfit = [
        np.mean(np.abs(rosy4_field(mesh, w_curvature=w).z - q / np.abs(q)))
        for w in (1.0, 100.0, 10000.0)
    ]
    assert misfit[0] > misfit[1] > misfit[2]


def test_bad_parameters_raise():
    mesh = TriMesh(*shapes.icosphere(1))
    with pytest.raises(MeshError, match="guide has shape"):
        rosy4_field(mesh, guide=np.ones(3))
    with pytest.raises(MeshError, match="w_curvature"):
        rosy4_field(mesh, w_curvature=-1.0)


@pytest.mark.slow
def test_bundled_bunny_satisfies_poincare_hopf():
    mesh = load_mesh(shapes.bundled_bunny_path())
    _, idx = rosy4_field(mesh).singularities()
    assert idx.sum() == mesh.euler_characteristic == 2


# ------------------------------------------------------------ constraints along edges (creases)
def test_a_field_constrained_along_a_diagonal_of_a_plane_is_that_cross_everywhere():
    """On a flat grid the smoothest field with one diagonal row of edges fixed at 45 degrees is
    that cross on every face (a constant field has zero energy and meets the constraints)."""
    mesh = TriMesh(*shapes.plane(8, 8, size=(1.0, 1.0)))
    d = mesh.V[mesh.E[:, 1]] - mesh.V[mesh.E[:, 0]]
    diagonal = np.flatnonzero(np.abs(np.abs(d[:, 0]) - np.abs(d[:, 1])) < 1e-12)
    assert len(diagonal) > 0
    faces, z = edge_directions(mesh, diagonal[:3])
    field = rosy4_field(mesh, constraints=(faces, z))  # no curvature: the constraints decide
    np.testing.assert_allclose(field.z[faces], z, atol=1e-15)
    expected = np.exp(4j * np.arctan2(*d[diagonal[0], [1, 0]]))
    assert np.abs(global_angle4(mesh, field) - expected).max() < 1e-6


def test_edge_directions_of_a_corner_face_average_its_two_edges():
    """A face with two constrained edges (here at 90 degrees and, transported into 4th powers,
    the same cross) gets the normalized mean of their 4th powers."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    mesh = TriMesh(V, F)
    faces, z = edge_directions(mesh, np.arange(mesh.num_edges)[:2])
    assert faces.tolist() == [0] and abs(abs(z[0]) - 1) < 1e-15
    frame = mesh.face_frames[0]
    dirs = [V[mesh.E[e, 1]] - V[mesh.E[e, 0]] for e in range(2)]
    fourth = [np.exp(4j * np.arctan2(u @ frame[1], u @ frame[0])) for u in dirs]
    assert abs(np.angle(z[0] * np.conj(fourth[0] + fourth[1]))) < 1e-12


def test_the_alignment_field_runs_along_attached_creases():
    """``Objective.field`` on a box with crease constraints fixes every face beside an edge of the
    box to that edge's cross; without creases it is the plain curvature field, unchanged."""
    from quad_cases import cube_quads

    from layoutopt.energy.objective import Objective
    from layoutopt.quads.quality import quad_triangles
    from layoutopt.surface.creases import attach_creases
    from layoutopt.surface.features import detect_features

    V, Q = cube_quads(3)
    plain = TriMesh(*quad_triangles(V, Q))
    np.testing.assert_array_equal(Objective(plain).field.z, rosy4_field(plain).z)
    mesh = TriMesh(*quad_triangles(V, Q))
    cg = attach_creases(mesh, detect_features(mesh))
    field = Objective(mesh).field
    faces, z = edge_directions(mesh, np.flatnonzero(cg.is_crease))
    assert len(faces) == 12 * 3 * 2  # two faces beside each of the 36 crease edges
    np.testing.assert_allclose(field.z[faces], z, atol=1e-15)
    assert np.isfinite(field.z).all() and np.allclose(np.abs(field.z), 1.0)


def test_a_meshs_field_is_solved_once_and_again_when_its_creases_change(monkeypatch):
    """Every objective on one mesh shares its field (``mesh_field``): one solve, until creases
    are attached, which change the field (issue 25: a solve is 0.4 GB at 300,000 faces)."""
    from quad_cases import cube_quads

    from layoutopt.energy import objective
    from layoutopt.quads.quality import quad_triangles
    from layoutopt.surface.creases import attach_creases
    from layoutopt.surface.features import detect_features

    solves = []

    def counting(mesh, **kwargs):
        solves.append(kwargs.get("constraints") is not None)
        return rosy4_field(mesh, **kwargs)

    monkeypatch.setattr(objective, "rosy4_field", counting)
    V, Q = cube_quads(3)
    mesh = TriMesh(*quad_triangles(V, Q))
    first = objective.Objective(mesh).field
    again = objective.Objective(mesh).field
    assert solves == [False] and again.mesh is mesh
    np.testing.assert_array_equal(again.z, first.z)
    np.testing.assert_array_equal(again.z, rosy4_field(mesh).z)
    attach_creases(mesh, detect_features(mesh))
    creased = objective.Objective(mesh).field
    assert solves == [False, True] and not np.array_equal(creased.z, first.z)
    np.testing.assert_array_equal(objective.Objective(mesh).field.z, creased.z)
    assert solves == [False, True]
    # the cache does not keep a mesh alive (a crease graph does: a plain mesh here)
    plain = TriMesh(*quad_triangles(V, Q))
    assert objective.mesh_field(plain).z.shape == (plain.num_faces,)
    gone = weakref.ref(plain)
    del plain
    gc.collect()
    assert gone() is None
