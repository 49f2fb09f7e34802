"""Test and demonstration cases: normalized surfaces with initial embeddings.

Shared by the demonstrations (:mod:`evaluation.demos`), the benchmarks and the tests, so that
"the bunny case" is built one way everywhere: pymeshlab's bundled bunny remeshed isotropically,
normalized to unit area with its area centroid at the origin (paper, Section 7), with a coarse
QuadriFlow layout projected onto it (paper Table 1: bunny, 6,000 faces, 148 patches).
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.layout.init import perturb_cage, quadriflow_cage
from layoutopt.overlay.overlay import build_overlay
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
    polys: list[list[int]],
    perturb: float,
    seed: int,
    tries: int = 10,
) -> tuple[Embedding, int]:
    """Embed a cage perturbed by :func:`~layoutopt.layout.init.perturb_cage`; the first valid seed wins.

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
        X = perturb_cage(Vc, polys, perturb, seed=s) if perturb > 0 else Vc
        try:
            _, emb = embed_cage(mesh, X, polys, transform=False)
        except (EmbeddingError, LayoutError) as exc:
            reason = str(exc)
            continue
        overlay = build_overlay(emb)
        if overlay.is_valid:
            return emb, s
        reason = overlay.reason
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
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    overlay = build_overlay(emb)
    if not overlay.is_valid:
        raise EmbeddingError(f"bunny: QuadriFlow start is invalid: {overlay.reason}")
    return emb
