"""The quantized second stage: optimize the embedding again for the grid it will be cut into.

The energy of Section 5.1 maps every patch onto a rectangle of its own averaged side lengths, so
it makes patches rectangular of any proportions; once the chord integers are fixed
(:mod:`layoutopt.quads.sizes`), patch ``p`` becomes an ``n_p x m_p`` grid, and a patch whose
proportions differ from ``n_p : m_p`` gets stretched quads. This stage fixes each patch's
domain to its grid of square cells (:class:`~layoutopt.energy.grid_maps.GridDomains`) and runs
the optimizer of Section 6 again from the given embedding: the same exact gradient and the same
connectivity-preserving updates (the layout never changes), so the patches move towards shapes
their grids cut into square quads.

The cells are square of side

* ``"patch"``: ``sqrt(W_p H_p / (n_p m_p))``, the side that keeps each patch's domain area at
  the start of the stage (its rectangle becomes the square-celled one of the same area);
* ``"common"``: ``sqrt(sum_p W_p H_p / sum_p n_p m_p)``, one quad size everywhere;

and ``blend`` mixes the fixed rectangles with the free ones (1: fixed only).

*T-junctions* (paper, Appendix B). The energy of Section 5.1 parametrizes a side by arc length
as a whole, so nothing holds a T-junction on its bar: the free stage slides it to wherever the
patches like it, and the chord integers then put the grid's vertex elsewhere. Here a side with
T-junctions is parametrized arc by arc, each arc onto the stretch of the side its quads take
(:func:`~layoutopt.energy.grid_maps.tjunction_knots`, as the extraction does): a T-junction off
its grid index stretches the cells on one side of it and squeezes those on the other, and the
gradient moves it back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.energy.grid_maps import GridDomains
from layoutopt.energy.objective import Objective
from layoutopt.errors import LayoutError
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.quads.sizes import (
    ChordSizes,
    embedded_arc_lengths,
    patch_side_lengths,
    side_arc_counts,
    sizes_from_side_counts,
)

#: Iterations of the stage by default.
ITERATIONS = 60

#: Cell sizes of the fixed rectangles (module docstring).
CELLS = ("patch", "common")

#: Weight of the grid rectangles against the free ones by default: on the pipeline's bunny (3
#: chords, 2,944 quads) 0.5 lowered the aspect mean by 0.14 while keeping the worst quads; 1.0
#: lowered it by 0.17 but halved the smallest scaled Jacobian (``docs/evaluation.md``).
BLEND = 0.5


@dataclass
class QuantizedStage:
    """The result of :func:`quantized_stage`.

    Attributes
    ----------
    embedding : Embedding
        The re-optimized embedding (the lowest quantized energy accepted), same layout.
    sizes : ChordSizes
        The same integers, arc by arc along every patch side, for :attr:`embedding`'s layout
        (resampling renumbers its nodes and arcs), for
        :func:`~layoutopt.quads.extract.extract_quads`.
    energy_before, energy_after : float
        The quantized objective at the start and at :attr:`embedding`.
    free_before, free_after : float
        The configured objective with free rectangles (Section 5.1) at both.
    iterations : int
    cell : str
    blend : float
    seconds : float
    """

    embedding: Embedding
    sizes: ChordSizes
    energy_before: float
    energy_after: float
    free_before: float
    free_after: float
    iterations: int
    cell: str
    blend: float
    seconds: float

    def report(self) -> dict:
        """JSON-ready record of the stage (for the quads sidecar)."""
        return {
            "stage": "quantized",
            "cell": self.cell,
            "blend": self.blend,
            "iterations": self.iterations,
            "energy_before": self.energy_before,
            "energy_after": self.energy_after,
            "free_energy_before": self.free_before,
            "free_energy_after": self.free_after,
            "seconds": self.seconds,
        }


def quantized_path(path: str | Path) -> Path:
    """Where ``layoutopt quads --quantize`` writes the re-optimized embedding of the quad mesh
    ``path``: ``Q.obj`` -> ``Q.quantized.json``."""
    return Path(path).with_suffix(".quantized.json")


def grid_domains(
    emb: Embedding, sizes: ChordSizes, cell: str = "patch", blend: float = BLEND
) -> GridDomains:
    """The fixed rectangles of the stage for the embedding ``emb`` (module docstring).

    Raises
    ------
    LayoutError
        ``sizes`` is for another layout, or ``cell`` is unknown.
    """
    if not sizes.is_for(emb.layout):
        raise LayoutError("chord sizes were made for another layout")
    if cell not in CELLS:
        raise LayoutError(f"cell must be one of {', '.join(CELLS)}, got {cell!r}")
    WH = patch_side_lengths(emb.layout, embedded_arc_lengths(emb))
    nm = sizes.patch_size.astype(np.float64)
    if cell == "patch":
        side = np.sqrt(WH.prod(axis=1) / nm.prod(axis=1))
    else:
        side = np.full(len(nm), np.sqrt(WH.prod(axis=1).sum() / nm.prod(axis=1).sum()))
    return GridDomains(sizes.patch_size.copy(), side, float(blend), side_arc_counts(sizes))


def quantized_stage(
    emb: Embedding,
    sizes: ChordSizes,
    iterations: int = ITERATIONS,
    cell: str = "patch",
    blend: float = BLEND,
    config: OptimizerConfig | None = None,
) -> QuantizedStage:
    """Optimize ``emb`` again with each patch's domain fixed to its grid (module docstring).

    Parameters
    ----------
    emb : Embedding
        A valid embedding of a quad layout (typically the optimizer's result).
    sizes : ChordSizes
        The chord integers of ``emb.layout`` the quads will be extracted with.
    iterations : int
    cell : {"patch", "common"}
    blend : float
        In ``[0, 1]``.
    config : OptimizerConfig, optional
        Weights and step settings (the defaults otherwise); ``iterations`` replaces its own.

    Returns
    -------
    QuantizedStage

    Examples
    --------
    >>> sizes = sizes_fitted_to_quad_count(emb.layout, embedded_arc_lengths(emb), 3000)
    >>> stage = quantized_stage(emb, sizes)
    >>> quads = extract_quads(stage.embedding, sizes)
    """
    t0 = time.perf_counter()
    cfg = replace(config or OptimizerConfig(), iterations=int(iterations))
    domains = grid_domains(emb, sizes, cell, blend)
    quantized = Objective(emb.mesh, cfg.weights, domains=domains)
    free = Objective(emb.mesh, cfg.weights, field=quantized.field if cfg.weights.w_align else None)
    opt = Optimizer(emb, cfg, objective=quantized)
    before = opt.last.evaluation.energy
    opt.run()
    result = opt.result.embedding
    return QuantizedStage(
        embedding=result,
        sizes=sizes_from_side_counts(
            result.layout, side_arc_counts(sizes), sizes.edge_length, sizes.source
        ),
        energy_before=before,
        energy_after=opt.result.evaluation.energy,
        free_before=free.evaluate(emb, grad=False).energy,
        free_after=free.evaluate(result, grad=False).energy,
        iterations=len(opt.history),
        cell=cell,
        blend=float(blend),
        seconds=time.perf_counter() - t0,
    )
