"""Local chords for the automatic layout: pairs of quads merged into 2 x 1 patches with T-junctions.

A pure-quad layout ties opposite sides of every patch, so its chords (dual loops,
:mod:`layoutopt.layout.chords`) run around the whole surface: the automatic bunny layout has 3,
one of them holding 288 of its 300 arcs (``docs/evaluation.md``, issue 21). One integer per
chord then gives a long and a short patch of the chord the same number of quads across, and the
cells of one of them are stretched.

Merging two quads ``A`` and ``B`` that share an edge ``(u, v)`` into one patch removes that arc
and makes ``u`` and ``v`` T-junctions of the merged patch (paper, Appendix B): its two long sides
are two arcs each, and the chord integers on them are tied only by the sum ``k(A side at u) +
k(B side at u) = k(A side at v) + k(B side at v)``
(:func:`~layoutopt.layout.chords.chord_equations`). The dual loops crossing ``A`` and ``B``
between those sides are cut there, and a chord cut twice falls apart; the loop running through
``A`` and ``B`` along the removed arc goes on. :func:`localize_chords` takes the merges greedily,
each time the one that lowers most the spread of the arc lengths within the chords,

    ``sum_c sum_{a in c} (log L_a - mean_{b in c} log L_b)^2``

(``L_a`` the arc's cage edge length), since one integer fits a chord whose arcs are equally long,
until no merge lowers it by :data:`MIN_GAIN` of its initial value or :data:`MAX_MERGED` of the
quads are merged. A merge needs

* ``u`` and ``v`` of valence 4 (each becomes a valence-3 T-junction, whose bar the merged patch
  is; a valence-3 vertex would be left with two patches),
* ``A`` and ``B`` not merged already (merged patches are 2 x 1) and ``u``, ``v`` no T-junction
  yet,
* the merged patch's sides straight through ``u`` and ``v`` (the angle between its two cage
  edges there at least :data:`MIN_STRAIGHT` degrees, the rule by which an OBJ cage's
  T-junctions are recognized, :data:`~layoutopt.layout.tjunctions.STRAIGHT_ANGLE`), so that it
  is a rectangle,
* ``A`` and ``B`` nearly coplanar (their normals within :data:`MAX_FOLD` degrees), so that no
  crease of the surface the two quads follow ends up inside a patch.

Every merge removes an arc and keeps every other one, so the arcs of the result are a subset of
the input's: a cage whose projection embeds validly still does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.tjunctions import STRAIGHT_ANGLE

#: Smallest angle (degrees) of a merged patch's boundary at a T-junction.
MIN_STRAIGHT = STRAIGHT_ANGLE

#: Largest angle (degrees) between the normals of two quads that may merge.
MAX_FOLD = 30.0

#: A merge is taken only when it lowers the spread by at least this fraction of the initial one.
MIN_GAIN = 0.002

#: Most quads merged, as a fraction of the quads (two per merge).
MAX_MERGED = 0.4


@dataclass
class LocalChords:
    """A layout from :func:`localize_chords`.

    Attributes
    ----------
    polygons : list of list of int
        The patches: the unmerged quads in their order, each merged pair at the place of its
        first quad as one hexagon ``[v, a1, a2, u, b1, b2]`` (the orientation of the quads).
    tjunctions : dict of int to int
        ``{node: patch}``: the two T-junctions ``u``, ``v`` of every merged patch.
    merged : list of tuple of int
        The pairs of input quads merged, in the order taken.
    spread : tuple of float
        The spread of the module docstring before and after.
    chords : tuple of int
        The number of chords before and after.
    largest : tuple of int
        Arcs of the largest chord before and after.
    """

    polygons: list[list[int]]
    tjunctions: dict[int, int]
    merged: list[tuple[int, int]]
    spread: tuple[float, float]
    chords: tuple[int, int]
    largest: tuple[int, int]


def localize_chords(
    Vc: np.ndarray,
    quads: list[list[int]] | np.ndarray,
    min_straight: float = MIN_STRAIGHT,
    max_fold: float = MAX_FOLD,
    min_gain: float = MIN_GAIN,
    max_merged: float = MAX_MERGED,
) -> LocalChords:
    """Merge pairs of quads of a closed pure-quad cage into 2 x 1 patches with T-junctions
    where that makes the chords' arcs more alike (the module docstring).

    Parameters
    ----------
    Vc : (k, 3) array of float
        Cage vertices.
    quads : (q, 4) array of int or list of list of int
        The quads, consistently oriented.
    min_straight, max_fold : float
        :data:`MIN_STRAIGHT`, :data:`MAX_FOLD` (degrees).
    min_gain, max_merged : float
        :data:`MIN_GAIN`, :data:`MAX_MERGED`.

    Returns
    -------
    LocalChords

    Raises
    ------
    LayoutError
        A polygon that is not a quad, or an edge not shared by exactly two quads.

    Examples
    --------
    >>> local = localize_chords(lay.Vc, lay.polygons)
    >>> layout = Layout(len(lay.Vc), local.polygons, tjunctions=local.tjunctions)
    """
    Vc = np.asarray(Vc, dtype=np.float64)
    Q = np.asarray(quads, dtype=np.int64)
    if Q.ndim != 2 or Q.shape[1] != 4:
        raise LayoutError("localize_chords needs a pure-quad cage")
    # Edge ids: side i of quad q runs from its corner i to corner i + 1.
    sides = np.stack([Q, np.roll(Q, -1, axis=1)], axis=2).reshape(-1, 2)
    key, E = np.unique(np.sort(sides, axis=1), axis=0, return_inverse=True)
    E = E.reshape(-1, 4)
    owners: list[list[tuple[int, int]]] = [[] for _ in range(len(key))]
    for q in range(len(Q)):
        for i in range(4):
            owners[E[q, i]].append((q, i))
    if any(len(o) != 2 for o in owners):
        raise LayoutError("localize_chords needs a closed manifold cage (every edge in two quads)")
    logL = np.log(np.linalg.norm(Vc[key[:, 0]] - Vc[key[:, 1]], axis=1))
    valence = np.bincount(Q.ravel(), minlength=len(Vc))
    normal = np.cross(Vc[Q[:, 2]] - Vc[Q[:, 0]], Vc[Q[:, 3]] - Vc[Q[:, 1]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)

    merged: dict[int, tuple[int, int]] = {}
    order: list[tuple[int, int]] = []
    labels0 = _chord_labels(E, len(key), merged)
    s0 = spread = _spread(labels0, logL)
    candidates = [
        e
        for e in range(len(key))
        if _mergeable(e, owners, Q, Vc, valence, normal, min_straight, max_fold)
    ]
    while candidates and 2 * (len(order) + 1) <= max_merged * len(Q):
        trials = []
        for e in candidates:
            (a, i), (b, j) = owners[e]
            trial = {**merged, a: (i, b), b: (j, a)}
            trials.append(_spread(_chord_labels(E, len(key), trial), logL))
        best = int(np.argmin(trials))
        if spread - trials[best] <= min_gain * s0:  # also: no merge when all arcs match
            break
        spread, e = trials[best], candidates[best]
        (a, i), (b, j) = owners[e]
        merged[a], merged[b] = (i, b), (j, a)
        order.append((a, b))
        # a and b are taken; u and v are T-junctions now, their remaining arcs must stay.
        taken, ends = {a, b}, set(key[e].tolist())
        candidates = [
            f
            for f in candidates
            if not ({owners[f][0][0], owners[f][1][0]} & taken or set(key[f].tolist()) & ends)
        ]
    labels = _chord_labels(E, len(key), merged)
    polygons, tjunctions = _merged_polygons(Q, merged)
    return LocalChords(
        polygons,
        tjunctions,
        order,
        (s0, spread),
        (_num_chords(labels0), _num_chords(labels)),
        (_largest(labels0), _largest(labels)),
    )


def _chord_labels(E: np.ndarray, num_edges: int, merged: dict[int, tuple[int, int]]) -> np.ndarray:
    """(num_edges,) chord root of every edge, ``-1`` for the removed (shared) edges.

    ``E`` is the (q, 4) edge id of every quad's side; ``merged`` maps each merged quad to ``(its
    side on the shared edge, partner quad)``. An unmerged quad ties its opposite sides; a merged
    pair ties only its two far sides (the merged patch's short sides, one arc each).
    """
    parent = list(range(num_edges))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb

    removed = []
    for q, e in enumerate(E.tolist()):
        if q not in merged:
            union(e[0], e[2])
            union(e[1], e[3])
            continue
        side, other = merged[q]
        removed.append(e[side])
        if q < other:
            union(e[(side + 2) % 4], int(E[other, (merged[other][0] + 2) % 4]))
    out = np.array([find(x) for x in range(num_edges)], dtype=np.int64)
    out[removed] = -1
    return out


def _spread(labels: np.ndarray, logL: np.ndarray) -> float:
    """``sum_c sum_a (log L_a - mean_c log L)^2`` over the edges not removed (``labels >= 0``)."""
    keep = labels >= 0
    lab = np.unique(labels[keep], return_inverse=True)[1]
    x = logL[keep]
    mean = np.bincount(lab, weights=x) / np.bincount(lab)
    return float(((x - mean[lab]) ** 2).sum())


def _num_chords(labels: np.ndarray) -> int:
    return len(np.unique(labels[labels >= 0]))


def _largest(labels: np.ndarray) -> int:
    """Edges of the largest chord."""
    return int(np.unique(labels[labels >= 0], return_counts=True)[1].max())


def _mergeable(
    e: int,
    owners: list[list[tuple[int, int]]],
    Q: np.ndarray,
    Vc: np.ndarray,
    valence: np.ndarray,
    normal: np.ndarray,
    min_straight: float,
    max_fold: float,
) -> bool:
    """Whether the two quads of edge ``e`` may merge (the conditions of the module docstring)."""
    (a, i), (b, j) = owners[e]
    u, v = Q[a, i], Q[a, (i + 1) % 4]
    if valence[u] != 4 or valence[v] != 4:
        return False
    hexagon = _hexagon(Q, a, i, b, j)
    if len(set(hexagon)) != 6:
        return False
    if np.degrees(np.arccos(np.clip(normal[a] @ normal[b], -1.0, 1.0))) > max_fold:
        return False
    for t in (0, 3):  # v and u in the hexagon
        d1 = Vc[hexagon[t - 1]] - Vc[hexagon[t]]
        d2 = Vc[hexagon[(t + 1) % 6]] - Vc[hexagon[t]]
        c = d1 @ d2 / (np.linalg.norm(d1) * np.linalg.norm(d2))
        if np.degrees(np.arccos(np.clip(c, -1.0, 1.0))) < min_straight:
            return False
    return True


def _hexagon(Q: np.ndarray, a: int, i: int, b: int, j: int) -> list[int]:
    """Quads ``a`` and ``b`` joined across ``a``'s side ``i`` (``b``'s side ``j``):
    ``[v, a.., u, b..]``, ``(u, v)`` the shared edge in ``a``'s direction (``u`` is ``a``'s
    corner ``i``), in the quads' orientation."""
    qa, qb = Q[a].tolist(), Q[b].tolist()
    return [
        qa[(i + 1) % 4],
        qa[(i + 2) % 4],
        qa[(i + 3) % 4],
        qa[i],
        qb[(j + 2) % 4],
        qb[(j + 3) % 4],
    ]


def _merged_polygons(
    Q: np.ndarray, merged: dict[int, tuple[int, int]]
) -> tuple[list[list[int]], dict[int, int]]:
    """The patches of :class:`LocalChords` and their T-junctions ``{node: patch}``."""
    polygons: list[list[int]] = []
    tjunctions: dict[int, int] = {}
    for q in range(len(Q)):
        if q not in merged:
            polygons.append(Q[q].tolist())
            continue
        i, other = merged[q]
        if other < q:
            continue
        hexagon = _hexagon(Q, q, i, other, merged[other][0])
        tjunctions[hexagon[0]] = tjunctions[hexagon[3]] = len(polygons)
        polygons.append(hexagon)
    return polygons, dict(sorted(tjunctions.items()))
