"""Deviation tracking of the automatic layout's simplification (:mod:`~layoutopt.layout.init.auto`).

The largest distance from a surface vertex to the cage (quads fan-triangulated, as
:func:`~layoutopt.layout.cage.cage_deviation` measures it) must stay within the bound. Every
surface vertex keeps its distance to one *owner* quad, an upper bound of its distance to the
cage; an operation recomputes it only for the vertices owned by the quads it changes, against
the changed quads and their neighbours, and is refused when one passes the bound. All bounds
stay within it, so the cage does; :meth:`DeviationBounds.refresh` sets the owners exactly (after
each round). Testing every candidate with the exact deviation instead gives the same layouts at
several times the cost (``docs/measurements.md``).
"""

from __future__ import annotations

import numpy as np

from layoutopt.layout.cage import cage_deviation
from layoutopt.layout.init._auto_kernels import points_to_quads
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.surface.mesh import TriMesh


class DeviationBounds:
    """Per surface vertex an owner quad of the cage and its distance to it.

    Parameters
    ----------
    mesh : TriMesh
        The surface.
    diag : float
        Its bounding-box diagonal.
    bound : float
        The largest distance allowed, absolute.
    exact : bool
        Test with the exact deviation of the whole cage instead of the tracked bounds (for
        measurements).

    Attributes
    ----------
    d2 : (n,) float64 or None
        Squared distance of every surface vertex to its owner; ``None`` before the first
        :meth:`refresh` and after :meth:`forget`.
    owner : (n,) int64
        Owner quad of every surface vertex.
    points_of : dict of int to list of int
        The surface vertices each live quad owns.
    """

    def __init__(self, mesh: TriMesh, diag: float, bound: float, exact: bool):
        self.P = np.ascontiguousarray(mesh.V)
        self.F = mesh.F
        self.diag, self.bound, self.exact = diag, bound, exact
        self.d2: np.ndarray | None = None

    def refresh(self, em: EditableQuadMesh) -> float | None:
        """Exact owners: every surface vertex's closest quad and its distance. Returns how far
        the tracked bounds had drifted above the exact distances (relative to the diagonal),
        ``None`` when there were none."""
        import igl

        X, Qc, ids = em.arrays()
        T = np.concatenate([Qc[:, [0, 1, 2]], Qc[:, [0, 2, 3]]])
        tree = igl.AABB()
        tree.init(X, T)
        d2, tri, _ = tree.squared_distance(X, T, self.P)
        gap = None
        if self.d2 is not None:
            gap = float((np.sqrt(self.d2.max()) - np.sqrt(np.max(d2))) / self.diag)
        self.d2 = np.asarray(d2, dtype=np.float64)
        self.owner = ids[np.asarray(tri) % len(Qc)]
        self.points_of: dict[int, list[int]] = {int(f): [] for f in ids}
        for p, f in enumerate(self.owner.tolist()):
            self.points_of[f].append(p)
        return gap

    def forget(self) -> None:
        """Drop the tracked bounds (they belong to a state left); :meth:`refresh` next."""
        self.d2 = None

    def after(self, em: EditableQuadMesh) -> tuple[float, tuple] | None:
        """Within an open transaction of ``em``: the largest new distance of the vertices owned
        by the touched quads, against the live touched quads and their neighbours, and the owner
        update for :meth:`adopt`; ``None`` when it passes the bound."""
        touched = em.touched
        pts = [p for g in touched for p in self.points_of.get(g, ())]
        if not pts:
            return 0.0, (np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64))
        cand = {g for g in touched if em.quads[g] is not None}
        for g in list(cand):
            for v in em.quads[g]:
                cand |= em.vf[v]
        cand = list(cand)
        C = em.X[np.array([em.quads[g] for g in cand])]
        pts = np.array(pts, dtype=np.int64)
        d2, arg = points_to_quads(self.P[pts], C)
        worst = float(d2.max())
        # The exact test replaces the bound's only in measurements (``exact``); the cost keeps
        # the local value either way.
        tested = self.exact_deviation(em) ** 2 if self.exact else worst
        if tested > self.bound**2:
            return None
        return np.sqrt(worst), (pts, d2, np.array(cand, dtype=np.int64)[arg])

    def exact_deviation(self, em: EditableQuadMesh) -> float:
        """The current cage's :func:`~layoutopt.layout.cage.cage_deviation`, absolute."""
        X, Qc, _ = em.arrays()
        return cage_deviation(self.P, self.F, X, Qc.tolist()) * self.diag

    def adopt(self, em: EditableQuadMesh, update: tuple) -> None:
        """Commit new owners of the affected vertices (after a committed transaction)."""
        pts, d2, owners = update
        for g in em.touched:
            if g in self.points_of:
                self.points_of[g] = []
        for g in em.touched:
            if em.quads[g] is not None and g not in self.points_of:
                self.points_of[g] = []
        self.d2[pts] = d2
        self.owner[pts] = owners
        for p, g in zip(pts.tolist(), owners.tolist()):
            self.points_of[g].append(p)
        for g in em.touched:
            if em.quads[g] is None:
                self.points_of.pop(g, None)
