"""Feature curves as constraint curves: points on crease edges, walks along them, fans beside them.

A layout node on a feature curve (issue 22, item 3) is a *crease point*: a
:class:`~layoutopt.surface.points.SurfacePoints` entry in a face of a crease edge with the
barycentric coordinate opposite that edge **exactly 0** (``docs/contracts.md``), the way a node
on the surface boundary is a boundary point (:mod:`layoutopt.surface.boundary`). A crease edge
has a face on each side; the point's own face is one of them, and its position is the same
written in the other one (:meth:`CreaseGraph.in_face`). A crease point moves only along its
curve: it walks over the curve's edges (:meth:`CreaseGraph.walk`), stays on the side of its own
face, and stops short of the curve's ends, the feature corners, which no walk passes. A node at
a feature corner (a barycentric coordinate at least ``1 - PIN_MARGIN`` at that corner) is
*pinned*: it does not move at all.

The graph is attached to a mesh once (:func:`attach_creases`, what the features switch does) and
found from it (:func:`creases_of`); a mesh without one (features off, or a smooth surface) has no
crease points, and every caller keeps its code path.
"""

from __future__ import annotations

import weakref

import numpy as np

from layoutopt.surface.features import FeatureCurves
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints

#: A node whose barycentric coordinate at a feature corner is at least ``1 - PIN_MARGIN`` sits
#: at that corner (a cage corner projected there is pushed ``NODE_MARGIN`` inside): it is pinned.
PIN_MARGIN = 4 * NODE_MARGIN

_ATTACHED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def attach_creases(mesh: TriMesh, curves: FeatureCurves | None) -> CreaseGraph | None:
    """Make ``curves`` the constraint curves of ``mesh`` (``None`` or no edges: none).

    Examples
    --------
    >>> attach_creases(mesh, detect_features(mesh))
    >>> creases_of(mesh).num_curves
    """
    if curves is None or not curves.num_edges:
        _ATTACHED.pop(mesh, None)
        return None
    graph = CreaseGraph(mesh, curves)
    _ATTACHED[mesh] = graph
    return graph


def creases_of(mesh: TriMesh) -> CreaseGraph | None:
    """The crease graph attached to ``mesh`` (:func:`attach_creases`), or ``None``."""
    return _ATTACHED.get(mesh)


class CreaseGraph:
    """The feature curves of a mesh as chains of crease edges.

    Attributes
    ----------
    is_crease : (ne,) bool
    chain, index : (ne,) int64
        Curve of each crease edge and its position along it (``-1`` off the curves).
    forward : (ne,) bool
        The edge runs ``E[e, 0] -> E[e, 1]`` along its curve's direction.
    offset : (ne,) float64
        Arc length along the curve to the edge's first vertex (in the curve's direction).
    length : (c,) float64
        Length of each curve; ``closed (c,)`` whether it is a loop (no corner to stop at).
    corners : (r,) int64
        Feature corners (:class:`FeatureCurves`).
    """

    def __init__(self, mesh: TriMesh, curves: FeatureCurves):
        self.mesh = mesh
        self.curves = curves
        E, ne = mesh.E, mesh.num_edges
        key = {(int(a), int(b)): i for i, (a, b) in enumerate(E.tolist())}
        self.is_crease = np.zeros(ne, bool)
        self.chain = np.full(ne, -1, np.int64)
        self.index = np.full(ne, -1, np.int64)
        self.forward = np.zeros(ne, bool)
        self.offset = np.zeros(ne)
        self.chain_edges: list[np.ndarray] = []
        lengths = []
        L = mesh.edge_lengths
        for c, verts in enumerate(curves.chains):
            ids = np.array(
                [key[(min(a, b), max(a, b))] for a, b in zip(verts[:-1], verts[1:])], np.int64
            )
            self.chain_edges.append(ids)
            self.is_crease[ids] = True
            self.chain[ids] = c
            self.index[ids] = np.arange(len(ids))
            self.forward[ids] = E[ids, 0] == verts[:-1]
            cum = np.concatenate([[0.0], np.cumsum(L[ids])])
            self.offset[ids] = cum[:-1]
            lengths.append(cum[-1])
        self.length = np.asarray(lengths)
        self.closed = np.asarray(curves.closed, bool)
        self.corners = np.asarray(curves.corners, np.int64)
        self.is_corner_vertex = np.zeros(mesh.num_vertices, bool)
        self.is_corner_vertex[self.corners] = True

    @property
    def num_curves(self) -> int:
        return len(self.chain_edges)

    # ------------------------------------------------------------------ points on crease edges
    def locate(self, points: SurfacePoints) -> tuple[np.ndarray, np.ndarray]:
        """The crease edge each point lies on (``-1`` off the creases) and its parameter ``t``
        from ``E[e, 0]`` (0) to ``E[e, 1]`` (1)."""
        mesh = self.mesh
        face, bary = points.face, points.bary
        e_out = np.full(len(face), -1, np.int64)
        t_out = np.zeros(len(face))
        for j in range(3):
            lo = (j + 1) % 3  # coordinate j is zero on local edge lo, opposite corner j
            e = mesh.FE[face, lo]
            on = (bary[:, j] == 0.0) & (e_out < 0) & self.is_crease[e]
            idx = np.flatnonzero(on)
            ei = e[idx]
            first_is_e0 = mesh.F[face[idx], lo] == mesh.E[ei, 0]
            t_out[idx] = np.where(first_is_e0, bary[idx, (lo + 1) % 3], bary[idx, lo])
            e_out[idx] = ei
        return e_out, t_out

    def points(self, e: np.ndarray, t: np.ndarray, face: np.ndarray) -> SurfacePoints:
        """Crease points at parameters ``t`` of edges ``e``, written in ``face`` (a face of each
        edge); the coordinate opposite the edge is exactly 0."""
        mesh = self.mesh
        e, face = np.asarray(e, np.int64), np.asarray(face, np.int64)
        t = np.asarray(t, np.float64)
        Ff = mesh.F[face]
        bary = np.zeros((len(e), 3))
        r = np.arange(len(e))
        bary[r, np.argmax(Ff == mesh.E[e, 0][:, None], axis=1)] = 1.0 - t
        bary[r, np.argmax(Ff == mesh.E[e, 1][:, None], axis=1)] = t
        return SurfacePoints(face, bary)

    def other_face(self, e: np.ndarray, face: np.ndarray) -> np.ndarray:
        """The face on the other side of crease edge ``e`` from ``face``."""
        EF = self.mesh.EF[np.asarray(e, np.int64)]
        return np.where(EF[:, 0] == face, EF[:, 1], EF[:, 0])

    def in_face(self, points: SurfacePoints, e: np.ndarray, face: np.ndarray) -> SurfacePoints:
        """Crease points (on edges ``e``) written in ``face``, a face of each edge."""
        _, t = self.locate(points)
        return self.points(e, t, face)

    def tangents(self, e: np.ndarray, face: np.ndarray) -> np.ndarray:
        """(k, 2) unit direction ``E[e, 0] -> E[e, 1]`` in the frame of ``face``."""
        mesh = self.mesh
        Ff = mesh.F[face]
        i0 = np.argmax(Ff == mesh.E[e, 0][:, None], axis=1)
        i1 = np.argmax(Ff == mesh.E[e, 1][:, None], axis=1)
        d = mesh.V2[face, i1] - mesh.V2[face, i0]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def pinned(self, points: SurfacePoints) -> np.ndarray:
        """(k,) bool: points at a feature corner (module docstring)."""
        corner = self.is_corner_vertex[self.mesh.F[points.face]]
        return (corner & (points.bary >= 1.0 - PIN_MARGIN)).any(axis=1)

    # ------------------------------------------------------------------ walks
    def walk(
        self, e: np.ndarray, t: np.ndarray, face: np.ndarray, length: np.ndarray, margin: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
        """Walk crease points signed lengths along their curves (positive: ``E[e, 0] -> E[e, 1]``).

        A walk stops ``margin`` (an edge parameter) short of an open curve's ends, the feature
        corners, and never ends on a mesh vertex; on a closed curve it wraps.

        Returns
        -------
        e, t, face : the end points, each in the face of its end edge on the side of its start
            face.
        walks : per point the faces passed from ``face`` to the end face (the fans beside the
            curve vertices walked over, consecutive faces adjacent).
        """
        mesh = self.mesh
        L = mesh.edge_lengths
        e, face = np.asarray(e, np.int64), np.asarray(face, np.int64)
        t, length = np.asarray(t, np.float64), np.asarray(length, np.float64)
        e2, t2, f2 = e.copy(), t.copy(), face.copy()
        walks = []
        for i in range(len(e)):
            c = int(self.chain[e[i]])
            ids = self.chain_edges[c]
            fw = bool(self.forward[e[i]])
            s = t[i] if fw else 1.0 - t[i]  # parameter along the curve's direction
            q = self.offset[e[i]] + s * L[e[i]] + (length[i] if fw else -length[i])
            total = self.length[c]
            laps = 0
            if self.closed[c]:
                laps = int(np.floor(q / total))
                q = q - laps * total
            cum = self.offset[ids]
            j = int(np.clip(np.searchsorted(cum, q, side="right") - 1, 0, len(ids) - 1))
            s2 = (q - cum[j]) / L[ids[j]]
            s2 = float(np.clip(s2, margin, 1.0 - margin))
            en = int(ids[j])
            i0 = int(self.index[e[i]])
            steps = j + laps * len(ids) - i0
            faces, fn = self._side_walk(c, i0, steps, int(face[i]))
            e2[i], f2[i] = en, fn
            t2[i] = s2 if self.forward[en] else 1.0 - s2
            walks.append(faces)
        return e2, t2, f2, walks

    def side_walk(self, e_from: int, face: int, e_to: int) -> list[int]:
        """Faces beside the curve from ``face`` (a face of crease edge ``e_from``) to the face of
        ``e_to`` (same curve) on the same side, the short way along the curve."""
        c = int(self.chain[e_from])
        i0, j = int(self.index[e_from]), int(self.index[e_to])
        steps = j - i0
        if self.closed[c]:
            n = len(self.chain_edges[c])
            steps = (j - i0) % n
            if steps > n // 2:
                steps -= n
        return self._side_walk(c, i0, steps, face)[0]

    def _side_walk(self, c: int, i0: int, steps: int, face: int) -> tuple[list[int], int]:
        """Faces beside curve ``c`` from ``face`` on edge ``i0`` over ``steps`` curve vertices."""
        mesh = self.mesh
        ids = self.chain_edges[c]
        n = len(ids)
        faces = [face]
        cur_e, cur_f = int(ids[i0]), face
        for k in range(abs(steps)):
            nxt_i = (i0 + (k + 1 if steps > 0 else -(k + 1))) % n
            nxt_e = int(ids[nxt_i])
            v = int(np.intersect1d(mesh.E[cur_e], mesh.E[nxt_e])[0])
            cur_f = self._fan(v, cur_f, cur_e, nxt_e, faces)
            cur_e = nxt_e
        return faces, cur_f

    def _fan(self, v: int, f: int, e_in: int, e_out: int, out: list[int]) -> int:
        """Rotate around ``v`` from face ``f`` (on edge ``e_in``) away from ``e_in`` until a face
        of ``e_out``; appends the faces after ``f`` to ``out`` and returns the last."""
        mesh = self.mesh
        prev = e_in
        for _ in range(4 * len(mesh.F)):
            fe = mesh.FE[f]
            if e_out in fe:
                return f
            # the edge of f at v other than prev
            at_v = [int(x) for x in fe if x != prev and v in mesh.E[x]]
            ex = at_v[0]
            ef = mesh.EF[ex]
            f = int(ef[1] if ef[0] == f else ef[0])
            if f < 0:
                raise ValueError(f"the fan at vertex {v} reaches the surface boundary")
            out.append(f)
            prev = ex
        raise ValueError(f"no fan at vertex {v} between edges {e_in} and {e_out}")
