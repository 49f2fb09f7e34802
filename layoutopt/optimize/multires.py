"""Coarse-to-fine optimization (paper Section 7.3).

The embedding's representation does not depend on the mesh resolution, so most of the
optimization can run on a coarse remesh of the surface, where an iteration is cheaper, and the
result moves to the fine mesh for a short refinement:

1. the input (fine) mesh is remeshed isotropically to each face count of
   ``OptimizerConfig.levels`` (coarse to fine), keeping the fine mesh's frame;
2. the initial embedding moves to the coarsest level
   (:func:`~layoutopt.embedding.transfer.transfer`: nodes to closest points, sleeves along the
   old paths, so every arc keeps its homotopy class) and is optimized there for
   ``config.iterations``, stopping after ``config.coarse_patience`` iterations without
   improvement;
3. the result moves level by level up to the input mesh, which gets
   ``config.refine_iterations``.

With crease constraints (the input mesh carries feature curves, ``optimize`` on a surface with
creases) every level gets its own: the remeshing keeps the creases, they are
detected again on the level and attached, and the moved embedding's nodes near them snap onto
them (:func:`~layoutopt.start.creases.snap_to_creases`), so crease nodes slide and feature arcs
follow the curves on every level.

Every history record carries its ``level`` (0 the coarsest; the input mesh is
``len(config.levels)``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import MeshError
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.progress import Progress
from layoutopt.optimize.start import Phase, optimizer_start
from layoutopt.start.creases import snap_to_creases
from layoutopt.start.transfer import transfer_valid
from layoutopt.surface.creases import attach_creases, creases_of
from layoutopt.surface.features import FEATURE_ANGLE, detect_features
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.remesh import isotropic_remesh
from layoutopt.surface.split import split_boundary


def remesh_level(mesh: TriMesh, faces: int) -> TriMesh:
    """``mesh`` isotropically remeshed to about ``faces`` faces, in ``mesh``'s frame.

    The remesh is not normalized again: it keeps ``mesh``'s coordinates and transform, so that
    both are one surface in one frame (its area differs from ``mesh``'s by the remeshing error,
    well under 1% at a few thousand faces).

    Examples
    --------
    >>> coarse = remesh_level(mesh, 3000)
    >>> coarse.transform == mesh.transform
    True
    """
    V, F = isotropic_remesh(mesh.V, mesh.F, target_faces=int(faces), name=mesh.name)
    V, F, _ = split_boundary(V, F)  # an open remesh has ears too; the level's own faces count
    return TriMesh(V, F, name=f"{mesh.name} at {len(F)} faces", transform=mesh.transform)


def check_levels(levels, mesh: TriMesh) -> list[int]:
    """The face counts of the coarse levels, checked: strictly increasing, below ``mesh``'s.

    Raises
    ------
    MeshError
        One line naming the levels and the mesh's face count.
    """
    levels = [int(n) for n in levels]
    if any(b <= a for a, b in zip(levels, levels[1:])) or any(n >= mesh.num_faces for n in levels):
        raise MeshError(
            f"levels {levels} must increase and stay below the input mesh's {mesh.num_faces} faces"
        )
    return levels


def fine_config(config: OptimizerConfig) -> OptimizerConfig:
    """The configuration of the input-mesh level: ``refine_iterations`` iterations when there
    are coarser levels, ``config`` itself otherwise."""
    if not config.levels:
        return config
    return dataclasses.replace(config, iterations=config.refine_iterations)


def coarse_to_fine(
    embedding: Embedding,
    config: OptimizerConfig,
    callback: Callable[[dict], bool | None] | None = None,
    on_level: Callable[[int, TriMesh], None] | None = None,
    progress: Progress | None = None,
    notice: Callable[[str], None] | None = None,
    phase: Phase | None = None,
) -> Optimizer:
    """Optimize on the coarse levels of ``config.levels``; return the input mesh's optimizer.

    Parameters
    ----------
    embedding : Embedding
        A valid initial embedding on the input (finest) mesh.
    config : OptimizerConfig
        ``levels`` (face counts, strictly increasing and below the input mesh's), and
        ``iterations`` and ``coarse_patience`` for each of them; ``refine_iterations`` for the
        input mesh.
    callback : callable, optional
        Called with every coarse iteration's record (see :meth:`Optimizer.run`).
    on_level : callable, optional
        Called with the level index and its mesh before each coarse level runs.
    progress : Progress, optional
        Reports the remeshing of each level, the transfers between levels and each level's
        iterations (silent by default).
    notice : callable, optional
        Called with each one-line notice: the start's check on the coarsest level
        (:func:`~layoutopt.optimize.start.optimizer_start`: the optimizer starts there, so a
        start that folds is begun on a smoothed copy of that level) and, with crease
        constraints, a level whose snapped embedding would be invalid.
    phase : callable, optional
        Told each phase (:data:`~layoutopt.optimize.start.Phase`): the start's phases on the
        coarsest level, ``"iterations"`` as each level's optimization begins and
        ``"transfer"`` as the embedding moves to the input mesh.

    Returns
    -------
    Optimizer
        On the input mesh, at level ``len(config.levels)``, started from the transferred
        result and configured by :func:`fine_config`, with the coarse levels' records already in
        its history; ``run()`` refines.

    Raises
    ------
    MeshError
        Levels that are not increasing and below the input mesh's face count, or a remesh that
        changed the topology.
    EmbeddingError
        A transfer gives an invalid embedding (the message names the arcs).

    Examples
    --------
    >>> cfg = OptimizerConfig(levels=(3000,), refine_iterations=50)
    >>> opt = coarse_to_fine(emb, cfg)
    >>> opt.run()  # refine on emb.mesh
    >>> sorted({rec["level"] for rec in opt.history})
    [0, 1]
    """
    fine = embedding.mesh
    levels = check_levels(config.levels, fine)
    graph = creases_of(fine)
    creased = graph is not None
    # each level detects its own creases at the input mesh's angle (given edges: the default)
    angle = FEATURE_ANGLE if not creased or graph.curves.angle is None else graph.curves.angle
    say = notice or (lambda line: None)
    enter = phase or (lambda name, line: None)

    def moved_to(emb: Embedding, mesh: TriMesh) -> Embedding:
        moved = transfer_valid(emb, mesh)
        if not creased:
            return moved
        snapped, _, why = snap_to_creases(moved)
        if why:
            say(why)
        return snapped

    history: list[dict] = []
    current = embedding
    coarse = dataclasses.replace(config, patience=config.coarse_patience)
    progress = progress or Progress(enabled=False)
    for k, faces in enumerate(levels):
        progress.stage(f"level {k}: remeshing to about {faces} faces")
        mesh = remesh_level(fine, faces)
        if creased:
            attach_creases(mesh, detect_features(mesh, angle))
        if on_level is not None:
            on_level(k, mesh)
        progress.stage(f"level {k}: {mesh.num_faces} faces; moving the embedding there")
        moved = moved_to(current, mesh)
        if k == 0:
            begun = optimizer_start(moved, coarse, phase=enter)
            if begun.note:
                say(begun.note)
            opt = begun.begin(coarse, level=k)
        else:
            opt = Optimizer(moved, coarse, level=k)
        history.extend(opt.history)  # a probe's iterations are the level's first ones
        opt.history = history
        enter("iterations", "")
        with progress.iterations(f"level {k}", coarse.iterations, opt.schedule.iteration) as tick:
            opt.run(callback=_both(callback, tick))
        current = opt.result.embedding
    n = len(levels)
    progress.stage(f"level {n}: moving the embedding to the input mesh ({fine.num_faces} faces)")
    enter("transfer", "")
    out = Optimizer(moved_to(current, fine), fine_config(config), level=n)
    out.history = history
    return out


def _both(first: Callable[[dict], bool | None] | None, then: Callable[[dict], None]):
    """A run callback that calls ``first`` (its answer is the stop switch), then ``then``."""

    def call(rec: dict) -> bool | None:
        stop = first(rec) if first is not None else None
        then(rec)
        return stop

    return call
