"""A user's layout snapped onto the feature curves (issue 22, item 2).

Nodes near a crease edge move onto it (becoming crease points, ``docs/contracts.md``) when the
snapped embedding is valid; otherwise the layout is used as given, with a one-line notice.
"""

from __future__ import annotations

import numpy as np

from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.creases import creases_of
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints

#: With crease constraints, nodes this close to a crease (unit-area units: a projected cage
#: corner sits ``NODE_MARGIN`` of its face inside it) snap onto it.
CREASE_SNAP = 2e-3


def snap_to_creases(emb, tolerance: float):
    """Nodes within ``tolerance`` of a crease edge (and not at a feature corner) moved onto it,
    in their own face (a face of that edge), when the result is valid.

    Returns
    -------
    Embedding, (k,) int64, str
        The snapped embedding (``emb`` itself when nothing snapped or the result is invalid), the
        ids of the snapped nodes, and a one-line notice (empty when all went well).
    """
    out, snapped = snapped_embedding(emb, tolerance)
    if out is None:
        return emb, np.zeros(0, np.int64), ""
    try:
        ok = build_overlay(out).is_valid
    except Exception as exc:  # noqa: BLE001  (any failure leaves the layout unsnapped)
        ok, why = False, str(exc)
    else:
        why = "" if ok else build_overlay(out).reason
    if not ok:
        return (
            emb,
            np.zeros(0, np.int64),
            f"layout not snapped onto the feature curves ({len(snapped)} node(s) near them): "
            f"the snapped embedding would be invalid ({why})",
        )
    return out, snapped, ""


def snapped_embedding(emb, tolerance: float):
    """The embedding with its nodes within ``tolerance`` of a crease edge (and not at a feature
    corner) moved onto it, valid or not, and the ids of those nodes: ``(None, ids)`` when the
    mesh has no creases attached or no node is near one."""
    cg = creases_of(emb.mesh)
    if cg is None:
        return None, np.zeros(0, np.int64)
    mesh = emb.mesh
    X = emb.node_positions()
    face, bary = emb.nodes.face.copy(), emb.nodes.bary.copy()
    e_on, _ = cg.locate(emb.nodes)
    pinned = cg.pinned(emb.nodes)
    snapped = []
    for i in np.flatnonzero((e_on < 0) & ~pinned):
        f = int(face[i])
        best = None
        for lo in range(3):
            e = int(mesh.FE[f, lo])
            if not cg.is_crease[e]:
                continue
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
        p = cg.points(np.array([e]), np.array([t]), np.array([f]))
        bary[i] = p.bary[0]
        snapped.append(int(i))
    if not snapped:
        return None, np.zeros(0, np.int64)
    out = type(emb)(mesh, emb.layout, SurfacePoints(face, bary), emb.sleeves, solver=emb.solver)
    return out, np.asarray(snapped, np.int64)
