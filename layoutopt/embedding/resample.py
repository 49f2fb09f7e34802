"""Arc resampling and sample collapse (paper Section 6, "Arc Resampling").

New samples are placed at uniform arc length along each arc's current piecewise-geodesic
embedding; the sleeves of the new segments are cut from the arc's concatenated sleeve, so the
homotopy class of every arc is kept exactly. Corners never move and never merge; T-junctions
(paper, Appendix B) are corners of the layout (arc ends of valence 3), so they are kept the same
way, and keep their bar patch. The new samples of a boundary arc are boundary points
(:func:`~layoutopt.embedding.boundary.place_on_boundary`).
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.boundary import place_on_boundary
from layoutopt.embedding.creases import place_on_creases
from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import EmbeddingError
from layoutopt.layout.layout import Layout
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints, barycentric, push_inside


def _dedupe(faces: np.ndarray) -> np.ndarray:
    keep = np.ones(len(faces), bool)
    keep[1:] = faces[1:] != faces[:-1]
    return faces[keep]


def resample(
    emb: Embedding, spacing: float, collapse_length: float = 0.0, min_segments: int = 2
) -> Embedding:
    """Return an embedding whose arcs carry uniformly spaced samples.

    Parameters
    ----------
    emb : Embedding
    spacing : float
        Target distance between consecutive nodes along an arc (unit-area surface: about 0.03).
    collapse_length : float
        Arcs get no more samples than keep segments at least this long, down to ``min_segments``.
    min_segments : int
        Every arc is split into at least this many segments. With at least one sample per arc,
        two arcs never join the same pair of nodes directly (a :class:`Layout` has no multi-edges).
    """
    mesh, lay = emb.mesh, emb.layout
    corners = np.flatnonzero(lay.is_corner)
    new_id = {int(c): i for i, c in enumerate(corners)}
    faces_out, points_out = [], []
    n_nodes = len(corners)
    arc_chains, arc_sleeves = [], []
    X_all, rows, sleeve_faces, face_ptr = _arc_geometries(emb)
    for a in range(lay.num_arcs):
        # The arc's polyline through its nodes and crossings, and the face of each piece.
        P, pf = X_all[rows[a] : rows[a + 1]], sleeve_faces[face_ptr[a] : face_ptr[a + 1]]
        seg_len = np.linalg.norm(np.diff(P, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        L = cum[-1]
        n_seg = max(min_segments, int(round(L / spacing)))
        if collapse_length > 0:
            n_seg = max(min_segments, min(n_seg, int(L // collapse_length)))
        targets = L * np.arange(1, n_seg) / n_seg
        piece = np.clip(np.searchsorted(cum, targets, side="right") - 1, 0, len(pf) - 1)
        w = (targets - cum[piece]) / np.maximum(seg_len[piece], 1e-300)
        points_out.append((1 - w)[:, None] * P[piece] + w[:, None] * P[piece + 1])
        faces_out.append(pf[piece])
        chain = lay.arcs[a]
        ids = list(range(n_nodes, n_nodes + len(targets)))
        n_nodes += len(targets)
        arc_chains.append([new_id[int(chain[0])], *ids, new_id[int(chain[-1])]])
        cuts = np.concatenate([[0], piece, [len(pf) - 1]])
        arc_sleeves.append([_dedupe(pf[cuts[i] : cuts[i + 1] + 1]) for i in range(len(cuts) - 1)])
    face = np.concatenate(faces_out)
    bary = barycentric(mesh, face, np.concatenate(points_out))
    bary = push_inside(np.clip(bary, 0.0, 1.0), NODE_MARGIN)
    if lay.num_boundary_loops or emb.feature_arcs.any():
        arc_of = np.repeat(np.arange(lay.num_arcs), [len(p) for p in points_out])
        if lay.num_boundary_loops:
            face, bary = place_on_boundary(emb, np.concatenate(points_out), arc_of, face, bary)
        face, bary = place_on_creases(emb, np.concatenate(points_out), arc_of, face, bary)
    nodes = SurfacePoints(
        np.concatenate([emb.nodes.face[corners], face]),
        np.concatenate([emb.nodes.bary[corners], bary]),
    )
    for chain, sleeves in zip(arc_chains, arc_sleeves):
        for k, (x, y) in enumerate(zip(chain[:-1], chain[1:])):
            sleeves[k] = sleeve_between(mesh, sleeves[k], nodes.face[x], nodes.face[y])
    return _rebuild(emb, nodes, n_nodes, arc_chains, arc_sleeves, new_id)


def sleeve_between(mesh, sleeve: np.ndarray, start: int, end: int) -> np.ndarray:
    """``sleeve`` extended to start in face ``start`` and end in face ``end``, each joined to it
    around a vertex they share (:meth:`~layoutopt.surface.mesh.TriMesh.fan_walk`). A node on a
    crease edge is stored in one face of the edge while its arc may leave through another face
    at it, and a snapped node or a feature arc's new sample moves onto its crease edge, out of
    the face its sleeves were cut in; the walk keeps the sleeve a walk of adjacent faces and
    its homotopy class."""
    if sleeve[0] != start:
        sleeve = np.concatenate([_around(mesh, start, int(sleeve[0]))[:-1], sleeve])
    if sleeve[-1] != end:
        sleeve = np.concatenate([sleeve, _around(mesh, int(sleeve[-1]), end)[1:]])
    return sleeve


def _around(mesh, f: int, g: int) -> list[int]:
    walk = mesh.fan_walk(f, g)
    if walk is None:
        raise EmbeddingError(f"faces {f} and {g} share no vertex to join a sleeve around")
    return walk


def _arc_geometries(emb: Embedding) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`Embedding.arc_geometry` of every arc, in flat arrays.

    Returns
    -------
    X : (A + K + S, 3) array
        Per arc its first node, then per segment its crossings and its end node.
    rows : (A + 1,) int array
        Arc ``a``'s polyline is ``X[rows[a]:rows[a + 1]]``.
    faces : (K + S,) int array
        The sleeves, in segment order: the face of each piece of the polylines.
    face_ptr : (A + 1,) int array
        Arc ``a``'s pieces lie in ``faces[face_ptr[a]:face_ptr[a + 1]]``.
    """
    lay, paths = emb.layout, emb.paths
    arc, off = lay.segment_arc, paths.offsets
    S, K = len(arc), int(off[-1])
    seg = np.arange(S)
    first = np.searchsorted(arc, np.arange(lay.num_arcs))
    X = np.empty((lay.num_arcs + K + S, 3))
    start = np.arange(lay.num_arcs) + off[first] + first
    X[start] = paths.a[first].positions(emb.mesh)
    X[arc[paths.segment] + 1 + np.arange(K) + paths.segment] = paths.crossing_points()
    X[arc + 1 + off[1:] + seg] = paths.b.positions(emb.mesh)
    rows = np.append(start, len(X))
    face_ptr = np.append(paths.face_offsets[first], len(paths.faces))
    return X, rows, paths.faces, face_ptr


def arc_lengths(emb: Embedding) -> np.ndarray:
    """(A,) embedded length of every arc (the sum of its segments' geodesic lengths)."""
    lay = emb.layout
    return np.bincount(lay.segment_arc, weights=emb.paths.lengths, minlength=lay.num_arcs)


def layout_spacing(emb: Embedding, segments_per_arc: int = 3) -> float:
    """Sample spacing that splits the median arc of ``emb`` into ``segments_per_arc`` segments.

    The paper asks for "a target edge length dependent on the input surface" (Section 7) and uses
    about 0.03 on unit-area surfaces for layouts of 100 to 200 patches, whose arcs are 0.05 to
    0.1 long: two to three segments per arc. Scaling the spacing with the layout keeps that
    resolution for coarse layouts too (a cube layout's arcs are ten times longer), where a fixed
    0.03 puts a dozen samples on every arc and the optimizer crawls.

    Examples
    --------
    >>> emb = resample(emb, layout_spacing(emb))
    """
    if segments_per_arc < 1:
        raise ValueError(f"segments_per_arc must be at least 1, got {segments_per_arc}")
    return float(np.median(arc_lengths(emb))) / segments_per_arc


def sample_turn_angles(emb: Embedding) -> np.ndarray:
    """(N,) angle in degrees between the two directions in which an arc leaves each sample node
    (180 for a straight arc, near 0 where the arc doubles back on itself); NaN at corners."""
    lay, paths = emb.layout, emb.paths
    P = emb.node_positions()
    C = paths.crossing_points()
    seg, off = lay.segments, paths.offsets
    has = off[1:] > off[:-1]
    after_a = np.where(has[:, None], C[np.minimum(off[:-1], len(C) - 1)], P[seg[:, 1]])
    before_b = np.where(has[:, None], C[np.maximum(off[1:] - 1, 0)], P[seg[:, 0]])
    # A sample ends exactly one segment of its arc and starts the next one.
    n = np.flatnonzero(~lay.is_corner)
    seg_in = np.empty(lay.num_nodes, np.int64)
    seg_out = np.empty(lay.num_nodes, np.int64)
    seg_in[seg[:, 1]] = np.arange(len(seg))
    seg_out[seg[:, 0]] = np.arange(len(seg))
    u = before_b[seg_in[n]] - P[n]
    w = after_a[seg_out[n]] - P[n]
    cos = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
    angle = np.full(lay.num_nodes, np.nan)
    angle[n] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return angle


def collapse_samples(
    emb: Embedding, min_length: float, min_angle: float = 0.0
) -> tuple[Embedding, np.ndarray]:
    """Remove samples closer than ``min_length`` (along the arc) to a neighbour, and samples where
    the arc turns back on itself (turn angle below ``min_angle`` degrees).

    Both make arcs cross after the next update (paper Section 6: "we remove sample nodes whose
    geodesic distance to an adjacent node falls below a threshold"); a doubled-back sample also
    has a huge gradient that stalls the step size of every other node. Corners are never
    removed, and every arc keeps at least one sample (its middle one) so that no two arcs join
    the same pair of nodes directly.

    Returns
    -------
    Embedding
        ``emb`` itself when nothing collapses.
    keep : (N',) int array
        Old ids of the kept nodes, in their new order.
    """
    lay = emb.layout
    lengths = emb.paths.lengths
    drop = np.zeros(lay.num_nodes, bool)
    if min_angle > 0:
        drop |= sample_turn_angles(emb) < min_angle
    # The walk below drops a sample only after a segment shorter than min_length.
    short_arcs = np.unique(lay.segment_arc[lengths < min_length])
    for a in short_arcs:
        chain, segs = lay.arcs[a], lay.arc_segments[a]
        acc = 0.0
        for j in range(1, len(chain) - 1):
            acc += lengths[segs[j - 1]]
            if acc < min_length or (j == len(chain) - 2 and lengths[segs[j]] < min_length):
                drop[chain[j]] = True
            elif not drop[chain[j]]:
                acc = 0.0
    if drop.any():
        # An arc left without samples keeps its middle one, chain[len(chain) // 2]: segments come
        # grouped by arc, in order along it, and all but an arc's last one end at a sample.
        seg, arc, na = lay.segments, lay.segment_arc, lay.num_arcs
        first = np.searchsorted(arc, np.arange(na))
        nseg = np.bincount(arc, minlength=na)
        inner = np.flatnonzero(arc[1:] == arc[:-1])
        kept = np.bincount(arc[inner], ~drop[seg[inner, 1]], na)
        bare = np.flatnonzero((nseg > 1) & (kept == 0))
        drop[seg[first[bare] + (nseg[bare] + 1) // 2 - 1, 1]] = False
    keep = np.flatnonzero(~drop)
    if not drop.any():
        return emb, keep
    new_id = {int(v): i for i, v in enumerate(keep)}
    sleeves = emb.sleeves
    arc_chains, arc_sleeves = [], []
    for a in range(lay.num_arcs):
        chain, segs = lay.arcs[a], lay.arc_segments[a]
        kept = [j for j in range(len(chain)) if not drop[chain[j]]]
        arc_chains.append([new_id[int(chain[j])] for j in kept])
        arc_sleeves.append(
            [
                _dedupe(np.concatenate([sleeves[int(s)] for s in segs[j0:j1]]))
                for j0, j1 in zip(kept[:-1], kept[1:])
            ]
        )
    return _rebuild(emb, emb.nodes[keep], len(keep), arc_chains, arc_sleeves, new_id), keep


def _rebuild(
    emb: Embedding,
    nodes: SurfacePoints,
    n_nodes: int,
    arc_chains: list[list[int]],
    arc_sleeves: list[list[np.ndarray]],
    new_id: dict[int, int],
) -> Embedding:
    """New layout from the same patches with new arc chains, sleeves matched by node pair;
    ``new_id`` maps old node ids to new ones (at least for every corner)."""
    lay = emb.layout
    polygons = []
    for cycle in lay.patches:
        poly: list[int] = []
        for arc, sign in cycle:
            chain = arc_chains[arc] if sign > 0 else arc_chains[arc][::-1]
            poly += chain[:-1]
        polygons.append(poly)
    sleeve_of = {}
    for chain, sleeves in zip(arc_chains, arc_sleeves):
        for (x, y), sl in zip(zip(chain[:-1], chain[1:]), sleeves):
            sleeve_of[(x, y)] = sl
            sleeve_of[(y, x)] = sl[::-1]
    is_open = lay.num_boundary_loops > 0
    # valence-2 boundary corners stay corners: they are the ends of the new arc chains
    ends = sorted({c for chain in arc_chains for c in (chain[0], chain[-1])}) if is_open else ()
    tjunctions = {new_id[v]: p for v, p in lay.tjunctions.items()}
    layout = Layout(n_nodes, polygons, ends, is_open, tjunctions=tjunctions)
    sleeves = [sleeve_of[(int(a), int(b))] for a, b in layout.segments]
    return Embedding(emb.mesh, layout, nodes, sleeves, solver=emb.solver)
