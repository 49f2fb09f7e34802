"""The initial embedding of a run: the projection when it is valid, the repair otherwise (paper
Section 7.1 "Noise" and Appendix C).

:func:`initial_embedding` projects a layout onto a mesh (a :class:`~layoutopt.start.cage.Cage`
converted from its frame to the mesh's, a cage or embedding file, or an embedding) and checks it
with the overlay (:func:`projected_start`); when it is invalid, :func:`repaired` routes the arcs
anew (:func:`layoutopt.start.repair.route_arcs`, valid by construction with a node at every path
vertex) and then thins the nodes out, keeping only thinnings the overlay accepts
(:func:`thinned`). The geodesics between the remaining nodes pull the routed paths straight, and
the optimizer's first resampling puts samples back at its own spacing. Every way the repair can
fail ends in :func:`repaired` as an :class:`~layoutopt.errors.EmbeddingError`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding, embed_cage, load_layout
from layoutopt.embedding.resample import layout_spacing
from layoutopt.errors import EmbeddingError, MeshError
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.cage import Cage
from layoutopt.start.repair import RoutedArcs, route_arcs
from layoutopt.surface.mesh import TriMesh

#: Node spacing of the thinned repair, in optimizer sample spacings. Routed paths zigzag through
#: the routing mesh; the longer the geodesics that replace them, the straighter the start. On
#: the bunny (6k faces, 150 QuadriFlow patches, a forced repair, a fixed spacing of 0.03) 150
#: iterations ended at energy 1125 from a repair thinned to 1 spacing, 374 from 2 and 162 from 4
#: (the projection: 35).
THIN_SPACINGS = 4.0


@dataclass
class InitialEmbedding:
    """Outcome of :func:`initial_embedding` (or of :func:`projected_start`, which never
    repairs).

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
        if not self.repair_error:  # projected_start: no repair tried
            return f"initial embedding is invalid: {self.projected_reason}"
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


def thin_spacing(
    embedding: Embedding, sample_spacing: float | None = None, segments_per_arc: int = 3
) -> float:
    """:data:`THIN_SPACINGS` times the optimizer's sample spacing for ``embedding``.

    Parameters
    ----------
    embedding : Embedding
    sample_spacing : float or None
        The run's ``OptimizerConfig.sample_spacing``; ``None``: the layout's spacing
        (:func:`~layoutopt.embedding.resample.layout_spacing` with ``segments_per_arc``), as
        the optimizer chooses it.
    segments_per_arc : int
        The run's ``OptimizerConfig.segments_per_arc``.
    """
    spacing = sample_spacing
    if spacing is None:
        spacing = layout_spacing(embedding, segments_per_arc)
    return THIN_SPACINGS * spacing


def projected_start(mesh: TriMesh, layout: Cage | Embedding | str | Path) -> InitialEmbedding:
    """The projection of ``layout`` onto ``mesh`` and the overlay's verdict on it, no repair.

    Parameters
    ----------
    mesh : TriMesh
    layout : Cage, Embedding, str or Path
        A cage (in any frame: converted to ``mesh``'s), an embedding on ``mesh``, or a file that
        :func:`~layoutopt.embedding.embedding.load_layout` reads (cage OBJ or JSON in the mesh
        file's coordinates, or an embedding JSON).

    Raises
    ------
    LayoutError, EmbeddingError
        The layout does not fit the surface (genus, boundary loops) or cannot be projected at
        all (two nodes on one point).
    MeshError
        ``layout`` is an embedding on another mesh.
    """
    if isinstance(layout, Embedding):
        if layout.mesh is not mesh:
            raise MeshError(
                f"the embedding is on {layout.mesh.name}, not on {mesh.name}; move it with "
                "layoutopt.start.transfer.transfer_valid"
            )
        embedding = layout
    elif isinstance(layout, Cage):
        V = layout.in_frame(mesh.transform)
        _, embedding = embed_cage(
            mesh, V, layout.polygons, transform=False, tjunctions=layout.tjunctions or None
        )
    else:
        _, embedding = load_layout(layout, mesh)
    overlay = build_overlay(embedding)
    return InitialEmbedding(embedding, overlay.is_valid, "" if overlay.is_valid else overlay.reason)


def initial_embedding(
    mesh: TriMesh,
    layout: Cage | Embedding | str | Path,
    sample_spacing: float | None = None,
    segments_per_arc: int = 3,
) -> InitialEmbedding:
    """The projection of ``layout`` if the overlay accepts it, else its repair thinned towards
    :func:`thin_spacing`.

    Parameters
    ----------
    mesh : TriMesh
    layout : Cage, Embedding, str or Path
        As :func:`projected_start`.
    sample_spacing, segments_per_arc
        The run's sample spacing (:func:`thin_spacing`); the optimizer's defaults when omitted.

    Raises
    ------
    LayoutError, EmbeddingError, MeshError
        As :func:`projected_start`. A failed repair raises nothing: the result says why
        (:meth:`InitialEmbedding.note`) and :meth:`InitialEmbedding.valid_embedding` raises.

    Examples
    --------
    >>> start = initial_embedding(mesh, make_layout(mesh, "auto"))
    >>> print(start.note())
    >>> opt = Optimizer(start.valid_embedding())
    """
    start = projected_start(mesh, layout)
    if start.projected_valid:
        return start
    spacing = thin_spacing(start.embedding, sample_spacing, segments_per_arc)
    try:
        embedding = repaired(start.embedding, spacing)
    except EmbeddingError as exc:
        return dataclasses.replace(start, repair_error=str(exc))
    return dataclasses.replace(start, embedding=embedding, repaired=True)


def repaired(embedding: Embedding, spacing: float) -> Embedding:
    """A valid embedding with ``embedding``'s corners: its arcs routed anew
    (:func:`~layoutopt.start.repair.route_arcs`) and thinned towards ``spacing``
    (:func:`thinned`).

    Raises
    ------
    EmbeddingError
        The repair failed (a surface with boundary, an arc that cannot be routed on genus > 0);
        one line naming why.
    """
    return thinned(route_arcs(embedding), spacing)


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
