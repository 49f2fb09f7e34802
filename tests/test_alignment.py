"""Alignment energy of arc edges against a 4-RoSy field: values and gradients."""

import numpy as np
import pytest
import torch

from layoutopt import TriMesh
from layoutopt.energy.alignment import alignment_energy
from layoutopt.surface import shapes
from layoutopt.surface.directions import rosy4_field


def constant_plane_field(angle: float):
    """A jittered planar mesh and the constant field of the cross at ``angle`` to the x axis."""
    mesh = TriMesh(*shapes.plane(6, 6, size=(3.0, 3.0), jitter=0.3))
    R = mesh.face_frames
    d = np.array([np.cos(angle), np.sin(angle), 0.0])
    guide = np.exp(4j * np.arctan2(R[:, 1] @ d, R[:, 0] @ d))
    return mesh, rosy4_field(mesh, w_curvature=1.0, guide=guide)


def edges_in_faces(mesh: TriMesh, faces: np.ndarray, angles: np.ndarray, lengths: np.ndarray):
    """Overlay-like input: one edge per face, from its centroid along a direction of the xy plane."""
    start = mesh.V[mesh.F[faces]].mean(axis=1)
    d = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    X = np.concatenate([start, start + lengths[:, None] * d])
    k = len(faces)
    arc_edges = np.stack([np.arange(k), np.arange(k, 2 * k)], axis=1)
    return torch.tensor(X, dtype=torch.float64), arc_edges, faces


def test_constant_field_smoothness_is_zero():
    _, field = constant_plane_field(0.0)
    assert field.smoothness_energy() < 1e-12


@pytest.mark.parametrize("field_angle", [0.0, 0.4])
def test_aligned_edges_cost_zero_and_diagonal_edges_cost_four(field_angle):
    mesh, field = constant_plane_field(field_angle)
    rng = np.random.default_rng(0)
    faces = rng.choice(mesh.num_faces, 12, replace=False)
    quarter = rng.integers(0, 4, 12) * (np.pi / 2)
    ones = np.ones(12)
    X, arcs, ef = edges_in_faces(mesh, faces, field_angle + quarter, ones)
    E = alignment_energy(X, arcs, ef, mesh.face_frames, field.z)
    assert abs(float(E)) < 1e-12
    X, arcs, ef = edges_in_faces(mesh, faces, field_angle + np.pi / 4 + quarter, ones)
    E = alignment_energy(X, arcs, ef, mesh.face_frames, field.z)
    assert float(E) == pytest.approx(4.0, abs=1e-12)


def test_energy_is_a_length_weighted_mean_of_the_misfit():
    mesh, field = constant_plane_field(0.0)
    rng = np.random.default_rng(1)
    faces = rng.choice(mesh.num_faces, 20, replace=False)
    theta = rng.uniform(-np.pi, np.pi, 20)
    lengths = rng.uniform(0.05, 0.5, 20)
    X, arcs, ef = edges_in_faces(mesh, faces, theta, lengths)
    E = alignment_energy(X, arcs, ef, mesh.face_frames, field.z)
    # against the x axis, the misfit of direction theta is |exp(4 i theta) - 1|^2 = 2 - 2 cos 4 theta
    expected = np.sum(lengths * (2 - 2 * np.cos(4 * theta))) / lengths.sum()
    assert float(E) == pytest.approx(expected, rel=1e-12)
    # reversing the edges or scaling every length leaves it unchanged
    X2, _, _ = edges_in_faces(mesh, faces, theta, 3.0 * lengths)
    assert float(alignment_energy(X2, arcs[:, ::-1].copy(), ef, mesh.face_frames, field.z)) == (
        pytest.approx(expected, rel=1e-12)
    )


def central_differences(f, X: torch.Tensor, h: float = 1e-6) -> torch.Tensor:
    G = torch.zeros_like(X)
    flat = X.detach().clone().reshape(-1)
    for i in range(flat.numel()):
        plus, minus = flat.clone(), flat.clone()
        plus[i] += h
        minus[i] -= h
        G.view(-1)[i] = (f(plus.view_as(X)) - f(minus.view_as(X))) / (2 * h)
    return G


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_matches_finite_differences(seed):
    mesh = TriMesh(*shapes.icosphere(2))
    rng = np.random.default_rng(seed)
    field = rosy4_field(mesh)
    # overlay-like chains: consecutive points inside random faces, off the face planes as well
    na = 15
    faces = rng.choice(mesh.num_faces, na, replace=False)
    bary = rng.dirichlet([2, 2, 2], (na, 2))
    P = np.einsum("kpi,kij->kpj", bary, mesh.V[mesh.F[faces]]) + rng.normal(0, 0.01, (na, 2, 3))
    X = torch.tensor(P.reshape(-1, 3), dtype=torch.float64, requires_grad=True)
    arcs = np.arange(2 * na).reshape(na, 2)
    frames = torch.tensor(mesh.face_frames)  # torch inputs are accepted too
    z = torch.tensor(field.z)

    def energy(Y):
        return alignment_energy(Y, arcs, faces, frames, z)

    E = energy(X)
    (grad,) = torch.autograd.grad(E, X)
    fd = central_differences(lambda Y: float(energy(Y)), X)
    assert float(torch.linalg.norm(grad - fd) / torch.linalg.norm(grad)) < 1e-6


def test_rigid_motion_of_edges_and_frames_keeps_the_energy():
    from scipy.spatial.transform import Rotation

    mesh = TriMesh(*shapes.icosphere(2))
    field = rosy4_field(mesh)
    rng = np.random.default_rng(4)
    faces = rng.choice(mesh.num_faces, 10, replace=False)
    bary = rng.dirichlet([2, 2, 2], (10, 2))
    P = np.einsum("kpi,kij->kpj", bary, mesh.V[mesh.F[faces]]).reshape(-1, 3)
    arcs = np.arange(20).reshape(10, 2)
    R = Rotation.random(random_state=5).as_matrix()
    moved = TriMesh(mesh.V @ R.T + 1.0, mesh.F)
    E0 = alignment_energy(torch.tensor(P), arcs, faces, mesh.face_frames, field.z)
    E1 = alignment_energy(torch.tensor(P @ R.T + 1.0), arcs, faces, moved.face_frames, field.z)
    assert float(E0) == pytest.approx(float(E1), rel=1e-12)


def test_no_arc_edges_and_bad_shapes():
    mesh, field = constant_plane_field(0.0)
    X = torch.zeros((4, 3), dtype=torch.float64)
    none = np.zeros((0, 2), np.int64)
    assert float(alignment_energy(X, none, np.zeros(0, np.int64), mesh.face_frames, field.z)) == 0
    with pytest.raises(ValueError, match="arc_edges"):
        alignment_energy(
            X, np.zeros((2, 3), np.int64), np.zeros(2, np.int64), mesh.face_frames, field.z
        )
    with pytest.raises(ValueError, match="z_star"):
        alignment_energy(X, none, np.zeros(0, np.int64), mesh.face_frames, field.z[:-1])


def torch_alignment_energy(X, arcs, faces, frames, z):
    """The module docstring's formula as a torch graph (the reference of the numba kernel)."""
    d = X[arcs[:, 1]] - X[arcs[:, 0]]
    R = torch.as_tensor(frames)[faces]
    c, s = (d * R[:, 0]).sum(1), (d * R[:, 1]).sum(1)
    r2 = torch.clamp_min(c * c + s * s, 1e-300)
    c2, s2 = c * c, s * s
    re = (c2 * c2 - 6.0 * c2 * s2 + s2 * s2) / (r2 * r2)
    im = 4.0 * c * s * (c2 - s2) / (r2 * r2)
    zf = torch.as_tensor(z)[faces]
    err = (re - zf.real) ** 2 + (im - zf.imag) ** 2
    length = torch.sqrt(torch.clamp_min((d * d).sum(1), 1e-300))
    return (length * err).sum() / length.sum()


def test_kernel_matches_the_torch_graph():
    mesh = TriMesh(*shapes.icosphere(2))
    rng = np.random.default_rng(5)
    field = rosy4_field(mesh)
    na = 200
    faces = rng.choice(mesh.num_faces, na)
    bary = rng.dirichlet([2, 2, 2], (na, 2))
    P = np.einsum("kpi,kij->kpj", bary, mesh.V[mesh.F[faces]]) + rng.normal(0, 0.01, (na, 2, 3))
    arcs = np.arange(2 * na).reshape(na, 2)
    X1 = torch.tensor(P.reshape(-1, 3), requires_grad=True)
    X2 = torch.tensor(P.reshape(-1, 3), requires_grad=True)
    E1 = alignment_energy(X1, arcs, faces, mesh.face_frames, field.z)
    E2 = torch_alignment_energy(X2, arcs, faces, mesh.face_frames, field.z)
    E1.backward()
    E2.backward()
    assert E1.item() == pytest.approx(E2.item(), rel=1e-13)
    scale = float(X2.grad.abs().max())
    assert torch.allclose(X1.grad, X2.grad, rtol=0, atol=1e-11 * scale)
