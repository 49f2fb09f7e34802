"""Piecewise-geodesic segments in a fixed homotopy class: sleeves, funnel and flip-out.

A segment between two surface points ``a`` and ``b`` is represented by its *sleeve*, the ordered
faces it passes through (paper Sections 3.2 and 4.1; ``docs/architecture.md``). The sleeve *is* the
homotopy class: the engine never replaces it by a global shortest path, it only shortens the path
inside it.

* The sleeve is unfolded into the plane of its first face and the funnel algorithm gives the
  shortest path inside the strip; its bends are at mesh vertices.
* At every bend the angle on the far side (the vertex's total angle minus the angle on the
  sleeve side) is compared with pi. Below pi the path is not locally shortest and the sleeve is
  re-routed around the vertex on the other side, the flip-out idea of Sharp and Crane (2020,
  "You Can Find Geodesic Paths in Triangle Meshes by Just Flipping Edges"), here on the sleeve
  instead of an intrinsic triangulation. Each re-route shortens the path, so the loop ends in a
  locally shortest path: convex vertices are never on it, a saddle vertex may be (a *vertex
  passage*), and a boundary vertex may be touched (the sleeve is never re-routed across the
  boundary).
* Crossings ``(edge, t)`` and the data that makes ``t`` differentiable in the endpoint
  barycentrics follow ``docs/contracts.md`` ("Paths"): a line-line intersection in the unfolded
  plane whose endpoints are affine in the barycentrics (paper Appendix A).

The combinatorial loops run in numba kernels (:mod:`layoutopt.embedding._shorten_kernels`,
:mod:`layoutopt.embedding._search_kernels`) over flat
arrays; :class:`PathSet` keeps the results of many segments in CSR form.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from layoutopt.embedding._geodesic_common import (
    OF_E2,
    OF_P,
    OF_Q,
    OF_T,
    OI_EDGE,
    OI_FROM_A,
    OI_TO_B,
    OI_VERTEX,
    STATUS_MAX_ROUNDS,
    STATUS_NOT_ADJACENT,
    pack_mesh,
)
from layoutopt.embedding._search_kernels import dual_paths, join_walks, reduce_walk, steiner_paths
from layoutopt.embedding._shorten_kernels import improve_batch, shorten_batch
from layoutopt.errors import EmbeddingError
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints, locate

#: Minimum distance of a crossing from the ends of its edge, in edge parameter. A crossing at a
#: mesh vertex (a vertex passage, or a straight piece through a vertex) is moved this far along
#: its edge. It equals the inside margin of surface points (``INSIDE_EPS``), so an overlay
#: vertex on an edge keeps the same clearance from a corner as a node from an edge; it is about
#: 1e4 times the round-off of ``t`` in long unfolded strips (1e-13), and the 3D shift it causes
#: (1e-9 edge lengths) is far below anything the energy or the tests resolve.
T_EPS = 1e-9

#: A bend is re-routed only when its far-side angle is below ``pi - FLIP_TOL`` (radians): paths
#: through flat vertices (angle pi on both sides) are kept, and round-off cannot make the
#: flip-out loop cycle.
FLIP_TOL = 1e-10

#: Re-routing rounds per segment before the flip-out loop gives up with a warning (a safety net:
#: every round strictly shortens the path; the tests and benchmarks never come near it).
MAX_ROUNDS = 100_000

#: Vertex hops tried by :func:`sleeves_between` after the first shortening.
MAX_HOPS = 8

#: Points per edge of the Steiner graph of :func:`sleeves_between`.
STEINER_POINTS = 3


# ---------------------------------------------------------------------------- results
@dataclass
class SegmentPath:
    """One locally shortest segment in its sleeve (field meanings: docs/contracts.md, "Paths").

    Attributes
    ----------
    mesh : TriMesh
    a, b : SurfacePoints
        The endpoints (length 1).
    faces : (k+1,) int64
        The sleeve, ``faces[0] == a.face``, ``faces[-1] == b.face``.
    edges : (k,) int64
        ``edges[i]`` is shared by ``faces[i]`` and ``faces[i + 1]``.
    t : (k,) float64
        Crossing parameters in ``[T_EPS, 1 - T_EPS]``; strictly inside unless flagged.
    vertex : (k,) int64
        Mesh vertex of a crossing at a vertex (moved ``T_EPS`` along its edge), else -1.
    A2, B2 : (3, 2) float64
        Corners of ``F[faces[0]]`` / ``F[faces[-1]]`` in the unfolded plane.
    E2 : (k, 2, 2) float64
        Ends of each crossed edge in that plane.
    P, Q : (k, 2) float64
        The straight piece of each crossing.
    from_a, to_b : (k,) bool
        ``P`` (``Q``) is the endpoint ``a`` (``b``) and moves with its barycentrics.
    length : float
        Length of the path (sum of its straight pieces in the unfolded plane).
    """

    mesh: TriMesh = field(repr=False)
    a: SurfacePoints
    b: SurfacePoints
    faces: np.ndarray
    edges: np.ndarray
    t: np.ndarray
    vertex: np.ndarray
    A2: np.ndarray
    B2: np.ndarray
    E2: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    from_a: np.ndarray
    to_b: np.ndarray
    length: float

    @property
    def num_crossings(self) -> int:
        return len(self.edges)

    def crossing_points(self) -> np.ndarray:
        """(k, 3) crossing points ``(1 - t) V[E[e, 0]] + t V[E[e, 1]]``."""
        V, E = self.mesh.V, self.mesh.E[self.edges]
        return (1.0 - self.t)[:, None] * V[E[:, 0]] + self.t[:, None] * V[E[:, 1]]

    def points3d(self) -> np.ndarray:
        """(k+2, 3) polyline: ``a``, the crossings in order, ``b``."""
        ends = [self.a.positions(self.mesh), self.b.positions(self.mesh)]
        return np.concatenate([ends[0], self.crossing_points(), ends[1]])


class PathSet:
    """``S`` segments in flat CSR arrays (the :class:`SegmentPath` fields, concatenated).

    Crossings of segment ``i`` are ``offsets[i]:offsets[i+1]``; its ``k_i + 1`` sleeve faces are
    ``faces[face_offsets[i]:face_offsets[i+1]]`` with ``face_offsets = offsets + arange(S+1)``.
    ``A2``, ``B2`` are ``(S, 3, 2)``, ``lengths`` ``(S,)``; ``a``, ``b`` the endpoints (``S``).
    ``status (S,)`` is 0, or 1 for a segment whose flip-out hit :data:`MAX_ROUNDS`.
    """

    def __init__(self, mesh: TriMesh, a: SurfacePoints, b: SurfacePoints, arrays: tuple):
        (
            self.faces,
            self.offsets,
            self.edges,
            self.t,
            self.vertex,
            self.E2,
            self.P,
            self.Q,
            self.from_a,
            self.to_b,
            self.A2,
            self.B2,
            self.lengths,
            self.status,
        ) = arrays
        self.mesh = mesh
        self.a = a
        self.b = b

    @classmethod
    def _from_kernel(cls, mesh, a, b, out) -> PathSet:
        """Unpack the kernel's packed outputs (``_geodesic_common`` docstring) into fields."""
        faces, offsets, OF, OI, SF, status = out
        k = len(OF)
        arrays = (
            faces,
            offsets,
            np.ascontiguousarray(OI[:, OI_EDGE]),
            np.ascontiguousarray(OF[:, OF_T]),
            np.ascontiguousarray(OI[:, OI_VERTEX]),
            np.ascontiguousarray(OF[:, OF_E2 : OF_E2 + 4]).reshape(k, 2, 2),
            np.ascontiguousarray(OF[:, OF_P : OF_P + 2]),
            np.ascontiguousarray(OF[:, OF_Q : OF_Q + 2]),
            OI[:, OI_FROM_A] != 0,
            OI[:, OI_TO_B] != 0,
            np.ascontiguousarray(SF[:, :6]).reshape(-1, 3, 2),
            np.ascontiguousarray(SF[:, 6:12]).reshape(-1, 3, 2),
            np.ascontiguousarray(SF[:, 12]),
            status,
        )
        return cls(mesh, a, b, arrays)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @property
    def num_crossings(self) -> int:
        return len(self.edges)

    @cached_property
    def face_offsets(self) -> np.ndarray:
        """(S+1,) offsets of the sleeves in :attr:`faces`."""
        return self.offsets + np.arange(len(self.offsets))

    @cached_property
    def segment(self) -> np.ndarray:
        """(K,) segment of each crossing."""
        return np.repeat(np.arange(len(self)), np.diff(self.offsets))

    def sleeve(self, i: int) -> np.ndarray:
        """(k_i + 1,) the sleeve of segment ``i``."""
        fo = self.face_offsets
        return self.faces[fo[i] : fo[i + 1]]

    def sleeves(self) -> list[np.ndarray]:
        """All sleeves, as a list of arrays."""
        return np.split(self.faces, self.face_offsets[1:-1])

    def path(self, i: int) -> SegmentPath:
        """Segment ``i`` as a :class:`SegmentPath` (views into the flat arrays)."""
        c = slice(self.offsets[i], self.offsets[i + 1])
        return SegmentPath(
            mesh=self.mesh,
            a=self.a[i : i + 1],
            b=self.b[i : i + 1],
            faces=self.sleeve(i),
            edges=self.edges[c],
            t=self.t[c],
            vertex=self.vertex[c],
            A2=self.A2[i],
            B2=self.B2[i],
            E2=self.E2[c],
            P=self.P[c],
            Q=self.Q[c],
            from_a=self.from_a[c],
            to_b=self.to_b[c],
            length=float(self.lengths[i]),
        )

    def crossing_points(self) -> np.ndarray:
        """(K, 3) all crossing points."""
        V, E = self.mesh.V, self.mesh.E[self.edges]
        return (1.0 - self.t)[:, None] * V[E[:, 0]] + self.t[:, None] * V[E[:, 1]]

    def select(self, idx: np.ndarray) -> PathSet:
        """The segments ``idx`` (in that order) as a new :class:`PathSet`."""
        idx = np.asarray(idx, dtype=np.int64).ravel()
        cnt = np.diff(self.offsets)[idx]
        off = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
        cross = _ranges(self.offsets[idx], cnt)
        fo = self.face_offsets
        fidx = _ranges(fo[idx], cnt + 1)
        arrays = (
            self.faces[fidx],
            off,
            self.edges[cross],
            self.t[cross],
            self.vertex[cross],
            self.E2[cross],
            self.P[cross],
            self.Q[cross],
            self.from_a[cross],
            self.to_b[cross],
            self.A2[idx],
            self.B2[idx],
            self.lengths[idx],
            self.status[idx],
        )
        return PathSet(self.mesh, self.a[idx], self.b[idx], arrays)

    @staticmethod
    def concatenate(parts: list[PathSet]) -> PathSet:
        """The segments of ``parts`` (on one mesh) one after the other, as one :class:`PathSet`."""
        shift = np.cumsum([0] + [p.num_crossings for p in parts])
        off = np.concatenate([[0]] + [p.offsets[1:] + s for p, s in zip(parts, shift)])
        fields = ("faces", "edges", "t", "vertex", "E2", "P", "Q", "from_a", "to_b")
        cat = {f: np.concatenate([getattr(p, f) for p in parts]) for f in fields}
        per_seg = {f: np.concatenate([getattr(p, f) for p in parts]) for f in ("A2", "B2")}
        arrays = (
            cat["faces"],
            off.astype(np.int64),
            cat["edges"],
            cat["t"],
            cat["vertex"],
            cat["E2"],
            cat["P"],
            cat["Q"],
            cat["from_a"],
            cat["to_b"],
            per_seg["A2"],
            per_seg["B2"],
            np.concatenate([p.lengths for p in parts]),
            np.concatenate([p.status for p in parts]),
        )
        a = SurfacePoints.concatenate([p.a for p in parts])
        b = SurfacePoints.concatenate([p.b for p in parts])
        return PathSet(parts[0].mesh, a, b, arrays)


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, s + c)`` for each pair (vectorized)."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    rep = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    return rep + np.arange(total)


# ---------------------------------------------------------------------------- input checks
def _as_points(p: SurfacePoints, name: str, mesh: TriMesh) -> SurfacePoints:
    if not isinstance(p, SurfacePoints):
        raise EmbeddingError(f"{name} must be SurfacePoints, got {type(p).__name__}")
    if p.bary.shape != (len(p.face), 3):
        raise EmbeddingError(f"{name}.bary has shape {p.bary.shape}, expected ({len(p.face)}, 3)")
    if len(p) and (p.face.min() < 0 or p.face.max() >= mesh.num_faces):
        raise EmbeddingError(f"{name} has a face index outside the mesh")
    if not np.isfinite(p.bary).all():
        raise EmbeddingError(f"{name} has a non-finite barycentric coordinate")
    return p


def _as_csr(sleeves, S: int) -> tuple[np.ndarray, np.ndarray]:
    """Sleeves as CSR from a ``(faces, offsets)`` tuple or a sequence of ``S`` walks."""
    if isinstance(sleeves, tuple) and len(sleeves) == 2:
        faces, off = (np.asarray(x, dtype=np.int64).ravel() for x in sleeves)
        if len(off) == S + 1 and off[0] == 0 and off[-1] == len(faces):
            return faces, off
    parts = [np.asarray(s, dtype=np.int64).ravel() for s in sleeves]
    off = np.zeros(len(parts) + 1, np.int64)
    off[1:] = np.cumsum([len(p) for p in parts])
    faces = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    return faces, off


def _check_walks(mesh: TriMesh, faces: np.ndarray, off: np.ndarray, what: str) -> None:
    """Non-empty walks of valid, consecutive adjacent (or repeated) faces."""
    cnt = np.diff(off)
    if (cnt <= 0).any():
        raise EmbeddingError(f"{what} {int(np.flatnonzero(cnt <= 0)[0])} is empty")
    if len(faces) and (faces.min() < 0 or faces.max() >= mesh.num_faces):
        first = np.flatnonzero((faces < 0) | (faces >= mesh.num_faces))[0]
        bad = int(np.searchsorted(off, first, "right")) - 1
        raise EmbeddingError(f"{what} {bad} has a face index outside the mesh")
    inner = np.ones(len(faces), bool)
    inner[off[1:] - 1] = False  # last face of each walk has no successor
    i = np.flatnonzero(inner)
    f, g = faces[i], faces[i + 1]
    ok = (f == g) | (mesh.FF[f] == g[:, None]).any(axis=1)
    if not ok.all():
        bad = int(np.searchsorted(off, i[np.flatnonzero(~ok)[0]], "right") - 1)
        raise EmbeddingError(f"{what} {bad} has two consecutive faces that are not adjacent")


def _run(solver: GeodesicSolver, a: SurfacePoints, b: SurfacePoints, faces, off) -> PathSet:
    mesh = solver.mesh
    MI, MF, VD = solver.packed
    out = shorten_batch(faces, off, a.bary, b.bary, MI, MF, VD, mesh.E, T_EPS, FLIP_TOL, MAX_ROUNDS)
    status = out[-1]
    if (status >= STATUS_NOT_ADJACENT).any():
        s = int(np.flatnonzero(status >= STATUS_NOT_ADJACENT)[0])
        raise EmbeddingError(f"segment {s}: its sleeve could not be unfolded or re-routed")
    if (status == STATUS_MAX_ROUNDS).any():
        warnings.warn(
            f"{int((status == STATUS_MAX_ROUNDS).sum())} segments hit the flip-out round limit",
            RuntimeWarning,
            stacklevel=3,
        )
    return PathSet._from_kernel(mesh, a, b, out)


# ---------------------------------------------------------------------------- public API
class GeodesicSolver:
    """The geodesic engine on one mesh: shortest paths in fixed homotopy classes, initial sleeves
    and per-iteration updates (in the spirit of potpourri3d's ``EdgeFlipGeodesicSolver``).

    It holds the mesh packed for the numba kernels; an :class:`~layoutopt.embedding.Embedding`
    keeps one and hands it to the embeddings derived from it. The module-level functions of the
    same names build a solver per call, for one-off use.

    Parameters
    ----------
    mesh : TriMesh

    Examples
    --------
    >>> solver = GeodesicSolver(mesh)
    >>> paths = solver.shortest_paths(a, b)  # initial sleeves from scratch
    >>> paths.lengths
    """

    def __init__(self, mesh: TriMesh):
        self.mesh = mesh
        #: ``(MI, MF, VD)``: the mesh's integer, float and per-vertex arrays for the kernels.
        self.packed = pack_mesh(mesh)

    def shortest_paths(
        self,
        a: SurfacePoints,
        b: SurfacePoints,
        sleeves: Sequence[np.ndarray] | tuple[np.ndarray, np.ndarray] | None = None,
    ) -> PathSet:
        """Locally shortest paths from ``a[i]`` to ``b[i]`` in the homotopy class of ``sleeves[i]``.

        Parameters
        ----------
        a, b : SurfacePoints
            ``S`` start and end points.
        sleeves : list of (n_i,) int arrays, or CSR ``(faces, offsets (S+1,))``, optional
            Face walks from ``a[i].face`` to ``b[i].face``, consecutive faces adjacent (repeats and
            back-and-forth detours are allowed and cancelled). None: initial sleeves from scratch
            (:func:`sleeves_between`).

        Returns
        -------
        PathSet

        Raises
        ------
        EmbeddingError
            Mismatched counts, a sleeve that does not start/end at its points' faces, or
            non-adjacent consecutive faces.
        """
        mesh = self.mesh
        a = _as_points(a, "a", mesh)
        b = _as_points(b, "b", mesh)
        if len(a) != len(b):
            raise EmbeddingError(f"{len(a)} start points but {len(b)} end points")
        faces, off = self.sleeves_between(a, b) if sleeves is None else _as_csr(sleeves, len(a))
        if len(off) - 1 != len(a):
            raise EmbeddingError(f"{len(off) - 1} sleeves for {len(a)} segments")
        _check_walks(mesh, faces, off, "sleeve")
        bad = (faces[off[:-1]] != a.face) | (faces[off[1:] - 1] != b.face)
        if bad.any():
            s = int(np.flatnonzero(bad)[0])
            raise EmbeddingError(f"sleeve {s} does not start and end at its points' faces")
        return _run(self, a, b, faces, off)

    def sleeves_between(self, a: SurfacePoints, b: SurfacePoints) -> tuple[np.ndarray, np.ndarray]:
        """Initial sleeves from scratch, as CSR: Steiner-graph walks improved by vertex hops.

        A shortest path of a Steiner graph (:data:`STEINER_POINTS` points per edge, A*) gives a
        first sleeve; its path is shortened (flip-out) and then moved over single vertices while
        that makes it shorter (at most :data:`MAX_HOPS` times). The hops matter: a walk that passes
        a cone vertex on the wrong side leads to a slightly longer geodesic on that side, which no
        local shortening leaves (a few percent of random short pairs before the hops, none after:
        ``docs/measurements.md``). Plain dual-graph (face centroid) walks, the
        textbook start, zigzag and still miss after the hops now and then, which the finer
        Steiner graph does not. Only for initialization: the optimizer keeps sleeves with
        :func:`update_paths`.

        Parameters
        ----------
        a, b : SurfacePoints
            ``S`` start and end points.

        Returns
        -------
        faces : (n,) int64
        offsets : (S+1,) int64
        """
        mesh = self.mesh
        a = _as_points(a, "a", mesh)
        b = _as_points(b, "b", mesh)
        faces, off = steiner_paths(
            a.face, b.face, a.positions(mesh), b.positions(mesh), mesh.FE, mesh.EF, mesh.E, mesh.V,
            STEINER_POINTS,
        )  # fmt: skip
        MI, MF, VD = self.packed
        faces, off, _ = improve_batch(
            faces, off, a.bary, b.bary, MI, MF, VD, FLIP_TOL, MAX_ROUNDS, MAX_HOPS
        )
        return faces, off

    def update_paths(
        self,
        paths: PathSet,
        a: SurfacePoints,
        b: SurfacePoints,
        walks,
        walk_a: np.ndarray,
        walk_b: np.ndarray,
    ) -> PathSet:
        """Re-shorten every segment after its end nodes moved (the optimizer's per-iteration call).

        Segment ``i``'s new sleeve is ``reversed(walk_a[i]) + old sleeve + walk_b[i]`` (reduced),
        then the flip-out loop runs from there, so the homotopy class is kept.

        Parameters
        ----------
        paths : PathSet
            The current paths (``S`` segments).
        a, b : SurfacePoints
            ``S`` new start and end points.
        walks : TraceSet or tuple (faces, offsets)
            Face walks in CSR form, e.g. of the nodes (:func:`layoutopt.embedding.trace.trace_many`).
        walk_a, walk_b : (S,) int array
            Walk of each segment's start / end node in ``walks``; -1 if the node did not move.
            With nodes traced once each: ``walk_a = segments[:, 0]``, ``walk_b = segments[:, 1]``.

        Returns
        -------
        PathSet
        """
        mesh = self.mesh
        a = _as_points(a, "a", mesh)
        b = _as_points(b, "b", mesh)
        S = len(paths)
        wa = np.asarray(walk_a, dtype=np.int64).ravel()
        wb = np.asarray(walk_b, dtype=np.int64).ravel()
        if not (len(a) == len(b) == len(wa) == len(wb) == S):
            raise EmbeddingError(f"update of {S} segments got inputs of other lengths")
        wf, wo = (walks.faces, walks.offsets) if hasattr(walks, "offsets") else walks
        wf = np.asarray(wf, dtype=np.int64)
        wo = np.asarray(wo, dtype=np.int64)
        if not ((-1 <= wa) & (wa < len(wo) - 1) & (-1 <= wb) & (wb < len(wo) - 1)).all():
            raise EmbeddingError("a walk index is outside the given walks")
        off = np.empty(S + 1, np.int64)
        faces = join_walks(paths.faces, paths.face_offsets, wf, wo, wa, wb, off)
        if off[0] < 0:
            raise EmbeddingError(
                f"segment {-1 - int(off[0])}: a walk does not start at its old face"
            )
        bad = (faces[off[:-1]] != a.face) | (faces[off[1:] - 1] != b.face)
        if bad.any():
            s = int(np.flatnonzero(bad)[0])
            raise EmbeddingError(f"segment {s}: its walks do not end at the new points' faces")
        return _run(self, a, b, faces, off)


def shortest_paths(
    mesh: TriMesh,
    a: SurfacePoints,
    b: SurfacePoints,
    sleeves: Sequence[np.ndarray] | tuple[np.ndarray, np.ndarray] | None = None,
) -> PathSet:
    """One-off :meth:`GeodesicSolver.shortest_paths`."""
    return GeodesicSolver(mesh).shortest_paths(a, b, sleeves)


def sleeves_between(
    mesh: TriMesh, a: SurfacePoints, b: SurfacePoints
) -> tuple[np.ndarray, np.ndarray]:
    """One-off :meth:`GeodesicSolver.sleeves_between`."""
    return GeodesicSolver(mesh).sleeves_between(a, b)


def update_paths(
    mesh: TriMesh,
    paths: PathSet,
    a: SurfacePoints,
    b: SurfacePoints,
    walks,
    walk_a: np.ndarray,
    walk_b: np.ndarray,
) -> PathSet:
    """One-off :meth:`GeodesicSolver.update_paths`."""
    return GeodesicSolver(mesh).update_paths(paths, a, b, walks, walk_a, walk_b)


def shortest_path(
    mesh: TriMesh, a: SurfacePoints, b: SurfacePoints, sleeve: np.ndarray | None = None
) -> SegmentPath:
    """Locally shortest path from ``a`` to ``b`` (length-1 SurfacePoints) in ``sleeve``'s class.

    ``sleeve`` is a face walk from ``a.face`` to ``b.face``; None uses :func:`sleeves_between`.
    """
    if len(a) != 1 or len(b) != 1:
        raise EmbeddingError(f"shortest_path takes single points, got {len(a)} and {len(b)}")
    return shortest_paths(mesh, a, b, None if sleeve is None else [sleeve]).path(0)


def sleeve_from_polyline(
    mesh: TriMesh,
    points3d: np.ndarray,
    spacing: float | None = None,
    first_face: int | None = None,
    last_face: int | None = None,
) -> np.ndarray:
    """Sleeve following a 3D polyline near the surface (used to load a layout cage).

    The polyline is sampled every ``spacing`` (default a quarter of the mean edge length), each
    sample goes to its closest face, and consecutive faces that are not adjacent are joined by
    dual shortest walks (face centroids, A*); back-and-forth detours are cancelled.

    Parameters
    ----------
    mesh : TriMesh
    points3d : (p, 3) array
        The polyline; its first and last points should lie on the surface (the nodes).
    spacing : float, optional
    first_face, last_face : int, optional
        Faces the walk must start / end in (the nodes' faces), joined to the located ones if
        they differ (a node pushed inside its face by a hair may locate in the neighbour).

    Returns
    -------
    (n,) int64
        Face walk from the face of the first point (or ``first_face``) to that of the last.
    """
    return sleeves_from_polylines(mesh, [points3d], spacing, [first_face], [last_face])[0]


def sleeves_from_polylines(
    mesh: TriMesh,
    polylines: list[np.ndarray],
    spacing: float | None = None,
    first_faces: list[int | None] | None = None,
    last_faces: list[int | None] | None = None,
) -> list[np.ndarray]:
    """:func:`sleeve_from_polyline` of many polylines, with one closest-point query for all of
    their samples (the query builds a search tree of the mesh each time it is called).

    Examples
    --------
    >>> sleeves = sleeves_from_polylines(mesh, lines, first_faces=fa, last_faces=fb)
    """
    h = 0.25 * mesh.mean_edge_length if spacing is None else float(spacing)
    samples = [_polyline_samples(X, h) for X in polylines]
    pts, _ = locate(mesh, np.concatenate(samples))
    faces = np.split(pts.face, np.cumsum([len(x) for x in samples])[:-1])
    P_all = np.split(pts.positions(mesh), np.cumsum([len(x) for x in samples])[:-1])
    C = mesh.face_centroids
    firsts = first_faces if first_faces is not None else [None] * len(polylines)
    lasts = last_faces if last_faces is not None else [None] * len(polylines)
    return [_walk_through(mesh, f, P, a, b, C) for f, P, a, b in zip(faces, P_all, firsts, lasts)]


def _polyline_samples(points3d: np.ndarray, h: float) -> np.ndarray:
    """The polyline's points with extra samples at most ``h`` apart along each piece."""
    X = np.asarray(points3d, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or len(X) == 0 or not np.isfinite(X).all():
        raise EmbeddingError(f"polyline must be a finite (p, 3) array, got shape {X.shape}")
    if len(X) > 1:
        seg = np.linalg.norm(np.diff(X, axis=0), axis=1)
        n = np.maximum(1, np.ceil(seg / h).astype(np.int64))
        w = np.concatenate([np.arange(c) / c for c in n])
        i0 = np.repeat(np.arange(len(seg)), n)
        X = np.concatenate([(1 - w)[:, None] * X[i0] + w[:, None] * X[i0 + 1], X[-1:]])
    return X


def _walk_through(
    mesh: TriMesh,
    f: np.ndarray,
    P: np.ndarray,
    first_face: int | None,
    last_face: int | None,
    C: np.ndarray,
) -> np.ndarray:
    """Face walk through the located samples (faces ``f``, points ``P``), pinned to the end
    faces when given; ``C`` holds the face centroids."""
    for face in (first_face, last_face):
        if face is not None and not 0 <= int(face) < mesh.num_faces:
            raise EmbeddingError(f"face {face} is outside the mesh")
    if first_face is not None:
        f = np.concatenate([[int(first_face)], f])
        P = np.concatenate([C[[int(first_face)]], P])
    if last_face is not None:
        f = np.concatenate([f, [int(last_face)]])
        P = np.concatenate([P, C[[int(last_face)]]])
    keep = np.ones(len(f), bool)
    keep[1:] = f[1:] != f[:-1]
    f, P = f[keep], P[keep]
    if len(f) > 1:
        adjacent = (mesh.FF[f[:-1]] == f[1:, None]).any(axis=1)
        gap = np.flatnonzero(~adjacent)
        wf, wo = dual_paths(f[gap], f[gap + 1], P[gap], P[gap + 1], mesh.FF, C)
        pieces = [f[:1]]
        g = 0
        for i in range(len(f) - 1):
            if adjacent[i]:
                pieces.append(f[i + 1 : i + 2])
            else:
                pieces.append(wf[wo[g] + 1 : wo[g + 1]])
                g += 1
        f = np.concatenate(pieces)
    out = np.empty(len(f), np.int64)
    n = reduce_walk(f, 0, len(f), out)
    return out[:n]


def update_sleeve(
    mesh: TriMesh,
    sleeve: np.ndarray,
    walk_a: np.ndarray | None = None,
    walk_b: np.ndarray | None = None,
) -> np.ndarray:
    """Sleeve of a segment after its end nodes moved along traced walks (homotopy kept).

    The new sleeve is ``reversed(walk_a)`` joined to ``sleeve`` joined to ``walk_b``, with
    back-and-forth detours cancelled; pass it to :func:`shortest_path` with the new points to
    shorten it. Nothing is recomputed by a global shortest path, which could jump to another homotopy class
    around a handle.

    Parameters
    ----------
    mesh : TriMesh
    sleeve : (n,) int array
        The old sleeve.
    walk_a, walk_b : (w,) int array, optional
        Faces crossed by the start / end node, from its old face to its new one
        (:func:`layoutopt.embedding.trace.trace`); None if it did not move.

    Returns
    -------
    (n',) int64
    """
    sleeve = np.asarray(sleeve, dtype=np.int64).ravel()
    parts = []
    if walk_a is not None:
        walk_a = np.asarray(walk_a, dtype=np.int64).ravel()
        if len(walk_a) == 0 or walk_a[0] != sleeve[0]:
            raise EmbeddingError("walk_a does not start at the sleeve's first face")
        parts.append(walk_a[:0:-1])
    parts.append(sleeve)
    if walk_b is not None:
        walk_b = np.asarray(walk_b, dtype=np.int64).ravel()
        if len(walk_b) == 0 or walk_b[0] != sleeve[-1]:
            raise EmbeddingError("walk_b does not start at the sleeve's last face")
        parts.append(walk_b[1:])
    f = np.concatenate(parts)
    _check_walks(mesh, f, np.array([0, len(f)]), "sleeve")
    out = np.empty(len(f), np.int64)
    n = reduce_walk(f, 0, len(f), out)
    return out[:n]
