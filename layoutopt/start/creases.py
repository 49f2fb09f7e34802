"""A user's layout snapped onto the feature curves (issue 22, item 2).

Nodes near a crease edge move onto it (becoming crease points, ``docs/contracts.md``) when the
snapped embedding is valid; otherwise the layout is used as given, with a one-line notice.
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.resample import sleeve_between
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.creases import creases_of
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints, push_inside

#: With crease constraints, nodes this close to a crease (unit-area units: a projected cage
#: corner sits ``NODE_MARGIN`` of its face inside it, and a node moved to another level of a
#: coarse-to-fine run lands within the remeshing's deviation) snap onto it.
CREASE_SNAP = 2e-3

#: Rounds of :func:`snap_to_creases` leaving the nodes of a conflict unsnapped.
MAX_UNSNAPS = 8


def snap_to_creases(emb, tolerance: float = CREASE_SNAP):
    """Layout corners within ``tolerance`` of a feature corner at their face pinned there, and
    the other nodes within ``tolerance`` of a crease edge at a vertex of their face moved onto
    it, in the face of the edge nearest theirs (their sleeves extended around the vertex
    between), when the result is valid.

    Where the snapped embedding is invalid, the snapped nodes of the arcs the overlay names
    (two that touch or cross) stay where they were and the rest is snapped again, up to
    :data:`MAX_UNSNAPS` times: one bad spot (two sleeves extended around one surface vertex)
    would otherwise leave every node of a coarse-to-fine level off the creases.

    Returns
    -------
    Embedding, (k,) int64, str
        The snapped embedding (``emb`` itself when nothing snapped or no result is valid), the
        ids of the snapped nodes, and a one-line notice (empty when all went well).
    """
    out, snapped = snapped_embedding(emb, tolerance)
    if out is None:
        return emb, snapped, ""
    lay = emb.layout
    near, left, first = len(snapped), set(), ""
    for _ in range(MAX_UNSNAPS + 1):
        try:
            overlay = build_overlay(out)
        except Exception as exc:  # noqa: BLE001  (any failure leaves the layout unsnapped)
            ok, why, bad = False, str(exc), np.zeros(0, np.int64)
        else:
            ok, why, bad = overlay.is_valid, overlay.reason, overlay.conflict_segments
        if ok:
            break
        first = first or why
        arcs = np.unique(lay.segment_arc[bad])
        on_bad = {int(x) for a in arcs for x in lay.arcs[a]} & set(snapped.tolist())
        if not on_bad:
            break
        left |= on_bad
        out, snapped = snapped_embedding(emb, tolerance, left)
        if out is None:
            break
    if not ok or out is None:
        return (
            emb,
            np.zeros(0, np.int64),
            f"layout not snapped onto the feature curves ({near} node(s) near them): "
            f"the snapped embedding would be invalid ({first})",
        )
    notice = (
        f"{len(left)} of {near} node(s) near the feature curves left off them: snapped, their "
        f"arcs would be invalid ({first})"
        if left
        else ""
    )
    return out, snapped, notice


def snapped_embedding(
    emb, tolerance: float = CREASE_SNAP, keep: frozenset[int] | set[int] = frozenset()
):
    """:func:`snap_to_creases`'s moves, valid or not, and the ids of the moved nodes:
    ``(None, ids)`` when the mesh has no creases attached or no node is near one. The nodes
    ``keep`` stay where they are."""
    cg = creases_of(emb.mesh)
    if cg is None:
        return None, np.zeros(0, np.int64)
    mesh = emb.mesh
    X = emb.node_positions()
    face, bary = emb.nodes.face.copy(), emb.nodes.bary.copy()
    e_on, _ = cg.locate(emb.nodes)
    pinned = cg.pinned(emb.nodes)
    snapped = []
    at_vertex: dict[int, list[int]] = {}
    for e in np.flatnonzero(cg.is_crease):
        for v in mesh.E[e]:
            at_vertex.setdefault(int(v), []).append(int(e))
    corner_of = dict.fromkeys(cg.corners.tolist(), True)
    stay = np.zeros(len(pinned), bool)
    stay[list(keep)] = True
    for i in np.flatnonzero(~pinned & emb.layout.is_corner & ~stay):
        # a layout corner at a feature corner (carried from another level of a coarse-to-fine
        # run lands beside it) is pinned there, written as a projected cage corner is
        f = int(face[i])
        near = [int(v) for v in mesh.F[f] if v in corner_of]
        near = [v for v in near if np.linalg.norm(mesh.V[v] - X[i]) <= tolerance]
        if near:
            k = int(np.flatnonzero(mesh.F[f] == near[0])[0])
            bary[i] = push_inside(np.eye(3)[[k]], NODE_MARGIN)[0]
            snapped.append(int(i))
            pinned[i] = True
    for i in np.flatnonzero((e_on < 0) & ~pinned & ~stay):
        f = int(face[i])
        best = None
        # the crease edges at the face's vertices: a node beside a crease vertex sits in a face
        # of that vertex, not always in a face of the crease edge itself
        for e in {e for v in mesh.F[f] for e in at_vertex.get(int(v), ())}:
            A, B = mesh.V[mesh.E[e, 0]], mesh.V[mesh.E[e, 1]]
            D = B - A
            t = float(np.clip((X[i] - A) @ D / (D @ D), 0.0, 1.0))
            dist = float(np.linalg.norm(A + t * D - X[i]))
            if dist <= tolerance and (best is None or dist < best[0]):
                best = (dist, e, t)
        if best is None:
            continue
        _, e, t = best
        t = float(np.clip(t, NODE_MARGIN, 1.0 - NODE_MARGIN))
        near = min(mesh.EF[e], key=lambda g, f=f: _walk_length(mesh, f, int(g)))
        p = cg.points(np.array([e]), np.array([t]), np.array([int(near)]))
        face[i], bary[i] = p.face[0], p.bary[0]
        snapped.append(int(i))
    if not snapped:
        return None, np.zeros(0, np.int64)
    seg = emb.layout.segments
    sleeves = [sleeve_between(mesh, sl, face[a], face[b]) for sl, (a, b) in zip(emb.sleeves, seg)]
    out = type(emb)(mesh, emb.layout, SurfacePoints(face, bary), sleeves, solver=emb.solver)
    return out, np.asarray(snapped, np.int64)


def _walk_length(mesh, f: int, g: int) -> float:
    """Faces on the way from ``f`` to ``g`` around a shared vertex (infinite: none shared)."""
    walk = mesh.fan_walk(f, g)
    return np.inf if walk is None else len(walk)


def crease_report(emb, snapped: np.ndarray) -> str:
    """One line on what the crease constraints hold of ``emb``: the curves, the nodes snapped
    (``snapped``, from :func:`snap_to_creases`), on a crease or pinned at a feature corner, and
    the arcs that follow a curve."""
    cg = creases_of(emb.mesh)
    if cg is None:
        return "crease constraints: the surface has no crease above the feature angle"
    e_on, _ = cg.locate(emb.nodes)
    pinned = cg.pinned(emb.nodes)
    return (
        f"crease constraints: {cg.num_curves} curve(s) of {int(cg.is_crease.sum())} crease "
        f"edges; {len(snapped)} node(s) snapped, {int((e_on >= 0).sum())} on a crease, "
        f"{int(pinned.sum())} at a feature corner; {int(emb.feature_arcs.sum())} of "
        f"{emb.layout.num_arcs} arcs follow a crease"
    )
