"""Shared fixtures: small embedded layouts built from the package's own generators."""

import pytest

from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage, torus_grid_cage
from layoutopt.surface import shapes


def normalized(V, F) -> TriMesh:
    mesh = TriMesh(V, F)
    mesh = mesh.normalized()
    return mesh


@pytest.fixture(scope="session")
def sphere_mesh() -> TriMesh:
    return normalized(*shapes.icosphere(3))


@pytest.fixture(scope="session")
def sphere_cube(sphere_mesh):
    """A perturbed cube layout (one sample per arc) on a 1280-face sphere."""
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=sphere_mesh.V)
    Vc = perturb_cage(Vc, polys, 0.3, seed=1)
    return embed_cage(sphere_mesh, Vc, polys, transform=False)


@pytest.fixture(scope="session")
def torus_grid():
    """A 4 x 3 grid layout with two samples per arc on a torus (corners off the mesh vertices)."""
    V, F = shapes.torus(45, 22)
    mesh = TriMesh(V, F)
    Vc, polys = torus_grid_cage(4, 3, samples_per_arc=2)
    layout, emb = embed_cage(mesh, mesh.transform.apply(Vc), polys, transform=False)
    return layout, emb
