"""Test and demonstration cases: normalized surfaces with initial embeddings.

Shared by the demonstrations (:mod:`evaluation.demos`), the benchmarks and the tests, so that
"the bunny case" is built one way everywhere: pymeshlab's bundled bunny remeshed isotropically,
normalized to unit area with its area centroid at the origin (paper, Section 7), with a coarse
QuadriFlow layout projected onto it (paper Table 1: bunny, 6,000 faces, 148 patches).
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.layout.init import perturb_cage, quadriflow_cage
from layoutopt.start.cage import Cage
from layoutopt.start.initial import projected_start
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.shapes import builtin


def normalized_mesh(V: np.ndarray, F: np.ndarray, name: str = "mesh") -> TriMesh:
    """A validated :class:`TriMesh`, moved to unit area with its area centroid at the origin."""
    mesh = TriMesh(V, F, name=name)
    mesh = mesh.normalized()
    return mesh


def bunny_mesh(faces: int) -> TriMesh:
    """pymeshlab's bundled bunny isotropically remeshed to about ``faces`` faces, normalized."""
    return normalized_mesh(*builtin("bunny", faces=faces), "bunny")


def valid_start(
    mesh: TriMesh,
    Vc: np.ndarray,
    polygons: list[list[int]],
    perturb: float,
    seed: int,
    tries: int = 10,
) -> tuple[Embedding, int]:
    """Embed a cage (in ``mesh``'s coordinates) perturbed by
    :func:`~layoutopt.layout.init.perturb_cage` and check it
    (:func:`~layoutopt.start.initial.projected_start`, no repair); the first valid seed wins.

    A strong perturbation can tangle the arcs; seeds ``seed, seed + 1, ...`` are tried in turn.

    Returns
    -------
    Embedding, int
        The valid initial embedding and the seed that produced it.

    Raises
    ------
    EmbeddingError
        No valid embedding within ``tries`` seeds.
    """
    reason = ""
    for s in range(seed, seed + tries):
        X = perturb_cage(Vc, polygons, perturb, seed=s) if perturb > 0 else Vc
        try:
            start = projected_start(mesh, Cage(X, polygons, mesh.transform))
        except (EmbeddingError, LayoutError) as exc:
            reason = str(exc)
            continue
        if start.projected_valid:
            return start.embedding, s
        reason = start.projected_reason
        if perturb <= 0:
            break
    raise EmbeddingError(f"no valid perturbed start in {tries} seeds from {seed}: {reason}")


def bunny_embedding(faces: int = 6000, patches: int = 150, seed: int = 0) -> Embedding:
    """The bunny case: :func:`bunny_mesh` with a QuadriFlow layout of about ``patches`` patches
    projected onto it (arcs without samples; the optimizer resamples them).

    Raises
    ------
    EmbeddingError
        The projected layout is not a valid embedding.
    """
    mesh = bunny_mesh(faces)
    Vc, polys = quadriflow_cage(mesh.V, mesh.F, patches, seed=seed, name="bunny")
    start = projected_start(mesh, Cage(Vc, polys, mesh.transform))
    if not start.projected_valid:
        raise EmbeddingError(f"bunny: QuadriFlow start is invalid: {start.projected_reason}")
    return start.embedding
