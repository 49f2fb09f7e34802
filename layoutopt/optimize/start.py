"""The initial embedding of a run: the projection when it is valid, the repair otherwise (paper
Section 7.1 "Noise" and Appendix C).

:func:`initial_embedding` checks the projected embedding with the overlay; when it is invalid it
routes the arcs anew (:func:`layoutopt.embedding.repair.route_arcs`, valid by construction with a
node at every path vertex) and then thins the nodes out, keeping only thinnings the overlay
accepts (:func:`thinned`). The geodesics between the remaining nodes pull the routed paths
straight, and the optimizer's first resampling puts samples back at its own spacing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.repair import RoutedArcs, route_arcs
from layoutopt.embedding.resample import layout_spacing
from layoutopt.errors import EmbeddingError
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.overlay.overlay import build_overlay

#: Node spacing of the thinned repair, in optimizer sample spacings. Routed paths zigzag through
#: the routing mesh; the longer the geodesics that replace them, the straighter the start. On
#: the bunny (6k faces, 150 QuadriFlow patches, a forced repair, a fixed spacing of 0.03) 150
#: iterations ended at energy 1125 from a repair thinned to 1 spacing, 374 from 2 and 162 from 4
#: (the projection: 35).
THIN_SPACINGS = 4.0


@dataclass
class InitialEmbedding:
    """Outcome of :func:`initial_embedding`.

    Attributes
    ----------
    embedding : Embedding
        What the optimizer should start from: the projection, or the repair when that was
        needed and succeeded (else the invalid projection).
    projected_valid : bool
    projected_reason : str
        The overlay's reason when the projection is invalid.
    repaired : bool
        The repair was needed and gave a valid embedding.
    repair_error : str
        Why the repair failed (empty otherwise).
    """

    embedding: Embedding
    projected_valid: bool
    projected_reason: str = ""
    repaired: bool = False
    repair_error: str = ""

    @property
    def valid(self) -> bool:
        return self.projected_valid or self.repaired

    def note(self) -> str:
        """One line for the user: what happened to the projection."""
        if self.projected_valid:
            return "initial embedding is valid"
        if self.repaired:
            return (
                f"initial embedding is invalid ({self.projected_reason}); repaired: arcs "
                f"re-routed between the same corners, {self.embedding.layout.num_nodes} nodes"
            )
        return (
            f"initial embedding is invalid: {self.projected_reason}; repair failed: "
            f"{self.repair_error}"
        )

    def valid_embedding(self) -> Embedding:
        """:attr:`embedding`, or :class:`EmbeddingError` (:meth:`note`) when neither the
        projection nor the repair is valid."""
        if not self.valid:
            raise EmbeddingError(self.note())
        return self.embedding


def thin_spacing(embedding: Embedding, config: OptimizerConfig | None = None) -> float:
    """:data:`THIN_SPACINGS` times the optimizer's sample spacing for ``embedding`` (its
    ``sample_spacing``, or the layout's spacing when that is ``None``)."""
    cfg = config or OptimizerConfig()
    spacing = cfg.sample_spacing
    if spacing is None:
        spacing = layout_spacing(embedding, cfg.segments_per_arc)
    return THIN_SPACINGS * spacing


def initial_embedding(
    embedding: Embedding, config: OptimizerConfig | None = None
) -> InitialEmbedding:
    """The projection if the overlay accepts it, else its repair thinned towards
    :func:`thin_spacing`.

    Parameters
    ----------
    embedding : Embedding
        The projected (cage) or loaded embedding.
    config : OptimizerConfig, optional
        The run's configuration (its sample spacing); the defaults when omitted.

    Examples
    --------
    >>> start = initial_embedding(emb)
    >>> print(start.note())
    >>> opt = Optimizer(start.valid_embedding())
    """
    overlay = build_overlay(embedding)
    if overlay.is_valid:
        return InitialEmbedding(embedding, True)
    try:
        repaired = thinned(route_arcs(embedding), thin_spacing(embedding, config))
    except EmbeddingError as exc:
        return InitialEmbedding(embedding, False, overlay.reason, repair_error=str(exc))
    return InitialEmbedding(repaired, False, overlay.reason, repaired=True)


def thinned(routed: RoutedArcs, spacing: float) -> Embedding:
    """An embedding of routed arcs with fewer nodes, every step checked by the overlay.

    Starting from a node at every path vertex, each round proposes to drop every other node of
    each arc where the path between the remaining neighbours stays within ``spacing``. Where a
    new segment crosses or touches another arc, the nodes it dropped come back and stay; a
    failure that names no segments (a cyclic order, a region) brings back the whole round's
    drops on every arc that changed, which then stay as they are.

    Raises
    ------
    EmbeddingError
        The routed arcs with all their nodes are invalid (which the routing rules out).
    """
    A = routed.layout.num_arcs
    keep = [np.ones(len(f), bool) for f in routed.faces]
    pinned = [np.zeros(len(f), bool) for f in routed.faces]
    current = routed.embedding(keep)
    overlay = build_overlay(current)
    if not overlay.is_valid:
        raise EmbeddingError(f"repair: the routed arcs are invalid: {overlay.reason}")
    while True:
        proposal = [
            _drop_alternate(keep[a], pinned[a], routed.arclength[a], spacing) for a in range(A)
        ]
        while True:
            if all(np.array_equal(p, k) for p, k in zip(proposal, keep)):
                return current
            candidate, pieces = routed.embedding_with_pieces(proposal)
            overlay = build_overlay(candidate)
            if overlay.is_valid:
                keep, current = proposal, candidate
                break
            restored = False
            for a, i, j in pieces[overlay.conflict_segments]:
                back = np.zeros_like(keep[a])
                back[i : j - 1] = True  # the inner vertices strictly between path vertices i, j
                back &= keep[a] & ~proposal[a]
                proposal[a] = proposal[a] | back
                pinned[a] |= back
                restored |= bool(back.any())
            if not restored:
                for a in range(A):
                    pinned[a] |= keep[a]
                proposal = keep


def _drop_alternate(
    keep: np.ndarray, pinned: np.ndarray, arclength: np.ndarray, spacing: float
) -> np.ndarray:
    """Drop every other kept, unpinned inner vertex whose neighbours stay within ``spacing``
    along the path; at least one stays."""
    kept = np.flatnonzero(keep)
    if len(kept) < 2:
        return keep
    out = keep.copy()
    # positions along the path of each kept vertex's kept neighbours (corners at the ends)
    s = arclength[np.concatenate([[0], kept + 1, [len(keep) + 1]])]
    for j in range(1, len(kept), 2):
        if not pinned[kept[j]] and s[j + 2] - s[j] <= spacing:
            out[kept[j]] = False
    return out
