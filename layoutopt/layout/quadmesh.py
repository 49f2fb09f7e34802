"""Closed pure-quad meshes as half-edge arrays: valences, straight continuations, polychords.

Conventions (every array is numpy, vertex and face ids are 0-based):

* ``V`` is ``(n, 3)`` float64, ``Q`` is ``(m, 4)`` int64, quads counter-clockwise seen from outside.
* Half-edge ``h = 4 f + i`` runs from ``Q[f, i]`` to ``Q[f, (i + 1) % 4]``; its quad ``f`` lies on
  its left. ``he_next[h] = 4 f + (i + 1) % 4``, ``he_twin[h]`` runs the other way in the quad
  across, ``he_vertex[h]`` is the origin, ``he_face[h] = f``.
* ``edges (E, 2)`` with ``edges[e, 0] < edges[e, 1]``; ``he_edge[h]`` the edge of half-edge ``h``.
* A vertex is *regular* when it has valence 4. Going *straight through* a regular vertex means
  leaving it along the edge opposite the one it was entered by (two edges further in its
  rotation): :attr:`QuadMesh.straight`.
* A *polychord* (dual loop) is the cyclic sequence of quads met by walking from an edge to the
  opposite edge of each quad; every edge lies on exactly one polychord (:attr:`edge_chord`).

These are the combinatorics the layout initializers of :mod:`~layoutopt.layout.init.base_complex`
and :mod:`~layoutopt.layout.init.motorcycle` work on; nothing here depends on a triangle surface.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import MeshError


class QuadMesh:
    """A validated, closed, connected, consistently oriented 2-manifold pure-quad mesh.

    Parameters
    ----------
    V : (n, 3) array of float
        Vertex positions.
    Q : (m, 4) array of int, or list of polygons
        Quads, counter-clockwise seen from outside. A list of polygons of other lengths is
        rejected with the count of triangles and n-gons it holds.
    name : str
        Shown in error messages.

    Raises
    ------
    MeshError
        Faces that are not quads, out-of-range indices, quads repeating a vertex, unused
        vertices, non-manifold edges or vertices, inconsistent orientation, boundary (not
        supported yet), several connected components; one line naming the first offender.

    Examples
    --------
    >>> from layoutopt.surface.shapes import cube_grid
    >>> L, ids = cube_grid(1)
    >>> Q = [[s[0, 0], s[1, 0], s[1, 1], s[0, 1]] for s in ids]
    >>> qm = QuadMesh(L, Q, name="cube")
    >>> qm.genus, qm.valence.tolist()
    (0, [3, 3, 3, 3, 3, 3, 3, 3])
    """

    def __init__(self, V: np.ndarray, Q: np.ndarray | list[list[int]], name: str = "quad mesh"):
        self.name = name
        self.Q = self._as_quads(Q)
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self._validate()

    # ------------------------------------------------------------------ validation
    def _fail(self, what: str) -> None:
        raise MeshError(f"{self.name}: {what}")

    def _as_quads(self, Q: np.ndarray | list[list[int]]) -> np.ndarray:
        if isinstance(Q, np.ndarray) and Q.ndim == 2:
            sides = np.full(len(Q), Q.shape[1])
        else:
            sides = np.array([len(p) for p in Q], dtype=np.int64)
        if len(sides) == 0:
            self._fail("has no faces")
        if (sides != 4).any():
            kinds = [
                (int((sides < 3).sum()), "faces with fewer than 3 vertices"),
                (int((sides == 3).sum()), "triangles"),
                (int((sides > 4).sum()), "n-gons with more than 4 sides"),
            ]
            found = ", ".join(f"{k} {what}" for k, what in kinds if k)
            self._fail(f"not a pure quad mesh: {found} among {len(sides)} faces")
        A = np.asarray(Q).reshape(-1, 4)
        if A.dtype.kind not in "iu" and not (
            A.dtype.kind == "f" and np.isfinite(A).all() and (A == np.round(A)).all()
        ):
            self._fail(f"quad vertex indices must be integers, got {A.dtype} values")
        return np.ascontiguousarray(A, dtype=np.int64)

    def _validate(self) -> None:
        V, Q = self.V, self.Q
        if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
            self._fail(f"vertex array has shape {V.shape}, expected (n, 3) with n > 0")
        if not np.isfinite(V).all():
            self._fail(
                f"vertex {int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])} is not finite"
            )
        if Q.min() < 0 or Q.max() >= len(V):
            bad = int(np.flatnonzero(((Q < 0) | (Q >= len(V))).any(axis=1))[0])
            self._fail(f"quad {bad} references a vertex outside 0..{len(V) - 1}")
        S = np.sort(Q, axis=1)
        rep = (S[:, 1:] == S[:, :-1]).any(axis=1)
        if rep.any():
            f = int(np.flatnonzero(rep)[0])
            self._fail(
                f"{int(rep.sum())} degenerate quad(s) repeat a vertex (first: quad {f} = "
                f"{Q[f].tolist()})"
            )
        used = np.zeros(len(V), bool)
        used[Q.ravel()] = True
        if not used.all():
            self._fail(
                f"{int((~used).sum())} vertices belong to no quad (first: vertex "
                f"{int(np.flatnonzero(~used)[0])})"
            )
        self._check_edges()
        fans = self._fans_per_vertex()
        if (fans > 1).any():
            v = int(np.flatnonzero(fans > 1)[0])
            self._fail(f"vertex {v} is non-manifold: its quads form {int(fans[v])} fans")
        ncomp, _ = connected_components(self._vertex_adjacency, directed=False)
        if ncomp != 1:
            self._fail(f"has {ncomp} connected components; a quad mesh must be connected")

    def _check_edges(self) -> None:
        n, a, b = len(self.V), self.he_vertex, self.he_tip
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        _, inv, count = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
        per_he = count[inv]
        if (per_he > 2).any():
            h = int(np.flatnonzero(per_he > 2)[0])
            self._fail(f"edge ({lo[h]}, {hi[h]}) is non-manifold: {int(per_he[h])} quads share it")
        _, dinv, dcount = np.unique(a * n + b, return_inverse=True, return_counts=True)
        same = dcount[dinv] > 1
        if same.any():
            h = int(np.flatnonzero(same)[0])
            f0, f1 = np.flatnonzero((a == a[h]) & (b == b[h])) // 4
            self._fail(
                f"inconsistently oriented: quads {f0} and {f1} both run edge {a[h]} -> {b[h]}"
            )
        if (per_he == 1).any():
            h = int(np.flatnonzero(per_he == 1)[0])
            self._fail(
                f"has boundary: {int((per_he == 1).sum())} edges belong to one quad only (first: "
                f"({lo[h]}, {hi[h]})); quad meshes with boundary are not supported yet"
            )

    def _fans_per_vertex(self) -> np.ndarray:
        # The outgoing half-edges of a vertex, linked to the next one around it (twin of the
        # previous half-edge), form one cycle per fan of quads.
        H = self.num_halfedges
        rot = self.he_twin[self.he_prev]
        A = sp.coo_matrix((np.ones(H), (np.arange(H), rot)), shape=(H, H))
        _, label = connected_components(A, directed=False)
        pairs = np.unique(np.stack([self.he_vertex, label], axis=1), axis=0)
        return np.bincount(pairs[:, 0], minlength=self.num_vertices)

    @cached_property
    def _vertex_adjacency(self) -> sp.csr_matrix:
        n = self.num_vertices
        return sp.coo_matrix(
            (np.ones(self.num_halfedges), (self.he_vertex, self.he_tip)), shape=(n, n)
        ).tocsr()

    # ------------------------------------------------------------------ sizes
    @property
    def num_vertices(self) -> int:
        return len(self.V)

    @property
    def num_quads(self) -> int:
        return len(self.Q)

    @property
    def num_halfedges(self) -> int:
        return 4 * len(self.Q)

    @property
    def num_edges(self) -> int:
        return self.num_halfedges // 2

    @property
    def euler_characteristic(self) -> int:
        return self.num_vertices - self.num_edges + self.num_quads

    @property
    def genus(self) -> int:
        return (2 - self.euler_characteristic) // 2

    # ------------------------------------------------------------------ half-edges
    @cached_property
    def he_vertex(self) -> np.ndarray:
        """(H,) origin vertex of each half-edge."""
        return self.Q.ravel()

    @cached_property
    def he_tip(self) -> np.ndarray:
        """(H,) end vertex of each half-edge."""
        return np.roll(self.Q, -1, axis=1).ravel()

    @cached_property
    def he_face(self) -> np.ndarray:
        """(H,) quad on the left of each half-edge."""
        return np.repeat(np.arange(self.num_quads, dtype=np.int64), 4)

    @cached_property
    def he_next(self) -> np.ndarray:
        """(H,) next half-edge counter-clockwise in the same quad."""
        h = np.arange(self.num_halfedges, dtype=np.int64)
        return h - h % 4 + (h + 1) % 4

    @cached_property
    def he_prev(self) -> np.ndarray:
        """(H,) previous half-edge in the same quad."""
        h = np.arange(self.num_halfedges, dtype=np.int64)
        return h - h % 4 + (h + 3) % 4

    @cached_property
    def _edge_data(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n, a, b = self.num_vertices, self.he_vertex, self.he_tip
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        codes, he_edge = np.unique(lo * n + hi, return_inverse=True)
        edges = np.stack(np.divmod(codes, n), axis=1).astype(np.int64)
        # Each edge has one half-edge per direction (checked); sorting by (edge, direction)
        # pairs them up.
        order = np.lexsort((a > b, he_edge))
        twin = np.empty(self.num_halfedges, dtype=np.int64)
        twin[order[0::2]], twin[order[1::2]] = order[1::2], order[0::2]
        return edges, he_edge.astype(np.int64), twin

    @property
    def he_twin(self) -> np.ndarray:
        """(H,) the opposite half-edge, in the quad across the edge."""
        return self._edge_data[2]

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) undirected edges, smaller vertex first."""
        return self._edge_data[0]

    @property
    def he_edge(self) -> np.ndarray:
        """(H,) edge of each half-edge."""
        return self._edge_data[1]

    # ------------------------------------------------------------------ vertices
    @cached_property
    def valence(self) -> np.ndarray:
        """(n,) number of edges (= quads) at each vertex."""
        return np.bincount(self.he_vertex, minlength=self.num_vertices).astype(np.int64)

    @cached_property
    def irregular(self) -> np.ndarray:
        """(k,) ids of the vertices whose valence is not 4, ascending."""
        return np.flatnonzero(self.valence != 4).astype(np.int64)

    def valence_histogram(self, irregular_only: bool = True) -> dict[int, int]:
        """``{valence: vertex count}``, ascending, of the irregular (or all) vertices."""
        val = self.valence[self.irregular] if irregular_only else self.valence
        keys, counts = np.unique(val, return_counts=True)
        return {int(k): int(c) for k, c in zip(keys, counts)}

    @cached_property
    def straight(self) -> np.ndarray:
        """(H,) the half-edge leaving ``he_tip[h]`` straight on, ``-1`` where the tip is irregular.

        At a valence-4 vertex entered by ``h`` in quad ``f``, ``he_next[h]`` leaves it in ``f``
        and ``he_next[he_twin[he_next[h]]]`` leaves it in the next quad around: two edges
        further in the rotation than the reverse of ``h``, i.e. opposite it.
        """
        nxt, twin = self.he_next, self.he_twin
        out = nxt[twin[nxt]]
        out[self.valence[self.he_tip] != 4] = -1
        return out

    # ------------------------------------------------------------------ polychords
    @cached_property
    def _chords(self) -> tuple[np.ndarray, int]:
        # Half-edges h, twin(h) (the same edge) and the opposite half-edge of h's quad belong to
        # the same polychord.
        H = self.num_halfedges
        h = np.arange(H)
        rows = np.concatenate([h, h])
        cols = np.concatenate([self.he_twin, self.he_next[self.he_next]])
        A = sp.coo_matrix((np.ones(2 * H), (rows, cols)), shape=(H, H))
        num, label = connected_components(A, directed=False)
        first = np.full(self.num_edges, -1, dtype=np.int64)
        first[self.he_edge] = label
        # Renumber chords by their smallest edge so ids do not depend on scipy's labelling.
        _, order = np.unique(first, return_index=True)
        rank = np.empty(num, dtype=np.int64)
        rank[first[np.sort(order)]] = np.arange(num)
        return rank[first], int(num)

    @property
    def edge_chord(self) -> np.ndarray:
        """(E,) polychord of each edge, numbered in order of each chord's smallest edge."""
        return self._chords[0]

    @property
    def num_chords(self) -> int:
        return self._chords[1]

    def polychord(self, chord: int) -> tuple[np.ndarray, np.ndarray]:
        """The quads of one polychord in walking order.

        Parameters
        ----------
        chord : int
            Chord id (see :attr:`edge_chord`).

        Returns
        -------
        quads : (k,) int64
            The quads met, starting across the chord's smallest edge; a quad the chord crosses
            twice (a self-intersecting chord) appears twice.
        edges : (k,) int64
            ``edges[i]`` is the edge through which the walk enters ``quads[i]``.
        """
        if not 0 <= chord < self.num_chords:
            self._fail(f"polychord {chord} does not exist (0..{self.num_chords - 1})")
        e0 = int(np.flatnonzero(self.edge_chord == chord)[0])
        h0 = int(np.flatnonzero(self.he_edge == e0)[0])
        nxt, twin = self.he_next.tolist(), self.he_twin.tolist()
        hs, h = [], h0
        while True:
            hs.append(h)
            h = twin[nxt[nxt[h]]]
            if h == h0:
                break
        hs = np.array(hs, dtype=np.int64)
        return self.he_face[hs], self.he_edge[hs]

    def summary(self) -> dict:
        """Counts: vertices, edges, quads, genus, irregular vertices by valence, polychords."""
        return {
            "vertices": self.num_vertices,
            "edges": self.num_edges,
            "quads": self.num_quads,
            "genus": self.genus,
            "irregular": len(self.irregular),
            "irregular_valence": self.valence_histogram(),
            "polychords": self.num_chords,
        }


#: Largest distance, relative to the surface's bounding-box diagonal, between a quad mesh a
#: layout is read from and the surface it is for (both ways): farther, it is another shape's
#: (0.6 in issue 24's example). A coarse 3 x 3 box around a rounded cube is 0.063 away.
MAX_SURFACE_DISTANCE = 0.1


def check_fits_surface(
    V: np.ndarray,
    polys: list[list[int]],
    surface,
    name: str = "quad mesh",
    max_distance: float = MAX_SURFACE_DISTANCE,
) -> None:
    """Refuse a quad mesh that cannot be the surface's: another Euler characteristic (genus), or
    farther than ``max_distance`` of the diagonal from it in either direction.

    Parameters
    ----------
    V : (n, 3) float array
        Quad-mesh vertices, in the surface's coordinates.
    polys : list of list of int
    surface : TriMesh
    name : str
        For the message.

    Raises
    ------
    LayoutError
        One line naming the quad mesh and what differs.
    """
    from layoutopt.errors import LayoutError
    from layoutopt.layout.cage import cage_deviation

    qm = QuadMesh(V, polys, name=name)
    if qm.euler_characteristic != surface.euler_characteristic:
        raise LayoutError(
            f"{name}: Euler characteristic {qm.euler_characteristic} (genus {qm.genus}), the "
            f"surface's is {surface.euler_characteristic} (genus {surface.genus}): a quad mesh "
            "of another surface"
        )
    tris = np.asarray(surface.F).tolist()
    far = max(
        cage_deviation(surface.V, surface.F, V, polys), cage_deviation(V, tris, surface.V, tris)
    )
    if far > max_distance:
        raise LayoutError(
            f"{name}: up to {far:.3f} of the bounding-box diagonal from the surface (at most "
            f"{max_distance:g}): a quad mesh of another shape or in other coordinates"
        )
