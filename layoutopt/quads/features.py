"""How well a quad mesh keeps a surface's feature curves (issue 22, item 5).

Three measures. *Feature coverage*: the share of the crease length that lies within a tolerance
(:data:`COVERAGE_TOLERANCE` mean quad edges) of some quad edge, with the largest and median
distance from a crease point to the quad edges. *Straddling quads*: quads a crease runs through
rather than along (:func:`straddling_quads`). *Folded quads*: quads bent across a diagonal
(:func:`quad_folds`), which is what a quad straddling a crease looks like.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from layoutopt.quads.quality import quad_triangles
from layoutopt.surface.features import FeatureCurves, vector_angles

#: Crease points within this many mean quad edge lengths of a quad edge count as covered.
COVERAGE_TOLERANCE = 0.1

#: Fold thresholds in degrees reported by :func:`feature_summary`.
FOLD_THRESHOLDS = (30.0, 60.0)

#: Crease edges are sampled at spacing at most this fraction of the coverage tolerance, so the
#: covered length is exact to that fraction of a tolerance per crease-quad crossing.
SAMPLE_SPACING = 0.25


def quad_edges(Q: np.ndarray) -> np.ndarray:
    """(k, 2) int64: the distinct edges of quads ``Q`` (m, 4), each sorted."""
    Q = np.asarray(Q, dtype=np.int64)
    E = np.sort(np.stack([Q, np.roll(Q, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    return np.unique(E, axis=0)


def quad_folds(V: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(m,) float64: each quad's fold in degrees, 0 for a planar quad.

    A quad ``a b c d`` splits into two triangles along either diagonal (``a b c + a c d`` or
    ``a b d + b c d``); the fold of a split is the angle between its two triangles' normals. The
    quad's fold is the larger of the two, so it does not depend on which vertex the quad starts
    at, and a quad bent along either diagonal (straddling a crease) shows the bend. A zero-area
    triangle has a zero normal and contributes a fold of 0 (:func:`vector_angles`).
    """
    P = np.asarray(V, dtype=np.float64)[np.asarray(Q, dtype=np.int64)]
    a, b, c, d = (P[:, i] for i in range(4))
    fold_ac = vector_angles(np.cross(b - a, c - a), np.cross(c - a, d - a))
    fold_bd = vector_angles(np.cross(b - a, d - a), np.cross(c - b, d - b))
    return np.maximum(fold_ac, fold_bd)


def straddling_quads(V: np.ndarray, Q: np.ndarray, X: np.ndarray, tol: float) -> np.ndarray:
    """The quads a crease runs through: those whose surface holds the nearest point of a crease
    point farther than ``tol`` from all four of its edges.

    A crease that quad edges follow has every point within ``tol`` of an edge; one that cuts
    across a quad, or that the quads chamfer (then its points are nearest to a quad's inside),
    marks that quad.

    Parameters
    ----------
    V : (n, 3) array of float
    Q : (m, 4) array of int
    X : (s, 3) array of float
        Crease points (:func:`crease_samples`).
    tol : float
        Distance to a quad edge that still counts as on it.

    Returns
    -------
    (k,) int64
        Sorted ids of the straddling quads.
    """
    import igl

    V = np.asarray(V, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.int64)
    Vt, Ft = quad_triangles(V, Q)
    _, tri, C = igl.point_mesh_squared_distance(np.asarray(X, np.float64), Vt, Ft)
    quad = np.asarray(tri, np.int64) // 4  # quad_triangles: four triangles per quad, in order
    P = V[Q[quad]]
    d = np.min([_point_segment(C, P[:, k], P[:, (k + 1) % 4]) for k in range(4)], axis=0)
    return np.unique(quad[d > tol])


def crease_samples(
    P: np.ndarray, edges: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Points along feature edges and the crease length each stands for.

    Each edge of length ``l`` is cut into ``ceil(l / spacing)`` equal pieces, sampled at their
    midpoints; the edges' end points are added with weight 0 (they count for the largest
    distance, not for the covered length).

    Returns
    -------
    X : (s, 3) float64
    w : (s,) float64
        Sum of ``w`` is the total length of ``edges``.
    """
    A, B = P[edges[:, 0]], P[edges[:, 1]]
    length = np.linalg.norm(B - A, axis=1)
    pieces = np.maximum(1, np.ceil(length / spacing)).astype(np.int64)
    e = np.repeat(np.arange(len(edges)), pieces)
    start = np.repeat(np.cumsum(pieces) - pieces, pieces)
    t = (np.arange(len(e)) - start + 0.5) / pieces[e]
    X = A[e] + t[:, None] * (B - A)[e]
    ends = P[np.unique(edges)]
    return np.concatenate([X, ends]), np.concatenate([(length / pieces)[e], np.zeros(len(ends))])


def distance_to_segments(X: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(s,) exact distance from each point of ``X`` (s, 3) to the nearest segment ``A[i] B[i]``.

    The nearest midpoint bounds the answer from above by ``r``; a segment within ``r`` has its
    midpoint within ``r + L/2`` (``L`` the longest segment), so only those are measured.
    """
    M = 0.5 * (A + B)
    half = 0.5 * float(np.linalg.norm(B - A, axis=1).max())
    tree = cKDTree(M)
    r, _ = tree.query(X)
    candidates = tree.query_ball_point(X, r + half + 1e-12 * (1.0 + r))
    counts = np.array([len(c) for c in candidates])
    point = np.repeat(np.arange(len(X)), counts)
    seg = np.concatenate([np.asarray(c, np.int64) for c in candidates])
    d = _point_segment(X[point], A[seg], B[seg])
    out = np.full(len(X), np.inf)
    np.minimum.at(out, point, d)
    return out


def _point_segment(X: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    AB = B - A
    t = np.einsum("ij,ij->i", X - A, AB) / np.maximum(np.einsum("ij,ij->i", AB, AB), 1e-300)
    return np.linalg.norm(X - (A + np.clip(t, 0.0, 1.0)[:, None] * AB), axis=1)


def feature_summary(
    V: np.ndarray, Q: np.ndarray, surface_V: np.ndarray, curves: FeatureCurves | None
) -> dict:
    """Feature coverage and folded quads of quads ``(V, Q)`` on a surface with ``curves``.

    Parameters
    ----------
    V : (n, 3) array of float
    Q : (m, 4) array of int
    surface_V : (k, 3) array of float
        Vertices of the triangle surface the curves index, in the quads' coordinates.
    curves : FeatureCurves or None
        None (features off) or empty: the coverage keys are None.

    Returns
    -------
    dict
        :meth:`FeatureCurves.summary`'s counts and length (zeros without features);
        ``feature_coverage`` (share of the crease length within :data:`COVERAGE_TOLERANCE` mean
        quad edges of a quad edge, in ``[0, 1]``), ``feature_distance_max`` and
        ``feature_distance_median`` (from crease points to the quad edges, in mean quad edges);
        ``straddling`` (:func:`straddling_quads` at the coverage tolerance);
        ``folded_30`` and ``folded_60`` (quads of :func:`quad_folds` above those degrees).

    Examples
    --------
    >>> s = feature_summary(quads.V, quads.Q, mesh.V, detect_features(mesh))
    >>> s["feature_coverage"], s["folded_30"]
    """
    V = np.asarray(V, dtype=np.float64)
    folds = quad_folds(V, Q)
    out: dict = {"feature_edges": 0, "feature_chains": 0, "feature_loops": 0}
    out |= {"feature_corners": 0, "feature_length": 0.0}
    out |= dict.fromkeys(
        ("feature_coverage", "feature_distance_max", "feature_distance_median", "straddling")
    )
    if curves is not None and curves.num_edges:
        E = quad_edges(Q)
        h = float(np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1).mean())
        tol = COVERAGE_TOLERANCE * h
        X, w = crease_samples(np.asarray(surface_V, np.float64), curves.edges, SAMPLE_SPACING * tol)
        d = distance_to_segments(X, V[E[:, 0]], V[E[:, 1]])
        out |= curves.summary()
        out["feature_coverage"] = float(w[d <= tol].sum() / w.sum())
        out["feature_distance_max"] = float(d.max() / h)
        out["feature_distance_median"] = float(_weighted_median(d, w) / h)
        out["straddling"] = len(straddling_quads(V, Q, X, tol))
    out |= {f"folded_{t:g}": int((folds > t).sum()) for t in FOLD_THRESHOLDS}
    return out


def _weighted_median(x: np.ndarray, w: np.ndarray) -> float:
    """The value below which half the weight lies (the crease length's median distance)."""
    order = np.argsort(x)
    c = np.cumsum(w[order])
    return float(x[order][np.searchsorted(c, 0.5 * c[-1])])
