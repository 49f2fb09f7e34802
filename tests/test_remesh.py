"""Isotropic remeshing and decimation keep the topology and land near the requested size."""

from __future__ import annotations

import numpy as np
import pytest

from layoutopt.errors import MeshError
from layoutopt.surface import remesh, shapes
from layoutopt.surface.mesh import TriMesh


@pytest.mark.parametrize(
    ("shape", "target", "genus"),
    [
        (lambda: shapes.icosphere(4), 2000, 0),
        (lambda: shapes.torus(), 3000, 1),
        (lambda: shapes.genus2(target_faces=4000), 2500, 2),
    ],
)
def test_remesh_to_face_count_keeps_genus(shape, target, genus):
    V, F = shape()
    V2, F2 = remesh.isotropic_remesh(V, F, target_faces=target)
    mesh = TriMesh(V2, F2)
    assert abs(mesh.num_faces - target) <= 0.15 * target
    assert mesh.genus == genus
    # Outward orientation survives (positive enclosed volume).
    vol = np.einsum("ij,ij->i", V2[F2[:, 0]], np.cross(V2[F2[:, 1]], V2[F2[:, 2]])).sum()
    assert vol > 0


def test_remesh_to_edge_length():
    V, F = shapes.icosphere(4)
    V2, F2 = remesh.isotropic_remesh(V, F, target_length=0.1)
    mesh = TriMesh(V2, F2)
    assert mesh.genus == 0
    assert 0.8 * 0.1 < mesh.mean_edge_length < 1.2 * 0.1


@pytest.mark.slow
def test_remesh_bunny():
    V, F = shapes.builtin("bunny")
    V2, F2 = remesh.isotropic_remesh(V, F, target_faces=4000)
    mesh = TriMesh(V2, F2)
    assert abs(mesh.num_faces - 4000) <= 0.15 * 4000
    assert mesh.genus == 0


def test_remesh_needs_exactly_one_target():
    V, F = shapes.icosphere(2)
    with pytest.raises(MeshError):
        remesh.isotropic_remesh(V, F)
    with pytest.raises(MeshError):
        remesh.isotropic_remesh(V, F, target_length=0.1, target_faces=100)
    with pytest.raises(MeshError):
        remesh.isotropic_remesh(V, F, target_length=-1.0)


def test_topology_change_is_reported(monkeypatch):
    # pymeshlab's collapses refuse to change topology on these shapes, so simulate a remesher
    # that closes the torus's hole to check the guard itself.
    sphere = shapes.icosphere(2)
    monkeypatch.setattr(remesh, "_remesh_once", lambda *args: sphere)
    V, F = shapes.torus()
    with pytest.raises(MeshError, match="genus from 1 to 0"):
        remesh.isotropic_remesh(V, F, target_length=0.1, name="torus")


def test_topology_counts_components():
    Va, Fa = shapes.icosphere(1)
    Vb, Fb = shapes.torus(12, 6)
    V = np.concatenate([Va, Vb + [5.0, 0.0, 0.0]])
    F = np.concatenate([Fa, Fb + len(Va)])
    topo = remesh.topology(V, F)
    assert topo["components"] == 2
    assert topo["genus"] == 1
    assert topo["boundary_loops"] == 0
