"""Corner angles of the automatic layout's quads measured on the surface, at feature corners.

The shape tests (:mod:`~layoutopt.layout.init.auto_shape`) measure a quad's corner in 3D, seen
along its normal. At a feature corner that is not enough: the surface around the vertex is a
cone whose angle sum can be far from 360 degrees (fandisk has saddles of 440 degrees between
three creases), and a quad corner there that looks 136 degrees wide in 3D spans 216 degrees of
the surface. The projected edge opposite it then wraps around the corner vertex, along the
crease and on top of the arc there (an invalid start, "arcs cross"; ``docs/measurements.md``).
A :class:`Fan` measures the corner in the surface's triangles around the vertex instead
(:func:`vertex_fan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.surface.mesh import TriMesh


@dataclass(frozen=True)
class Fan:
    """The surface around a point as wedges, counter-clockwise seen from outside.

    Attributes
    ----------
    apex : (3,) float64
        The point.
    e1, e2, n : (w, 3) float64
        Per wedge the unit direction of its first side, the in-plane direction a quarter turn
        on from it, and the face normal.
    angle, start : (w,) float64
        Per wedge its angle and the angle sum of the wedges before it (radians).
    total : float
        The angle sum around the point.
    """

    apex: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    n: np.ndarray
    angle: np.ndarray
    start: np.ndarray
    total: float

    def polar(self, X: np.ndarray) -> np.ndarray:
        """(m,) polar angles of the directions from the apex to the points ``X`` (m, 3): the
        angle, counted counter-clockwise from the first wedge's first side, of the surface
        direction at the apex closest to each (one inside a wedge, or a wedge's first side)."""
        D = X - self.apex
        D = D / np.linalg.norm(D, axis=1, keepdims=True)
        phi = np.arctan2(D @ self.e2.T, D @ self.e1.T)
        off = np.arcsin(np.clip(np.abs(D @ self.n.T), 0.0, 1.0))
        inside = (phi >= 0.0) & (phi <= self.angle)
        to_side = np.arccos(np.clip(D @ self.e1.T, -1.0, 1.0))
        cost = np.concatenate([np.where(inside, off, np.inf), to_side], axis=1)
        best = np.argmin(cost, axis=1)
        w = best % len(self.angle)
        within = np.where(best < len(self.angle), phi[np.arange(len(D)), w], 0.0)
        return self.start[w] + within

    def corner_angle(self, prev: np.ndarray, next_: np.ndarray) -> float:
        """The angle at the apex of a counter-clockwise polygon corner ``prev, apex, next_``
        (points (3,)), from the direction to ``next_`` round to that to ``prev``; a folded
        corner measures nearly the whole :attr:`total`."""
        a, c = self.polar(np.array([prev, next_]))
        return float((a - c) % self.total)


def _fan(mesh: TriMesh, apex: np.ndarray, wedges: list[tuple[int, int, int]]) -> Fan:
    """The :class:`Fan` of ``wedges``, rows ``(p, q, face)``: from vertex ``p`` to vertex ``q``
    in ``face``, in counter-clockwise order."""
    e1, e2, n, ang = [], [], [], []
    for p, q, f in wedges:
        a, b = mesh.V[p] - apex, mesh.V[q] - apex
        u = a / np.linalg.norm(a)
        nf = mesh.face_normals[f]
        e1.append(u)
        e2.append(np.cross(nf, u))
        n.append(nf)
        ang.append(float(np.arccos(np.clip(u @ b / np.linalg.norm(b), -1.0, 1.0))))
    ang = np.array(ang)
    start = np.concatenate([[0.0], np.cumsum(ang)[:-1]])
    return Fan(
        np.array(apex, float), np.array(e1), np.array(e2), np.array(n), ang, start, float(ang.sum())
    )


def vertex_fan(mesh: TriMesh, v: int, faces: list[int]) -> Fan:
    """The fan of mesh vertex ``v`` of a closed surface, ``faces`` those at ``v``."""
    nxt = {}
    for f in faces:
        tri = mesh.F[f].tolist()
        k = tri.index(v)
        nxt[tri[(k + 1) % 3]] = (tri[(k + 2) % 3], f)
    p = next(iter(nxt))
    wedges = []
    for _ in range(len(nxt)):
        q, f = nxt[p]
        wedges.append((p, q, f))
        p = q
    return _fan(mesh, mesh.V[v], wedges)
