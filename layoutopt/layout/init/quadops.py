"""A mutable closed quad mesh with the local operations of quad-mesh simplification.

:class:`EditableQuadMesh` holds quads as vertex lists (counter-clockwise seen from outside, the
:class:`~layoutopt.layout.quadmesh.QuadMesh` convention) with the quads around each vertex, and
changes them by the operations of Daniels et al. 2008 ("Quadrilateral mesh simplification") and
Tarini et al. 2010 ("Practical quad mesh simplification"):

* **polychord collapse** (:meth:`~EditableQuadMesh.collapse_chord`): a ring of quads met by
  walking from an edge to the opposite edge of each quad disappears, each edge it crossed
  shrinks to a point and its two sides merge; refused for a self-intersecting ring or a ring
  that touches itself at a vertex;
* **diagonal collapse** (:meth:`~EditableQuadMesh.collapse_diagonal`): one quad disappears,
  two opposite corners merge;
* **edge rotation** (:meth:`~EditableQuadMesh.rotate_edge`): the edge between two quads is
  replaced by another diagonal of the hexagon they form;
* **retiling** (:meth:`~EditableQuadMesh.replace_quads`): quads of a region give way to others
  over the same vertices minus some (the feature-curve operations of
  :mod:`~layoutopt.layout.init.auto_creases` remove two curve vertices this way);
* **doublet removal**: a vertex of valence 2 (which would be an arc sample, not a corner, and
  leave its two quads with three corners each) is dissolved and its two quads become one. Every
  operation removes the doublets it creates, so the mesh never keeps a vertex of valence 2.

Every operation runs inside a transaction: it is applied, the star of every vertex it touched is
checked (a single disk of at least three quads, no quad repeating a vertex, no two edges between
the same two vertices), and on failure everything is undone and the operation returns ``False``.
A valid result is a closed oriented 2-manifold again, and since a collapse removes as many
vertices and quads as half its edges (``V - E + F`` unchanged), the genus is kept.
:meth:`~EditableQuadMesh.begin` / :meth:`~EditableQuadMesh.rollback` let a caller try an
operation, measure it, and undo it.
"""

from __future__ import annotations

import numpy as np


class EditableQuadMesh:
    """A closed, oriented, manifold pure-quad mesh that local operations change in place.

    Quad and vertex ids never change; removed quads become ``None`` and removed vertices lose
    all their quads.

    Parameters
    ----------
    X : (n, 3) array of float
        Vertex positions (copied).
    Q : (m, 4) array of int
        Quads, counter-clockwise seen from outside; a valid closed manifold (e.g. checked by
        :class:`~layoutopt.layout.quadmesh.QuadMesh`).
    N : (n, 3) array of float, optional
        Unit normals of the surface the mesh lies on, at the vertices (copied; zeros if not
        given). They move with the vertices (:meth:`move`).
    T : (n, k) array of float, optional
        Tags of the vertices (copied; none if not given), e.g. where a vertex lies on a feature
        curve: they move with the vertices like the normals, and a merged vertex takes the tag
        its operation gives it.

    Attributes
    ----------
    X : (n, 3) float64
        Positions.
    N : (n, 3) float64
        Surface normals at the vertices.
    T : (n, k) float64
        Vertex tags.
    quads : list of (list of 4 int or None)
    vf : list of set of int
        Quads at each vertex.
    """

    def __init__(
        self,
        X: np.ndarray,
        Q: np.ndarray,
        N: np.ndarray | None = None,
        T: np.ndarray | None = None,
    ):
        self.X = np.array(X, dtype=np.float64)
        self.N = np.zeros_like(self.X) if N is None else np.array(N, dtype=np.float64)
        self.T = np.zeros((len(self.X), 0)) if T is None else np.array(T, dtype=np.float64)
        self.quads: list[list[int] | None] = [list(map(int, q)) for q in np.asarray(Q)]
        self.vf: list[set[int]] = [set() for _ in range(len(self.X))]
        for f, q in enumerate(self.quads):
            for v in q:
                self.vf[v].add(f)
        self.num_quads = len(self.quads)
        self._log: list[tuple] | None = None
        self.touched: set[int] = set()  # quads changed or removed since begin()
        self.touched_vertices: set[int] = set()  # vertices whose quads or position changed
        self.moved: set[int] = set()  # vertices whose position changed

    # ------------------------------------------------------------------ queries
    def valence(self, v: int) -> int:
        return len(self.vf[v])

    def alive_quads(self) -> list[int]:
        return [f for f, q in enumerate(self.quads) if q is not None]

    def neighbours(self, v: int) -> set[int]:
        """Vertices joined to ``v`` by an edge."""
        out = set()
        for f in self.vf[v]:
            q = self.quads[f]
            i = q.index(v)
            out.add(q[(i + 1) % 4])
            out.add(q[(i + 3) % 4])
        return out

    def quad_with_edge(self, u: int, v: int) -> tuple[int, int]:
        """The quad ``f`` holding the directed edge ``u -> v`` as its local edge ``i``."""
        for f in self.vf[u]:
            q = self.quads[f]
            i = q.index(u)
            if q[(i + 1) % 4] == v:
                return f, i
        raise KeyError((u, v))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Compact ``(X (k, 3), Q (m, 4), quad_ids (m,))`` of the live part, quads in id order."""
        ids = np.array(self.alive_quads(), dtype=np.int64)
        Q = np.array([self.quads[f] for f in ids], dtype=np.int64).reshape(-1, 4)
        used = np.unique(Q)
        return self.X[used], np.searchsorted(used, Q), ids

    # ------------------------------------------------------------------ transactions
    def state(self) -> tuple:
        """A copy of the whole mesh, for :meth:`restore`."""
        return (
            [None if q is None else list(q) for q in self.quads],
            [set(s) for s in self.vf],
            self.X.copy(),
            self.N.copy(),
            self.T.copy(),
            self.num_quads,
        )

    def restore(self, state: tuple) -> None:
        """Go back to a :meth:`state` (which stays usable)."""
        quads, vf, X, N, T, self.num_quads = state
        self.quads = [None if q is None else list(q) for q in quads]
        self.vf = [set(s) for s in vf]
        self.X, self.N, self.T = X.copy(), N.copy(), T.copy()
        self._log = None

    def begin(self) -> None:
        """Start recording changes (:meth:`rollback` undoes them, :meth:`commit` keeps them)."""
        self._log = []
        self._num_quads_before = self.num_quads
        self.touched = set()
        self.touched_vertices = set()
        self.moved = set()

    def commit(self) -> None:
        self._log = None

    def rollback(self) -> None:
        for kind, key, old in reversed(self._log):
            if kind == "q":
                self.quads[key] = old
            elif kind == "v":
                self.vf[key] = old
            else:
                self.X[key], self.N[key], self.T[key] = old
        self.num_quads = self._num_quads_before
        self._log = None

    def _set_quad(self, f: int, q: list[int] | None) -> None:
        if self._log is not None:
            self._log.append(("q", f, self.quads[f]))
        self.touched.add(f)
        if (self.quads[f] is None) != (q is None):
            self.num_quads += 1 if q is not None else -1
        self.quads[f] = q

    def _set_vf(self, v: int, s: set[int]) -> None:
        if self._log is not None:
            self._log.append(("v", v, self.vf[v]))
        self.touched_vertices.add(v)
        self.vf[v] = s

    def move(self, v: int, x: np.ndarray, n: np.ndarray, t: np.ndarray | None = None) -> None:
        """Set the position, surface normal and (when given) tag of vertex ``v`` (recorded in
        the transaction)."""
        if self._log is not None:
            self._log.append(("x", v, (self.X[v].copy(), self.N[v].copy(), self.T[v].copy())))
        self.X[v], self.N[v] = x, n
        if t is not None:
            self.T[v] = t
        self.touched.update(self.vf[v])
        self.touched_vertices.add(v)
        self.moved.add(v)

    def _merge(self, keep: int, gone: int, skip: set[int]) -> None:
        """Vertex ``gone`` becomes ``keep`` in every quad not in ``skip`` (already removed)."""
        for f in self.vf[gone] - skip:
            self._set_quad(f, [keep if v == gone else v for v in self.quads[f]])
        self._set_vf(keep, (self.vf[keep] | self.vf[gone]) - skip)
        self._set_vf(gone, set())

    # ------------------------------------------------------------------ validity
    def star_ok(self, v: int) -> bool:
        """``v``'s quads form one disk of at least 3 quads; none repeats a vertex; no two edges
        from ``v`` end at the same vertex."""
        fs = self.vf[v]
        if not fs:
            return True
        if len(fs) < 3:
            return False
        nxt, prv = {}, {}
        for f in fs:
            q = self.quads[f]
            if q is None or len(set(q)) != 4 or v not in q:
                return False
            i = q.index(v)
            a, b = q[(i + 1) % 4], q[(i + 3) % 4]
            if a in nxt or b in prv:
                return False
            nxt[a], prv[b] = f, f
        if nxt.keys() != prv.keys():
            return False
        # One cycle: from a quad, the next quad counter-clockwise around v is the one whose
        # incoming edge is this quad's outgoing edge.
        out_of = {f: self.quads[f][(self.quads[f].index(v) + 1) % 4] for f in fs}
        f0 = next(iter(fs))
        f, steps = f0, 0
        while True:
            f = prv[out_of[f]]
            steps += 1
            if f == f0:
                break
        return steps == len(fs)

    def _valid_around(self, vertices: set[int]) -> bool:
        return all(self.star_ok(v) for v in vertices)

    # ------------------------------------------------------------------ doublets
    def remove_doublets(self, candidates: set[int]) -> bool:
        """Dissolve every valence-2 vertex among ``candidates`` and those that creates, each
        with its two quads becoming one; ``False`` when one cannot go (its two quads share
        their far corner as well). Within a transaction, like the other operations."""
        todo = [v for v in candidates if len(self.vf[v]) == 2]
        while todo:
            v = todo.pop()
            if len(self.vf[v]) != 2:
                continue
            fa, fb = self.vf[v]
            A, B = self.quads[fa], self.quads[fb]
            i, j = A.index(v), B.index(v)
            a, x, b = A[(i + 1) % 4], A[(i + 2) % 4], A[(i + 3) % 4]
            y = B[(j + 2) % 4]
            # B must run v -> b -> y -> a: the two quads share both edges at v.
            if B[(j + 1) % 4] != b or B[(j + 3) % 4] != a or x == y:
                return False
            self._set_quad(fa, [a, x, b, y])
            self._set_quad(fb, None)
            self._set_vf(v, set())
            self._set_vf(a, self.vf[a] - {fb})
            self._set_vf(b, self.vf[b] - {fb})
            self._set_vf(y, (self.vf[y] - {fb}) | {fa})
            todo += [u for u in (a, b) if len(self.vf[u]) == 2]
            if any(len(self.vf[u]) < 2 for u in (a, b)):
                return False
        return True

    def _finish(self, changed: set[int]) -> bool:
        """Remove doublets, then check the stars that can have changed: of the vertices whose
        quads changed and of their neighbours in the touched quads (an edge to a merged vertex
        may double an existing one)."""
        if not self.remove_doublets(changed):
            return False
        around = {v for v in self.touched_vertices if self.vf[v]}
        for f in self.touched:
            q = self.quads[f]
            if q is not None:
                for i in range(4):
                    if q[i] in self.touched_vertices:
                        around.add(q[(i + 1) % 4])
                        around.add(q[(i + 3) % 4])
        return self._valid_around(around)

    def _transaction(self, apply) -> bool:
        own = self._log is None
        if own:
            self.begin()
        ok = apply()
        if own:
            if ok:
                self.commit()
            else:
                self.rollback()
        return ok

    # ------------------------------------------------------------------ operations
    def collapse_diagonal(
        self, f: int, k: int, x: np.ndarray, n: np.ndarray, t: np.ndarray | None = None
    ) -> bool:
        """Remove quad ``f`` by merging its corners ``k`` and ``k + 2`` at position ``x``
        (surface normal ``n``, tag ``t`` when given).

        The merged vertex keeps the id of corner ``k``. Refused (``False``, nothing changed)
        when the two corners share another quad or another neighbour (the result would repeat
        a vertex in a quad or double an edge), or the result is not manifold.
        """

        def apply() -> bool:
            q = self.quads[f]
            a, b, c, d = (q[(k + i) % 4] for i in range(4))
            if self.vf[a] & self.vf[c] != {f} or self.neighbours(a) & self.neighbours(c) != {b, d}:
                return False
            self._set_quad(f, None)
            self._set_vf(b, self.vf[b] - {f})
            self._set_vf(d, self.vf[d] - {f})
            self._merge(a, c, {f})
            self.move(a, x, n, t)
            return self._finish({a, b, d})

        return self._transaction(apply)

    def chord(self, f: int, k: int) -> list[tuple[int, int]]:
        """The polychord through quad ``f`` entered by its local edge ``k``.

        Returns
        -------
        list of (quad, entry)
            Each quad met with the local index of the edge the walk enters it by, starting at
            ``(f, k)``; a self-intersecting chord lists a quad twice.
        """
        ring = []
        g, e = f, k
        while True:
            ring.append((g, e))
            q = self.quads[g]
            # Leave through the opposite edge q[e+2] -> q[e+3]; the quad across holds it reversed.
            g, e = self.quad_with_edge(q[(e + 3) % 4], q[(e + 2) % 4])
            if (g, e) == (f, k) or len(ring) > 4 * self.num_quads:
                return ring

    def collapse_chord(
        self, ring: list[tuple[int, int]], positions: dict[int, tuple[np.ndarray, np.ndarray]]
    ) -> bool:
        """Collapse a polychord (:meth:`chord`): its quads go, each edge it enters by shrinks to
        its first vertex, placed at ``positions[vertex]`` (a position and a surface normal,
        optionally a tag).

        Refused for a self-intersecting ring, a ring touching itself at a vertex (a vertex on two
        of its edges), or a non-manifold result.
        """

        def apply() -> bool:
            fs = [g for g, _ in ring]
            if len(set(fs)) != len(fs):
                return False
            pairs = [(self.quads[g][e], self.quads[g][(e + 1) % 4]) for g, e in ring]
            ends = [v for p in pairs for v in p]
            if len(set(ends)) != len(ends):
                return False
            gone = set(fs)
            for g in fs:
                self._set_quad(g, None)
            for keep, lost in pairs:
                self._merge(keep, lost, gone)
                self.move(keep, *positions[keep])
            return self._finish({keep for keep, _ in pairs})

        return self._transaction(apply)

    def chord_positions(self, ring: list[tuple[int, int]]) -> dict[int, np.ndarray]:
        """Midpoints of the edges a chord enters its quads by, keyed by their first vertex."""
        out = {}
        for g, e in ring:
            q = self.quads[g]
            out[q[e]] = 0.5 * (self.X[q[e]] + self.X[q[(e + 1) % 4]])
        return out

    def replace_quads(self, old: list[int], new: list[list[int]]) -> bool:
        """Replace the quads ``old`` by the quads ``new`` (counter-clockwise; no more of them
        than of ``old``, whose ids they take in order), e.g. a region's quads by a coarser
        tiling of its outline. A vertex of ``old`` in none of ``new`` loses its quads.

        Refused (``False``, nothing changed) for more new quads than old ones or a result that
        is not manifold (:meth:`star_ok` around every vertex involved).
        """

        def apply() -> bool:
            if len(new) > len(old) or any(self.quads[f] is None for f in old):
                return False
            verts = {v for f in old for v in self.quads[f]} | {v for q in new for v in q}
            ids = list(old)
            for i, f in enumerate(ids):
                self._set_quad(f, list(new[i]) if i < len(new) else None)
            for v in verts:
                kept = {f for f, q in zip(ids, new) if v in q}
                self._set_vf(v, (self.vf[v] - set(ids)) | kept)
            return self._finish(verts)

        return self._transaction(apply)

    def rotate_edge(self, u: int, v: int, turn: int) -> bool:
        """Replace the edge ``u - v`` by another diagonal of the hexagon of its two quads.

        With ``L = [u, v, a, b]`` and ``R = [v, u, c, d]`` the hexagon is ``v a b u c d``;
        ``turn = +1`` puts the edge on ``a - c``, ``turn = -1`` on ``b - d``. Refused when the
        hexagon repeats a vertex, the new edge exists already, or ``u`` or ``v`` would drop to
        valence 2.
        """

        def apply() -> bool:
            fl, i = self.quad_with_edge(u, v)
            fr, j = self.quad_with_edge(v, u)
            L, R = self.quads[fl], self.quads[fr]
            a, b = L[(i + 2) % 4], L[(i + 3) % 4]
            c, d = R[(j + 2) % 4], R[(j + 3) % 4]
            if len({u, v, a, b, c, d}) != 6 or len(self.vf[u]) < 4 or len(self.vf[v]) < 4:
                return False
            if turn > 0:
                p, s = a, c
                new_l, new_r = [a, b, u, c], [c, d, v, a]
            else:
                p, s = b, d
                new_l, new_r = [b, u, c, d], [d, v, a, b]
            if s in self.neighbours(p):
                return False
            self._set_quad(fl, new_l)
            self._set_quad(fr, new_r)
            for w in (u, v, a, b, c, d):
                self._set_vf(
                    w,
                    (self.vf[w] - {fl, fr}) | {g for g, q in ((fl, new_l), (fr, new_r)) if w in q},
                )
            return self._finish({u, v, a, b, c, d})

        return self._transaction(apply)
