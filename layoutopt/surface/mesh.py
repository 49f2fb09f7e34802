"""Triangle mesh with validated topology and derived arrays computed once.

Conventions used by every module of the package:

* ``V`` is ``(n, 3)`` float64 and ``F`` is ``(m, 3)`` int64, faces counter-clockwise seen from
  outside.
* Local edge ``i`` of face ``f`` runs from corner ``i`` to corner ``(i + 1) % 3``, i.e. from
  ``F[f, i]`` to ``F[f, (i + 1) % 3]``; it is opposite corner ``(i + 2) % 3``.
* ``E`` is ``(ne, 2)`` with ``E[e, 0] < E[e, 1]``; ``FE[f, i]`` is the global edge of local edge
  ``i``. An edge crossing ``(e, t)`` is the point ``(1 - t) V[E[e, 0]] + t V[E[e, 1]]``.
* ``EF[e, 0]`` is the face in which edge ``e`` runs from ``E[e, 0]`` to ``E[e, 1]``, ``EF[e, 1]``
  the face in which it runs backwards, ``-1`` on the boundary.
* ``FF[f, i]`` is the face across local edge ``i`` (``-1`` on the boundary) and ``FFi[f, i]`` the
  local index of the same edge in that face.
* Face frames: ``frame[f] = (x, y, n)`` rows, ``x`` along local edge 0, ``n`` the unit normal.
  ``V2[f]`` is ``(3, 2)``, the face's corners in its own frame with corner 0 at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import MeshError
from layoutopt.io import read_mesh

if TYPE_CHECKING:
    from layoutopt.surface.split import BoundarySplit


@dataclass(frozen=True)
class Similarity:
    """The transform ``x -> scale * (x - center)`` applied by :meth:`TriMesh.normalized`."""

    center: np.ndarray
    scale: float

    def apply(self, X: np.ndarray) -> np.ndarray:
        """Map ``(k, 3)`` points with the transform."""
        return (np.asarray(X, dtype=np.float64) - self.center) * self.scale

    def invert(self, X: np.ndarray) -> np.ndarray:
        """Map ``(k, 3)`` points back to the original coordinates."""
        return np.asarray(X, dtype=np.float64) / self.scale + self.center


#: Cached properties that depend only on ``F`` (shared between a mesh and its normalized copy).
_TOPOLOGY = ("_halfedges", "_edge_data", "_ff", "_face_adjacency_matrix", "boundary_loops")


class TriMesh:
    """A validated, oriented, connected 2-manifold triangle mesh; immutable.

    ``V`` and ``F`` are read-only copies of the inputs and every derived array is computed once,
    so a mesh can be shared by any number of users (two surfaces of an inter-surface map, the
    levels of a multi-resolution run) without one changing it under another.

    Parameters
    ----------
    V : (n, 3) array of float
        Vertex positions.
    F : (m, 3) array of int
        Faces, consistently oriented.
    name : str
        Shown in error messages.
    validate : bool
        Check manifoldness, orientation, connectivity and degeneracy (raises :class:`MeshError`).
    transform : Similarity, optional
        Map from the coordinates the mesh came in (its file's) to ``V``'s; the identity by
        default, set by :meth:`normalized`.
    split : BoundarySplit, optional
        How this mesh refines the user's (pinched boundary vertices and ear triangles split,
        :mod:`layoutopt.surface.split`); ``None`` when it is the user's mesh as given.

    Examples
    --------
    >>> mesh = TriMesh(V, F).normalized()  # unit area, area centroid at the origin
    >>> mesh.genus, mesh.num_faces
    """

    def __init__(
        self,
        V: np.ndarray,
        F: np.ndarray,
        name: str = "mesh",
        validate: bool = True,
        transform: Similarity | None = None,
        split: BoundarySplit | None = None,
    ):
        self.V = np.array(V, dtype=np.float64, order="C")
        self.F = np.array(F, dtype=np.int64, order="C")
        self.V.flags.writeable = False
        self.F.flags.writeable = False
        self.name = name
        self.transform = transform or Similarity(np.zeros(3), 1.0)
        self.split = split
        if validate:
            self._validate()

    # ------------------------------------------------------------------ validation
    def _fail(self, what: str) -> None:
        raise MeshError(f"{self.name}: {what}")

    def _validate(self) -> None:
        V, F = self.V, self.F
        if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
            self._fail(f"vertex array has shape {V.shape}, expected (n, 3) with n > 0")
        if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
            self._fail(f"face array has shape {F.shape}, expected (m, 3) with m > 0")
        if not np.isfinite(V).all():
            bad = int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])
            self._fail(f"vertex {bad} has a non-finite coordinate")
        if F.min() < 0 or F.max() >= len(V):
            self._fail("a face references a vertex index out of range")
        rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
        if rep.any():
            self._fail(f"face {int(np.flatnonzero(rep)[0])} repeats a vertex")
        key = np.sort(F, axis=1)
        _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
        if (counts > 1).any():
            self._fail(f"face {int(first[np.flatnonzero(counts > 1)[0]])} is duplicated")
        # An undirected edge with more than two faces is non-manifold; a directed half-edge used
        # twice means two neighbours disagree on orientation.
        n = len(V)
        he = self._halfedges
        und = np.sort(he, axis=1)
        ucode, ucnt = np.unique(und[:, 0] * n + und[:, 1], return_counts=True)
        if (ucnt > 2).any():
            a, b = divmod(int(ucode[np.flatnonzero(ucnt > 2)[0]]), n)
            self._fail(f"edge ({a}, {b}) is non-manifold: it has {int(ucnt.max())} faces")
        dcode, dcnt = np.unique(he[:, 0] * n + he[:, 1], return_counts=True)
        if (dcnt > 1).any():
            a, b = divmod(int(dcode[np.flatnonzero(dcnt > 1)[0]]), n)
            self._fail(f"faces are not consistently oriented at edge ({a}, {b})")
        used = np.zeros(len(V), bool)
        used[F.ravel()] = True
        if not used.all():
            self._fail(f"vertex {int(np.flatnonzero(~used)[0])} is not used by any face")
        area2 = np.linalg.norm(self.face_normals_unnormalized, axis=1)
        scale = np.linalg.norm(V.max(0) - V.min(0)) ** 2
        deg = area2 <= 1e-14 * scale
        if deg.any():
            self._fail(f"face {int(np.flatnonzero(deg)[0])} is degenerate (zero area)")
        self._check_vertex_manifold()
        ncomp, _ = connected_components(self._face_adjacency_matrix, directed=False)
        if ncomp != 1:
            self._fail(f"mesh has {ncomp} connected components, expected 1")

    def _check_vertex_manifold(self) -> None:
        # The corners at a vertex must form a single fan. Corners (v, f0) and (v, f1) are linked
        # when f0 and f1 share an edge incident to v; one component per vertex means one fan.
        F, EF, E = self.F, self.EF, self.E
        m = len(F)
        keys = F.ravel() * m + np.repeat(np.arange(m), 3)
        order = np.argsort(keys)
        sorted_keys = keys[order]
        inner = np.flatnonzero(~self.is_boundary_edge)
        rows, cols = [], []
        for end in (0, 1):
            v = E[inner, end]
            rows.append(order[np.searchsorted(sorted_keys, v * m + EF[inner, 0])])
            cols.append(order[np.searchsorted(sorted_keys, v * m + EF[inner, 1])])
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        A = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * m, 3 * m))
        _, label = connected_components(A, directed=False)
        pairs = np.unique(np.stack([F.ravel(), label], 1), axis=0)
        fans = np.bincount(pairs[:, 0], minlength=len(self.V))
        if (fans > 1).any():
            self._fail(f"vertex {int(np.flatnonzero(fans > 1)[0])} is non-manifold (several fans)")

    # ------------------------------------------------------------------ construction
    @property
    def num_vertices(self) -> int:
        return len(self.V)

    @property
    def num_faces(self) -> int:
        return len(self.F)

    @property
    def num_edges(self) -> int:
        return len(self.E)

    @cached_property
    def _halfedges(self) -> np.ndarray:
        F = self.F
        return np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)

    @cached_property
    def _edge_data(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        he = self._halfedges
        und = np.sort(he, axis=1)
        E, inv = np.unique(und, axis=0, return_inverse=True)
        inv = inv.ravel()
        FE = inv.reshape(-1, 3)
        EF = -np.ones((len(E), 2), np.int64)
        forward = he[:, 0] < he[:, 1]
        faces = np.repeat(np.arange(len(self.F)), 3)
        EF[inv[forward], 0] = faces[forward]
        EF[inv[~forward], 1] = faces[~forward]
        return E, FE, EF

    @property
    def E(self) -> np.ndarray:
        """(ne, 2) int64 edges with ``E[e, 0] < E[e, 1]``."""
        return self._edge_data[0]

    @property
    def FE(self) -> np.ndarray:
        """(m, 3) int64: global edge of each local edge."""
        return self._edge_data[1]

    @property
    def EF(self) -> np.ndarray:
        """(ne, 2) int64: face where the edge runs forward, face where it runs backward (-1)."""
        return self._edge_data[2]

    @cached_property
    def _ff(self) -> tuple[np.ndarray, np.ndarray]:
        FE, EF = self.FE, self.EF
        f = np.arange(len(self.F))[:, None]
        other = np.where(EF[FE, 0] == f, EF[FE, 1], EF[FE, 0])
        FFi = -np.ones_like(FE)
        ok = other >= 0
        # local index of the same edge in the neighbour
        nb_edges = FE[np.where(ok, other, 0)]  # (m, 3, 3)
        match = nb_edges == FE[:, :, None]
        FFi[ok] = np.argmax(match, axis=2)[ok]
        return other, FFi

    @property
    def FF(self) -> np.ndarray:
        """(m, 3) int64: neighbouring face across each local edge, -1 on the boundary."""
        return self._ff[0]

    @property
    def FFi(self) -> np.ndarray:
        """(m, 3) int64: local index in ``FF[f, i]`` of the shared edge, -1 on the boundary."""
        return self._ff[1]

    @cached_property
    def _face_adjacency_matrix(self) -> sp.csr_matrix:
        EF = self.EF
        inner = ~self.is_boundary_edge
        a, b = EF[inner, 0], EF[inner, 1]
        m = len(self.F)
        return sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m)).tocsr()

    # ------------------------------------------------------------------ geometry
    @cached_property
    def face_normals_unnormalized(self) -> np.ndarray:
        V, F = self.V, self.F
        return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(m,) face areas."""
        return 0.5 * np.linalg.norm(self.face_normals_unnormalized, axis=1)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(m, 3) unit face normals."""
        return self.face_normals_unnormalized / (2.0 * self.face_areas[:, None])

    @cached_property
    def face_centroids(self) -> np.ndarray:
        """(m, 3) face centroids."""
        return self.V[self.F].mean(axis=1)

    @cached_property
    def aabb(self):
        """libigl AABB tree of the faces for closest-point queries, built once (building it
        costs hundreds of queries, ``docs/measurements.md``)."""
        import igl

        tree = igl.AABB()
        tree.init(self.V, self.F)
        return tree

    @property
    def total_area(self) -> float:
        return float(self.face_areas.sum())

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """(ne,) edge lengths."""
        return np.linalg.norm(self.V[self.E[:, 1]] - self.V[self.E[:, 0]], axis=1)

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """(m, 3) interior angle at each corner."""
        V, F = self.V, self.F
        P = V[F]
        a = np.roll(P, -1, axis=1) - P
        b = np.roll(P, 1, axis=1) - P
        cos = np.einsum("fij,fij->fi", a, b)
        sin = np.linalg.norm(np.cross(a, b), axis=2)
        return np.arctan2(sin, cos)

    @cached_property
    def angle_sums(self) -> np.ndarray:
        """(n,) total angle around each vertex."""
        s = np.zeros(len(self.V))
        np.add.at(s, self.F.ravel(), self.corner_angles.ravel())
        return s

    @cached_property
    def is_boundary_edge(self) -> np.ndarray:
        """(ne,) bool: edges with a single face."""
        return (self.EF < 0).any(axis=1)

    @cached_property
    def is_boundary_vertex(self) -> np.ndarray:
        """(n,) bool."""
        b = np.zeros(len(self.V), bool)
        b[self.E[self.is_boundary_edge].ravel()] = True
        return b

    @cached_property
    def angle_defects(self) -> np.ndarray:
        """(n,) discrete Gaussian curvature: ``2 pi - angle sum`` inside, ``pi - sum`` on the boundary."""
        full = np.where(self.is_boundary_vertex, np.pi, 2 * np.pi)
        return full - self.angle_sums

    @cached_property
    def face_frames(self) -> np.ndarray:
        """(m, 3, 3): rows ``x`` (along local edge 0), ``y = n x x``, ``n``."""
        V, F = self.V, self.F
        x = V[F[:, 1]] - V[F[:, 0]]
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        n = self.face_normals
        y = np.cross(n, x)
        return np.stack([x, y, n], axis=1)

    @cached_property
    def V2(self) -> np.ndarray:
        """(m, 3, 2): corners of each face in its own frame, corner 0 at the origin."""
        P = self.V[self.F] - self.V[self.F[:, :1]]
        return np.einsum("fkj,fij->fik", self.face_frames[:, :2], P)

    @cached_property
    def mean_edge_length(self) -> float:
        return float(self.edge_lengths.mean())

    # ------------------------------------------------------------------ topology summary
    @property
    def euler_characteristic(self) -> int:
        return len(self.V) - len(self.E) + len(self.F)

    @cached_property
    def boundary_loops(self) -> int:
        """Number of boundary loops."""
        be = self.E[self.is_boundary_edge]
        if len(be) == 0:
            return 0
        n = len(self.V)
        A = sp.coo_matrix((np.ones(len(be)), (be[:, 0], be[:, 1])), shape=(n, n))
        ncomp, lab = connected_components(A, directed=False)
        return len(np.unique(lab[be[:, 0]]))

    @property
    def genus(self) -> int:
        """Genus from ``chi = 2 - 2g - b``."""
        return (2 - self.euler_characteristic - self.boundary_loops) // 2

    # ------------------------------------------------------------------ transforms
    def normalized(self) -> TriMesh:
        """A copy moved so that its area centroid is at the origin and scaled to unit total area
        (the paper's setup, Section 7).

        Its :attr:`transform` is composed with this mesh's, so that ``transform.apply`` maps the
        original (file) coordinates to the normalized ones. The topology (edges, adjacency,
        boundary loops) is shared, not recomputed.
        """
        P = self.V[self.F]
        centroid = (self.face_areas[:, None] * P.mean(axis=1)).sum(0) / self.total_area
        step = Similarity(centroid, 1.0 / np.sqrt(self.total_area))
        prev = self.transform
        out = TriMesh(
            step.apply(self.V),
            self.F,
            self.name,
            validate=False,
            transform=Similarity(prev.center + centroid / prev.scale, prev.scale * step.scale),
            split=self.split,
        )
        for name in _TOPOLOGY:
            if name in self.__dict__:
                out.__dict__[name] = self.__dict__[name]
        return out

    @cached_property
    def user(self) -> TriMesh:
        """The mesh as the user gave it, before :attr:`split` (in this mesh's frame, not
        validated again: a pinched vertex is back); this mesh itself when nothing was split."""
        if self.split is None:
            return self
        n = self.split.num_vertices
        return TriMesh(
            self.V[:n], self.split.F, self.name, validate=False, transform=self.transform
        )

    def fan_walk(self, f: int, g: int) -> list[int] | None:
        """Faces from ``f`` to ``g`` around a vertex they share, both included, the shorter of
        the two ways round (``[f, g]`` for adjacent faces); ``None`` when they share no vertex.
        A sleeve extended by such a walk keeps its homotopy class: no layout node lies on a
        vertex."""
        best = None
        for v in np.intersect1d(self.F[f], self.F[g]):
            for first in (e for e in self.FE[f] if v in self.E[e]):
                walk, e = [int(f)], int(first)
                while walk[-1] != g and len(walk) <= self.num_faces:
                    a, b = self.EF[e]
                    nxt = int(b if a == walk[-1] else a)
                    if nxt < 0 or nxt == f:
                        break
                    walk.append(nxt)
                    e = int(next(x for x in self.FE[nxt] if x != e and v in self.E[x]))
                if walk[-1] == g and (best is None or len(walk) < len(best)):
                    best = walk
        return best

    def summary(self) -> dict:
        """Counts shown by ``layoutopt check`` (of this mesh; ``split`` says what a split added to
        the user's)."""
        out = {
            "vertices": self.num_vertices,
            "faces": self.num_faces,
            "edges": self.num_edges,
            "genus": self.genus,
            "boundary_loops": self.boundary_loops,
            "area": self.total_area,
        }
        if self.split is not None:
            out["split"] = {
                "pinched_vertices": int(len(np.unique(self.split.duplicate_of))),
                "ears": int(len(self.split.ears)),
            }
        return out


def load_mesh(path: str | Path, normalize: bool = True) -> TriMesh:
    """Load an OBJ, OFF or PLY triangle mesh, split what an open surface's boundary cannot pass
    and validate it.

    Exactly coincident vertices are welded first; then pinched boundary vertices are duplicated
    and faces with two boundary edges split (their inner edges at the midpoints)
    (:func:`~layoutopt.surface.split.split_boundary`, recorded in ``mesh.split``; the surface is
    unchanged).

    Parameters
    ----------
    path : str or Path
        Mesh file.
    normalize : bool
        Return :meth:`TriMesh.normalized` (unit area, area centroid at the origin; the paper's
        setup); ``mesh.transform`` maps the file's coordinates to the mesh's.

    Raises
    ------
    MeshError
        Missing or unreadable file, non-triangle faces, or failed validation.

    Examples
    --------
    >>> mesh = load_mesh("bunny.obj")
    >>> original = mesh.transform.invert(mesh.V)  # back to the file's coordinates
    """
    from layoutopt.surface.split import split_boundary  # it uses surface points, which use TriMesh

    V, F = read_mesh(path)
    V, F, split = split_boundary(*_merge_duplicate_vertices(V, F))
    mesh = TriMesh(V, F, name=str(path), split=split)
    return mesh.normalized() if normalize else mesh


def _merge_duplicate_vertices(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weld exactly coincident vertices (OBJ files split them at texture seams) and drop unused ones."""
    uniq, inv = np.unique(V, axis=0, return_inverse=True)
    inv = inv.ravel()
    if len(uniq) == len(V):
        used = np.unique(F)
        if len(used) == len(V):
            return V, F
    F = inv[F]
    used = np.unique(F)
    remap = -np.ones(len(uniq), np.int64)
    remap[used] = np.arange(len(used))
    return uniq[used], remap[F]
