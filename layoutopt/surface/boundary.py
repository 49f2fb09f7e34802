"""The boundary of a surface: ordered loops, points on boundary edges, walks and paths along it.

A surface with boundary carries layout nodes on its boundary (paper, Appendix B, "Target surface
with boundary"): such a *boundary point* is a :class:`~layoutopt.surface.points.SurfacePoints`
entry in the face of a boundary edge whose barycentric coordinate opposite that edge is exactly
0 (``docs/contracts.md``). This module finds the boundary half-edges in loop order, converts
between boundary points and ``(half-edge, parameter)`` pairs, snaps points in space onto the
boundary, walks a signed length along it and lists what a path along it from one boundary point
to another passes: the faces around each boundary vertex and the inner edges at it.

Boundary half-edges run the way the faces do (local edge ``l`` of face ``f`` runs from ``F[f, l]``
to ``F[f, (l + 1) % 3]``), so the surface lies on the left of a loop walked forward. Loops are
numbered by their smallest half-edge id ``3 f + l``, and each loop starts at that half-edge.
"""

from __future__ import annotations

import weakref

import numpy as np

from layoutopt.errors import EmbeddingError
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def boundary_of(mesh: TriMesh) -> Boundary:
    """The :class:`Boundary` of ``mesh``, built once per mesh.

    Examples
    --------
    >>> bd = boundary_of(mesh)
    >>> bd.num_loops, bd.perimeter
    """
    bd = _CACHE.get(mesh)
    if bd is None:
        bd = Boundary(mesh)
        _CACHE[mesh] = bd
    return bd


class Boundary:
    """The boundary half-edges of a mesh in loop order, with their geometry and fans.

    Parameters
    ----------
    mesh : TriMesh

    Attributes
    ----------
    face, local, edge : (nb,) int64
        Face, local edge index and global edge of each boundary half-edge, loop by loop, each loop
        in its walking order.
    start, end : (nb,) int64
        Vertices the half-edge runs from and to (``end[h] == start[next[h]]``).
    loop : (nb,) int64
        Loop of each half-edge; loop ``i`` is ``loop_ptr[i]:loop_ptr[i + 1]``.
    next, prev : (nb,) int64
        Following and preceding half-edge along its loop.
    length : (nb,) float64
        Edge lengths.
    offset : (nb,) float64
        Arc length from the start of the loop to the half-edge's start.
    perimeter : (L,) float64
        Length of each loop.
    of_edge : (ne,) int64
        Position of each mesh edge in these arrays, ``-1`` for inner edges.
    fan_faces, fan_ptr :
        CSR: the faces around ``end[h]`` from ``face[h]`` to ``face[next[h]]`` (both included),
        through the surface; ``fan_edges`` (CSR with ``fan_ptr - arange``) the inner edges at
        ``end[h]`` crossed between them, one fewer.
    """

    def __init__(self, mesh: TriMesh):
        F, FF, FFi, FE = mesh.F, mesh.FF, mesh.FFi, mesh.FE
        hb = np.flatnonzero(FF.ravel() < 0)  # boundary half-edges 3 f + l, ascending
        f_all, l_all = hb // 3, hb % 3
        v_from = F[f_all, l_all]
        out_of = np.full(mesh.num_vertices, -1, np.int64)
        out_of[v_from] = np.arange(len(hb))
        nxt_raw = out_of[F[f_all, (l_all + 1) % 3]]
        order, loop_ptr = [], [0]
        seen = np.zeros(len(hb), bool)
        for h0 in range(len(hb)):
            if seen[h0]:
                continue
            h = h0
            while not seen[h]:
                seen[h] = True
                order.append(h)
                h = nxt_raw[h]
            loop_ptr.append(len(order))
        order = np.asarray(order, np.int64)
        self.loop_ptr = np.asarray(loop_ptr, np.int64)
        nb = len(order)
        self.face = f_all[order]
        self.local = l_all[order]
        self.edge = FE[self.face, self.local]
        self.start = F[self.face, self.local]
        self.end = F[self.face, (self.local + 1) % 3]
        self.loop = np.repeat(np.arange(self.num_loops), np.diff(self.loop_ptr))
        pos = np.arange(nb)
        first = self.loop_ptr[self.loop]
        size = np.diff(self.loop_ptr)[self.loop]
        self.next = first + (pos - first + 1) % np.maximum(size, 1)
        self.prev = first + (pos - first - 1) % np.maximum(size, 1)
        self.length = mesh.edge_lengths[self.edge]
        cum = np.cumsum(self.length)
        self.perimeter = np.array(
            [self.length[a:b].sum() for a, b in zip(self.loop_ptr[:-1], self.loop_ptr[1:])]
        )
        loop_start_cum = np.concatenate([[0.0], cum])[first]
        self.offset = cum - self.length - loop_start_cum
        self.of_edge = np.full(mesh.num_edges, -1, np.int64)
        self.of_edge[self.edge] = pos
        self._fans(F, FF, FFi, FE)
        self._V, self._FE, self._V2 = mesh.V, FE, mesh.V2

    def _fans(self, F, FF, FFi, FE) -> None:
        """Faces and inner edges around each half-edge's end vertex (see the class docstring)."""
        faces, edges, ptr = [], [], [0]
        for h in range(len(self.face)):
            f, lv = int(self.face[h]), (int(self.local[h]) + 1) % 3  # edge leaving end[h] in f
            faces.append(f)
            while FF[f, lv] >= 0:
                edges.append(int(FE[f, lv]))
                g, lg = int(FF[f, lv]), int(FFi[f, lv])
                # in g the shared edge runs into the vertex; the next one leaves it
                f, lv = g, (lg + 1) % 3
                faces.append(f)
            ptr.append(len(faces))
        self.fan_faces = np.asarray(faces, np.int64)
        self.fan_ptr = np.asarray(ptr, np.int64)
        self.fan_edges = np.asarray(edges, np.int64)

    # ------------------------------------------------------------------ queries
    @property
    def num_loops(self) -> int:
        return len(self.loop_ptr) - 1

    def __len__(self) -> int:
        return len(self.face)

    def fan(self, h: int) -> tuple[np.ndarray, np.ndarray]:
        """Faces (from ``face[h]`` to ``face[next[h]]``) and inner edges around ``end[h]``."""
        a, b = self.fan_ptr[h], self.fan_ptr[h + 1]
        return self.fan_faces[a:b], self.fan_edges[a - h : b - h - 1]

    def locate(self, points: SurfacePoints) -> tuple[np.ndarray, np.ndarray]:
        """The boundary half-edge each point lies on and its parameter along it.

        A point lies on a boundary edge when its barycentric coordinate opposite that edge (in the
        face holding it) is exactly 0.

        Returns
        -------
        h : (k,) int64
            Boundary half-edge, ``-1`` for points off the boundary.
        s : (k,) float64
            Parameter from ``start[h]`` (0) to ``end[h]`` (1); 0 off the boundary.
        """
        face, bary = points.face, points.bary
        h = np.full(len(face), -1, np.int64)
        s = np.zeros(len(face))
        for j in range(3):
            # coordinate j is zero on the local edge (j + 1) % 3, opposite corner j
            lo = (j + 1) % 3
            on = (bary[:, j] == 0.0) & (h < 0) & (self.of_edge[self._FE[face, lo]] >= 0)
            idx = np.flatnonzero(on)
            h[idx] = self.of_edge[self._FE[face[idx], lo]]
            s[idx] = bary[idx, (lo + 1) % 3]
        return h, s

    def points(self, h: np.ndarray, s: np.ndarray) -> SurfacePoints:
        """Boundary points at parameters ``s`` along half-edges ``h`` (coordinate 0 exact)."""
        h = np.asarray(h, np.int64)
        s = np.asarray(s, np.float64)
        f, lo = self.face[h], self.local[h]
        bary = np.zeros((len(h), 3))
        r = np.arange(len(h))
        bary[r, lo] = 1.0 - s
        bary[r, (lo + 1) % 3] = s
        return SurfacePoints(f, bary)

    def positions(self, h: np.ndarray, s: np.ndarray) -> np.ndarray:
        """(k, 3) positions of boundary points."""
        s = np.asarray(s, np.float64)[:, None]
        return (1.0 - s) * self._V[self.start[h]] + s * self._V[self.end[h]]

    def tangents(self, h: np.ndarray) -> np.ndarray:
        """(k, 2) unit direction of each half-edge in its face's frame (forward along the loop)."""
        f, lo = self.face[h], self.local[h]
        d = self._V2[f, (lo + 1) % 3] - self._V2[f, lo]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def arclength(self, h: np.ndarray, s: np.ndarray) -> np.ndarray:
        """(k,) arc length of boundary points from the start of their loop."""
        return self.offset[h] + np.asarray(s) * self.length[h]

    def closest(
        self, X: np.ndarray, loops: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest boundary point of each point in space.

        Parameters
        ----------
        X : (k, 3) array
        loops : (k,) int array, optional
            Restrict point ``i`` to loop ``loops[i]``.

        Returns
        -------
        h : (k,) int64
        s : (k,) float64
            In ``[0, 1]``.
        distance : (k,) float64
        """
        X = np.atleast_2d(np.asarray(X, np.float64))
        A, B = self._V[self.start], self._V[self.end]
        D = B - A
        h = np.zeros(len(X), np.int64)
        s = np.zeros(len(X))
        dist = np.full(len(X), np.inf)
        for i0 in range(0, len(X), 256):
            Xi = X[i0 : i0 + 256]
            W = Xi[:, None, :] - A[None]
            t = np.clip(np.einsum("kbj,bj->kb", W, D) / np.einsum("bj,bj->b", D, D), 0.0, 1.0)
            d2 = ((W - t[..., None] * D[None]) ** 2).sum(-1)
            if loops is not None:
                d2 = np.where(self.loop[None] == np.asarray(loops)[i0 : i0 + 256, None], d2, np.inf)
            best = np.argmin(d2, axis=1)
            r = np.arange(len(Xi))
            h[i0 : i0 + 256] = best
            s[i0 : i0 + 256] = t[r, best]
            dist[i0 : i0 + 256] = np.sqrt(d2[r, best])
        return h, s, dist

    def distance(self, X: np.ndarray) -> np.ndarray:
        """(k,) distance of each point to the boundary polyline."""
        return self.closest(X)[2]

    # ------------------------------------------------------------------ walks and paths
    def walk(
        self, h: np.ndarray, s: np.ndarray, length: np.ndarray, margin: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Walk signed lengths along the boundary (forward for positive lengths).

        The end parameter is kept at least ``margin`` from the ends of its edge, so that a node
        never sits on a mesh vertex.

        Returns
        -------
        h, s : (k,) the end points
        faces, offsets : CSR, per walk the faces passed from ``face[h_start]`` to ``face[h_end]``
            (the fans of the boundary vertices walked over, consecutive faces adjacent).
        """
        h = np.asarray(h, np.int64)
        length = np.asarray(length, np.float64)
        loop = self.loop[h]
        first, size = self.loop_ptr[loop], np.diff(self.loop_ptr)[loop]
        P = self.perimeter[loop]
        q = self.arclength(h, s) + length
        wraps = np.floor(q / P)
        qm = q - wraps * P
        h2 = np.empty_like(h)
        for i in range(len(h)):
            seg = self.offset[first[i] : first[i] + size[i]]
            h2[i] = first[i] + min(int(np.searchsorted(seg, qm[i], side="right")) - 1, size[i] - 1)
        h2 = np.maximum(h2, first)
        s2 = np.clip((qm - self.offset[h2]) / self.length[h2], margin, 1.0 - margin)
        steps = (h2 - h) + wraps.astype(np.int64) * size
        faces, offsets = [], [0]
        for i in range(len(h)):
            faces.append(self._passage(int(h[i]), int(steps[i]), int(first[i]), int(size[i]))[0])
            offsets.append(offsets[-1] + len(faces[-1]))
        return h2, s2, np.concatenate(faces), np.asarray(offsets, np.int64)

    def _passage(
        self, h: int, steps: int, first: int, size: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Faces, inner edges and their vertex passed walking ``steps`` boundary vertices from
        half-edge ``h`` (forward for ``steps > 0``, backward otherwise)."""
        faces = [self.face[h : h + 1]]
        edges, verts = [], []
        cur = h
        for _ in range(abs(steps)):
            if steps > 0:
                ff, fe = self.fan(cur)
                v = self.end[cur]
                cur = first + (cur - first + 1) % size
            else:
                cur = first + (cur - first - 1) % size
                ff, fe = self.fan(cur)
                ff, fe = ff[::-1], fe[::-1]
                v = self.end[cur]
            faces.append(ff[1:])
            edges.append(fe)
            verts.append(np.full(len(fe), v, np.int64))
        cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0, np.int64)  # noqa: E731
        return np.concatenate(faces), cat(edges), cat(verts)

    def path(
        self, ha: int, sa: float, hb: int, sb: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """What the boundary passes between two points of one loop, walking forward from ``a``.

        Returns
        -------
        faces : (k + 1,) int64
            From ``face[ha]`` to ``face[hb]``, the fans of the boundary vertices passed.
        edges : (k,) int64
            The inner edges crossed at those vertices (consecutive faces share them).
        vertex : (k,) int64
            The boundary vertex each crossed edge is passed at.
        length : float
            Arc length from ``a`` to ``b``.

        Raises
        ------
        EmbeddingError
            The points lie on different loops, or the path passes a boundary vertex with a single
            face (a face with two boundary edges), where it would cross no inner edge.
        """
        if self.loop[ha] != self.loop[hb]:
            raise EmbeddingError(
                f"boundary points on half-edges {ha} and {hb} lie on different boundary loops"
            )
        loop = self.loop[ha]
        first, size = int(self.loop_ptr[loop]), int(self.loop_ptr[loop + 1] - self.loop_ptr[loop])
        steps = (hb - ha) % size
        if steps == 0 and sb <= sa:
            steps = size
        passed = first + (ha - first + np.arange(steps)) % size
        ears = passed[self.fan_ptr[passed + 1] - self.fan_ptr[passed] == 1]
        if len(ears):
            raise EmbeddingError(
                f"a boundary arc passes boundary vertex {int(self.end[ears[0]])}, whose only face "
                "has two boundary edges; load the mesh with load_mesh, which splits such faces "
                "(layoutopt.surface.split)"
            )
        faces, edges, verts = self._passage(int(ha), steps, first, size)
        if steps == 0:
            length = (sb - sa) * self.length[ha]
        else:
            idx = first + (ha - first + np.arange(1, steps)) % size
            length = (1 - sa) * self.length[ha] + self.length[idx].sum() + sb * self.length[hb]
        return faces, edges, verts, float(length)
