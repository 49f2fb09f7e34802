"""Whether a polygon cage gives a valid initial embedding, and where it fails.

:func:`cage_conflicts` is the test that layout makers of the layout stage cannot run themselves
(embedding and overlay come later in the data flow): :func:`layoutopt.layout.init.auto.auto_layout`
takes it as its ``check`` and refines the places it names.
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.embedding import embed_cage
from layoutopt.errors import EmbeddingError
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.creases import snapped_embedding
from layoutopt.surface.mesh import TriMesh


def cage_conflicts(
    mesh: TriMesh,
    Vc: np.ndarray,
    polygons: list[list[int]],
    transform: bool,
    snap: float = 0.0,
) -> tuple[np.ndarray, str] | None:
    """Embed a cage (:func:`~layoutopt.embedding.embedding.embed_cage`) and check its overlay.

    Parameters
    ----------
    mesh : TriMesh
    Vc : (k, 3) array of float
        Cage vertices, in the mesh's original coordinates when ``transform`` (as published
        layouts come) or in its current ones.
    polygons : list of list of int
        Cage patches; every vertex used (then node ``i`` is cage vertex ``i``).
    transform : bool
        Apply ``mesh.transform`` to the cage first (no default, as in
        :func:`~layoutopt.embedding.embedding.embed_cage`).
    snap : float
        With crease curves attached to ``mesh`` (:func:`~layoutopt.surface.creases.attach_creases`),
        the cage passes when its embedding with the nodes within ``snap`` of a crease snapped
        onto it (:func:`~layoutopt.start.creases.snapped_embedding`, the start of a
        crease-constrained run) is valid, else the projection as it is is tested (a
        crease-constrained run then starts from it). 0: the projection only.

    Returns
    -------
    None or (where, reason)
        ``None`` when the initial embedding is valid; else the ends of the segment to blame of
        the two that cross or touch (the one whose embedded path is longer relative to the
        straight line between its ends: a projected cage edge that detours around a gap or a
        crease), empty when the failure has no such place (a changed cyclic order, a lost
        patch, nodes on one point), and the one-line reason.

    Examples
    --------
    >>> from layoutopt.layout.init import cube_cage
    >>> cage_conflicts(mesh, *cube_cage(k=1, fit_to=mesh.V), transform=False) is None
    True
    """
    try:
        layout, emb = embed_cage(mesh, Vc, polygons, transform)
    except EmbeddingError as exc:
        return np.zeros(0, np.int64), str(exc)
    snapped = snapped_embedding(emb, snap)[0] if snap > 0 else None
    if snapped is not None and _valid(snapped):
        return None
    ov = build_overlay(emb)
    if ov.is_valid:
        return None
    segs = ov.conflict_segments
    if not len(segs):
        return np.zeros(0, np.int64), ov.reason
    P = emb.node_positions()
    ends = layout.segments[segs]
    chord = np.linalg.norm(P[ends[:, 0]] - P[ends[:, 1]], axis=1)
    detour = emb.paths.lengths[segs] / np.maximum(chord, 1e-300)
    return ends[int(np.argmax(detour))], ov.reason


def _valid(emb) -> bool:
    """Whether the overlay of ``emb`` is valid; a failure to build it counts as invalid."""
    try:
        return build_overlay(emb).is_valid
    except Exception:  # noqa: BLE001  (any failure: not a valid start)
        return False
