"""Built-in shapes: topology, orientation, geometry, noise and the name registry."""

from __future__ import annotations

import os

import numpy as np
import pytest

from layoutopt.errors import MeshError
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh


def signed_volume(V, F):
    return np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0


@pytest.mark.parametrize(
    ("name", "genus"),
    [("sphere", 0), ("rounded_cube", 0), ("torus", 1), ("genus2", 2)],
)
def test_builtin_genus_and_outward(name, genus):
    V, F = shapes.builtin(name)
    mesh = TriMesh(V, F, name=name)
    assert mesh.genus == genus
    assert mesh.boundary_loops == 0
    assert signed_volume(mesh.V, mesh.F) > 0


@pytest.mark.parametrize("name", ["noisy_sphere", "noisy_torus", "noisy_genus2"])
def test_noisy_builtins_stay_valid(name):
    V, F = shapes.builtin(name)
    clean_V, clean_F = shapes.builtin(name.removeprefix("noisy_"))
    mesh = TriMesh(V, F, name=name)
    assert mesh.genus == TriMesh(clean_V, clean_F).genus
    np.testing.assert_array_equal(F, clean_F)
    assert not np.allclose(V, clean_V)


def test_bunny_is_bundled_and_genus_zero():
    path = shapes.bundled_bunny_path()
    assert os.path.isfile(path)
    V, F = shapes.builtin("bunny")
    mesh = TriMesh(V, F)
    assert mesh.genus == 0
    assert signed_volume(mesh.V, mesh.F) > 0


def test_builtin_names_and_unknown_name():
    names = shapes.builtin_names()
    for required in ("sphere", "rounded_cube", "torus", "genus2", "bunny", "noisy_sphere"):
        assert required in names
    with pytest.raises(MeshError, match="unknown built-in shape"):
        shapes.builtin("teapot")


def test_builtin_remeshes_to_face_count():
    V, F = shapes.builtin("torus", faces=1500)
    mesh = TriMesh(V, F)
    assert abs(mesh.num_faces - 1500) <= 0.15 * 1500
    assert mesh.genus == 1


def test_rounded_cube_geometry():
    half, radius = 1.5, 0.4
    V, F = shapes.rounded_cube(subdivisions=12, half_size=half, radius=radius)
    assert len(F) == 12 * 12**2
    TriMesh(V, F)
    # Every vertex lies at distance `radius` from the inner box.
    inner = half - radius
    d = np.linalg.norm(V - np.clip(V, -inner, inner), axis=1)
    np.testing.assert_allclose(d, radius, atol=1e-12)
    np.testing.assert_allclose(np.abs(V).max(axis=0), half, atol=1e-12)


def test_rounded_cube_rejects_bad_radius():
    with pytest.raises(MeshError):
        shapes.rounded_cube(radius=2.0, half_size=1.0)


def test_cube_grid_sides_face_outward():
    n = 4
    L, ids = shapes.cube_grid(n)
    assert len(L) == 6 * n * n + 2
    assert ids.shape == (6, n + 1, n + 1)
    center = np.full(3, n / 2)
    for side in range(6):
        P = L[ids[side]].astype(float)
        du = P[1, 0] - P[0, 0]
        dv = P[0, 1] - P[0, 0]
        outward = P[n // 2, n // 2] - center
        assert np.dot(np.cross(du, dv), outward) > 0


def test_genus2_parameters_checked():
    with pytest.raises(MeshError):
        shapes.genus2(separation=2.0, major_radius=1.0, minor_radius=0.4)


def test_noisy_moves_along_normals_within_amplitude():
    V, F = shapes.icosphere(3)
    amplitude = 0.3
    Vn, Fn = shapes.noisy(V, F, amplitude, seed=1)
    mesh = TriMesh(Vn, Fn)
    assert mesh.genus == 0
    step = Vn - V
    h = TriMesh(V, F).mean_edge_length
    # On a sphere the area-weighted vertex normal is (nearly) radial.
    radial = V / np.linalg.norm(V, axis=1, keepdims=True)
    along = np.einsum("ij,ij->i", step, radial)
    assert np.abs(along).max() <= amplitude * h * (1 + 1e-9)
    assert np.abs(along).max() > 0.5 * amplitude * h
    np.testing.assert_allclose(np.linalg.norm(step, axis=1), np.abs(along), atol=1e-3 * h)
    again, _ = shapes.noisy(V, F, amplitude, seed=1)
    other, _ = shapes.noisy(V, F, amplitude, seed=2)
    np.testing.assert_array_equal(again, Vn)
    assert not np.allclose(other, Vn)
