"""The map between two surfaces that carry one layout (paper, Section 7.6).

Each embedding's patches have a harmonic map onto their rectangles (Section 5.1); scaled to the
unit square, with the layout's corner 0 of the patch at the origin and its side 0 along ``s``,
they give every point of the surface *patch coordinates* ``(p, s, t)``. Both embeddings share
the layout, so ``(p, s, t)`` names a point on each surface, and the map A -> B is

    point of A  ->  (p, s, t) in A's maps  ->  the point of B at (p, s, t) in B's maps.

Both halves are point locations, done for all points at once:

* surface -> patch coordinates (:meth:`PatchCoordinates.to_patch`): the point lies in one of
  the overlay faces cut from its target face; the one whose barycentric coordinates are all
  non-negative (the largest smallest coordinate, for points on a cut) gives the uv by
  interpolation;
* patch coordinates -> surface (:meth:`PatchCoordinates.from_patch`): the overlay faces' uv
  triangles are binned into a uniform grid over each patch's unit square; each query is tested
  against the triangles of its cell only.

The boundary of each rectangle is parametrized by arc length along each side (Section 5.1), the
same from both patches of an arc, so the map is continuous across arcs; it is a bijection when
neither harmonic map flips a triangle (the flipped patches fall back to uniform weights, which
cannot flip: :func:`~layoutopt.energy.grid_maps.patch_grid_maps`).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from layoutopt.correspond import _map_kernels as kern
from layoutopt.embedding.embedding import Embedding, face_fingerprint
from layoutopt.energy.grid_maps import patch_grid_maps, patch_turns
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import EmbeddingError, LayoutError, LayoutoptError
from layoutopt.files import atomic_write_bytes, check_input_file
from layoutopt.io import NUMPY_READ_ERRORS
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints, triangle_barycentric

#: Grid cells per uv triangle of a patch (on average) in :meth:`PatchCoordinates.from_patch`.
CELLS_PER_TRIANGLE = 1.0


@dataclass
class SurfaceMap:
    """Images of points of one surface on the other.

    Attributes
    ----------
    points : SurfacePoints
        Image of each point: a face of the destination mesh and barycentric coordinates.
    X : (k, 3) float64
        Their positions.
    patch : (k,) int64
        The layout patch each point went through.
    st : (k, 2) float64
        Its patch coordinates.
    """

    points: SurfacePoints
    X: np.ndarray
    patch: np.ndarray
    st: np.ndarray


class PatchCoordinates:
    """Patch coordinates ``(p, s, t)`` of one embedding: its overlay and unit-square maps.

    Parameters
    ----------
    emb : Embedding
        A valid embedding.

    Raises
    ------
    LayoutError
        A patch that is not a quad.
    EmbeddingError
        The embedding is invalid, or a patch's map flips triangles even with uniform weights.

    Attributes
    ----------
    mesh : TriMesh
    F : (nf, 3) int64
        Overlay faces.
    V : (nv, 3) float64
        Overlay vertices.
    uv : (nf, 3, 2) float64
        Unit-square coordinates of each overlay face's corners, in its patch.
    patch : (nf,) int64
    face_of_target : (nf,) int64
    uniform_patches : (f,) int64
        Patches whose cotangent map flips triangles, mapped with uniform weights instead.

    Examples
    --------
    >>> ca, cb = PatchCoordinates(pair.a), PatchCoordinates(pair.b)
    >>> image = map_points(ca, cb, vertex_points(pair.a.mesh))
    """

    def __init__(self, emb: Embedding):
        ov = build_overlay(emb)
        if not ov.is_valid:
            raise EmbeddingError(f"{emb.mesh.name}: the embedding is invalid: {ov.reason}")
        layout = emb.layout
        if not layout.is_quad.all():
            p = int(np.flatnonzero(~layout.is_quad)[0])
            raise LayoutError(
                f"patch {p} has {int(layout.patch_corner_counts[p])} corners: the map between "
                "surfaces needs a quad layout (unit squares)"
            )
        system = PatchSystem.of_overlay(ov, layout.num_patches)
        ones = np.ones((layout.num_patches, 2), dtype=np.int64)
        uv_copy, _, fallback = patch_grid_maps(system, ov, ones, patch_turns(layout, system, ov))
        self.mesh: TriMesh = emb.mesh
        self.num_patches = layout.num_patches
        self.F = ov.F
        self.V = ov.V
        self.uv = uv_copy[system.face_copies]
        self.patch = np.asarray(ov.patch_of_face, dtype=np.int64)
        self.face_of_target = np.asarray(ov.face_of_target, dtype=np.int64)
        self.uniform_patches = fallback
        order = np.argsort(self.face_of_target, kind="stable")
        self._by_target = order
        self._target_start = np.searchsorted(
            self.face_of_target[order], np.arange(self.mesh.num_faces + 1)
        )
        self._grid = _UvGrid(self.uv, self.patch, self.num_patches)

    def to_patch(self, points: SurfacePoints) -> tuple[np.ndarray, np.ndarray]:
        """Patch coordinates of surface points.

        Parameters
        ----------
        points : SurfacePoints
            ``k`` points of :attr:`mesh`.

        Returns
        -------
        patch : (k,) int64
        st : (k, 2) float64
            In ``[0, 1]^2``.
        """
        X = points.positions(self.mesh)
        lo = self._target_start[points.face]
        count = self._target_start[points.face + 1] - lo
        q = np.repeat(np.arange(len(points)), count)
        cand = self._by_target[lo[q] + _ranks(count)]
        w = triangle_barycentric(self.V[self.F[cand]], X[q])
        best = _best_per_query(q, w.min(axis=1), len(points))
        f, w = cand[best], _clean(w[best])
        return self.patch[f], np.einsum("ki,kij->kj", w, self.uv[f])

    def from_patch(self, patch: np.ndarray, st: np.ndarray) -> tuple[SurfacePoints, np.ndarray]:
        """Surface points at patch coordinates.

        Parameters
        ----------
        patch : (k,) int
        st : (k, 2) float
            Clamped to ``[0, 1]^2``.

        Returns
        -------
        points : SurfacePoints
            Faces of :attr:`mesh` and barycentric coordinates.
        X : (k, 3) float64
            Positions.
        """
        patch = np.asarray(patch, dtype=np.int64)
        st = np.clip(np.asarray(st, dtype=np.float64), 0.0, 1.0)
        f, w = self._grid.locate(patch, st)
        X = np.einsum("ki,kij->kj", w, self.V[self.F[f]])
        face = self.face_of_target[f]
        bary = _clean(triangle_barycentric(self.mesh.V[self.mesh.F[face]], X))
        return SurfacePoints(face, bary), X


def vertex_points(mesh: TriMesh) -> SurfacePoints:
    """Every vertex of ``mesh`` as a surface point (one incident face, a one-hot coordinate)."""
    F = mesh.F
    face = np.empty(mesh.num_vertices, dtype=np.int64)
    corner = np.empty(mesh.num_vertices, dtype=np.int64)
    face[F.ravel()] = np.repeat(np.arange(len(F)), 3)
    corner[F.ravel()] = np.tile(np.arange(3), len(F))
    bary = np.zeros((mesh.num_vertices, 3))
    bary[np.arange(mesh.num_vertices), corner] = 1.0
    return SurfacePoints(face, bary)


def centroid_points(mesh: TriMesh) -> SurfacePoints:
    """Every face's centroid as a surface point."""
    return SurfacePoints(np.arange(mesh.num_faces), np.full((mesh.num_faces, 3), 1.0 / 3.0))


def map_points(src: PatchCoordinates, dst: PatchCoordinates, points: SurfacePoints) -> SurfaceMap:
    """Images on ``dst``'s surface of points of ``src``'s (see the module docstring).

    Parameters
    ----------
    src, dst : PatchCoordinates
        The two embeddings of one layout.
    points : SurfacePoints
        ``k`` points of ``src.mesh``.

    Returns
    -------
    SurfaceMap

    Examples
    --------
    >>> m = map_points(PatchCoordinates(pair.a), PatchCoordinates(pair.b), vertex_points(man))
    >>> m.points.face, m.points.bary, m.X  # the image of every vertex of the man on the woman
    """
    if src.num_patches != dst.num_patches:
        raise LayoutoptError(
            f"the embeddings have {src.num_patches} and {dst.num_patches} patches: not one layout"
        )
    patch, st = src.to_patch(points)
    image, X = dst.from_patch(patch, st)
    return SurfaceMap(image, X, patch, st)


@dataclass
class MapPair:
    """The maps A -> B and B -> A of every vertex and face centroid (what ``correspond`` saves).

    Attributes
    ----------
    vertices_ab, centroids_ab : SurfaceMap
        Images on B of A's vertices and face centroids.
    vertices_ba, centroids_ba : SurfaceMap
        Images on A of B's.
    F_a, F_b : (m, 3) int64
        The faces of A and B (what the barycentric coordinates refer to): the user's meshes'
        (``mesh.user``), also where loading split an open mesh.
    """

    vertices_ab: SurfaceMap
    centroids_ab: SurfaceMap
    vertices_ba: SurfaceMap
    centroids_ba: SurfaceMap
    F_a: np.ndarray
    F_b: np.ndarray


def map_pair(emb_a: Embedding, emb_b: Embedding) -> MapPair:
    """Both maps between two embeddings of one layout, for every vertex and face centroid.

    Examples
    --------
    >>> maps = map_pair(pair.a, pair.b)
    >>> save_map_pair("maps.npz", maps)
    """
    ca, cb = PatchCoordinates(emb_a), PatchCoordinates(emb_b)
    va, fa = user_points(ca.mesh)
    vb, fb = user_points(cb.mesh)
    return MapPair(
        on_user_mesh(map_points(ca, cb, va), cb.mesh),
        on_user_mesh(map_points(ca, cb, fa), cb.mesh),
        on_user_mesh(map_points(cb, ca, vb), ca.mesh),
        on_user_mesh(map_points(cb, ca, fb), ca.mesh),
        ca.mesh.user.F,
        cb.mesh.user.F,
    )


def user_points(mesh: TriMesh) -> tuple[SurfacePoints, SurfacePoints]:
    """The vertices and face centroids of the mesh the user gave (``mesh.user``: before the
    split of an open mesh's ears and pinched vertices, :mod:`layoutopt.surface.split`), as
    points of ``mesh``: a map's file is indexed like the user's mesh."""
    if mesh.split is None:
        return vertex_points(mesh), centroid_points(mesh)
    vertices = vertex_points(mesh)[np.arange(mesh.split.num_vertices)]  # the user's come first
    return vertices, mesh.split.from_user(centroid_points(mesh.user))


def on_user_mesh(image: SurfaceMap, mesh: TriMesh) -> SurfaceMap:
    """``image``, points of ``mesh``, as points of the mesh the user gave (``mesh.user``)."""
    if mesh.split is None:
        return image
    return SurfaceMap(mesh.split.to_user(image.points), image.X, image.patch, image.st)


#: Field names of a :class:`MapPair` in its NPZ file.
_MAP_KEYS = ("vertices_ab", "centroids_ab", "vertices_ba", "centroids_ba")


#: Tolerance of the barycentric and patch coordinates read back from a map file.
_COORD_TOL = 1e-6


def save_map_pair(path: str | Path, maps: MapPair) -> None:
    """Write a :class:`MapPair` as NPZ, atomically: ``<name>_face``, ``<name>_bary``,
    ``<name>_X``, ``<name>_patch``, ``<name>_st`` for each of ``vertices_ab``, ``centroids_ab``,
    ``vertices_ba``, ``centroids_ba``; ``F_a`` and ``F_b`` and their fingerprints
    ``fingerprint_a``, ``fingerprint_b``
    (:func:`~layoutopt.embedding.embedding.face_fingerprint`)."""
    arrays = {
        "F_a": maps.F_a,
        "F_b": maps.F_b,
        "fingerprint_a": np.array(face_fingerprint(maps.F_a)),
        "fingerprint_b": np.array(face_fingerprint(maps.F_b)),
    }
    for key in _MAP_KEYS:
        m: SurfaceMap = getattr(maps, key)
        arrays.update(
            {
                f"{key}_face": m.points.face,
                f"{key}_bary": m.points.bary,
                f"{key}_X": m.X,
                f"{key}_patch": m.patch,
                f"{key}_st": m.st,
            }
        )
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_map_pair(path: str | Path) -> MapPair:
    """Read what :func:`save_map_pair` wrote, validated.

    Every array is checked: the face arrays (integers ``>= 0``, ``(m, 3)``, matching their
    fingerprints), and per map its length (the source's vertex or face count), face indices in
    the destination's range, finite barycentric coordinates in ``[0, 1]`` summing to 1, finite
    positions, patch ids ``>= 0`` and patch coordinates in the unit square.

    Raises
    ------
    LayoutoptError
        A missing, unreadable, truncated or incomplete file, or an array that fails a check; one
        line naming the file and the array.
    """
    path = check_input_file(path, "map", LayoutoptError)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
    except NUMPY_READ_ERRORS as exc:
        raise LayoutoptError(
            f"{path}: not a readable map file (truncated or damaged: {type(exc).__name__})"
        ) from None
    missing = [
        name
        for name in ("F_a", "F_b", *(f"{k}_{f}" for k in _MAP_KEYS for f in _MAP_FIELDS))
        if name not in arrays
    ]
    if missing:
        raise LayoutoptError(f"{path}: not a map file ({missing[0]} missing)")
    F_a = _checked_faces(path, "F_a", arrays)
    F_b = _checked_faces(path, "F_b", arrays)
    counts = {"a": (int(F_a.max()) + 1, len(F_a)), "b": (int(F_b.max()) + 1, len(F_b))}
    parts = {}
    for key in _MAP_KEYS:
        src, dst = key[-2], key[-1]
        n = counts[src][0 if key.startswith("vertices") else 1]
        parts[key] = _checked_map(path, key, arrays, n, counts[dst][1])
    return MapPair(**parts, F_a=F_a, F_b=F_b)


#: Per-map arrays of a map file.
_MAP_FIELDS = ("face", "bary", "X", "patch", "st")


def _checked_faces(path: Path, name: str, arrays: dict) -> np.ndarray:
    F = arrays[name]
    if F.dtype.kind not in "iu" or F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise LayoutoptError(f"{path}: {name} is not an (m, 3) integer face array")
    if F.min() < 0:
        raise LayoutoptError(f"{path}: {name} has a negative vertex index")
    stored = arrays.get(f"fingerprint_{name[-1]}")
    if stored is not None and str(stored) != face_fingerprint(F):
        raise LayoutoptError(f"{path}: {name} does not match its fingerprint (a damaged file)")
    return F.astype(np.int64)


def _checked_map(path: Path, key: str, arrays: dict, n: int, faces: int) -> SurfaceMap:
    """One map's arrays, checked: ``n`` points into a destination of ``faces`` faces."""
    a = {f: arrays[f"{key}_{f}"] for f in _MAP_FIELDS}
    shapes = {"face": (n,), "bary": (n, 3), "X": (n, 3), "patch": (n,), "st": (n, 2)}
    for f, shape in shapes.items():
        if a[f].shape != shape:
            raise LayoutoptError(
                f"{path}: {key}_{f} has shape {a[f].shape}, expected {shape} (one entry per "
                "source vertex or face)"
            )
    for f in ("face", "patch"):
        if a[f].dtype.kind not in "iu":
            raise LayoutoptError(f"{path}: {key}_{f} holds {a[f].dtype} values, not integers")
    for f in ("bary", "X", "st"):
        if a[f].dtype.kind != "f" or not np.isfinite(a[f]).all():
            raise LayoutoptError(f"{path}: {key}_{f} holds values that are not finite numbers")
    face, bary, st = a["face"], a["bary"], a["st"]
    if n and (face.min() < 0 or face.max() >= faces):
        raise LayoutoptError(
            f"{path}: {key}_face has face indices outside 0..{faces - 1} (the destination's)"
        )
    if n and a["patch"].min() < 0:
        raise LayoutoptError(f"{path}: {key}_patch has a negative patch id")
    if (bary < -_COORD_TOL).any() or (np.abs(bary.sum(axis=1) - 1) > _COORD_TOL).any():
        raise LayoutoptError(
            f"{path}: {key}_bary has coordinates outside [0, 1] or not summing to 1"
        )
    if ((st < -_COORD_TOL) | (st > 1 + _COORD_TOL)).any():
        raise LayoutoptError(f"{path}: {key}_st has patch coordinates outside the unit square")
    return SurfaceMap(SurfacePoints(face, bary), a["X"], a["patch"], st)


# ---------------------------------------------------------------------- point location
class _UvGrid:
    """Uniform ``G x G`` grid over every patch's unit square, listing the uv triangles whose
    bounding box meets each cell (one CSR over all patches: cell key ``(p G + j) G + i``)."""

    def __init__(self, uv: np.ndarray, patch: np.ndarray, num_patches: int):
        self.uv = np.ascontiguousarray(uv)
        per_patch = len(uv) / max(num_patches, 1)
        self.G = G = max(1, int(np.ceil(np.sqrt(CELLS_PER_TRIANGLE * per_patch))))
        lo = np.clip(np.floor(uv.min(axis=1) * G).astype(np.int64), 0, G - 1)
        hi = np.clip(np.floor(uv.max(axis=1) * G).astype(np.int64), 0, G - 1)
        nx, ny = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
        tri = np.repeat(np.arange(len(uv)), nx * ny)
        k = _ranks(nx * ny)
        ci = lo[tri, 0] + k % nx[tri]
        cj = lo[tri, 1] + k // nx[tri]
        key = (patch[tri] * G + cj) * G + ci
        order = np.argsort(key, kind="stable")
        self.tri = tri[order]
        self.start = np.searchsorted(key[order], np.arange(num_patches * G * G + 1))

    def locate(self, patch: np.ndarray, st: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Containing triangle and its barycentric coordinates for each query."""
        G = self.G
        cell = np.clip(np.floor(st * G).astype(np.int64), 0, G - 1)
        key = (patch * G + cell[:, 1]) * G + cell[:, 0]
        f, w = kern.locate_in_cells(np.ascontiguousarray(st), key, self.start, self.tri, self.uv)
        if (f < 0).any():
            i = int(np.flatnonzero(f < 0)[0])
            raise EmbeddingError(f"patch {int(patch[i])}: no uv triangle covers {st[i].tolist()}")
        return f, w


def _ranks(count: np.ndarray) -> np.ndarray:
    """``0, 1, ..., count[i] - 1`` for every ``i``, concatenated."""
    total = int(count.sum())
    return np.arange(total) - np.repeat(np.cumsum(count) - count, count)


def _best_per_query(q: np.ndarray, score: np.ndarray, k: int) -> np.ndarray:
    """Index into the candidate arrays of the best-scoring candidate of each of ``k`` queries
    (``q`` sorted, every query with at least one candidate)."""
    order = np.lexsort((-score, q))
    first = np.searchsorted(q[order], np.arange(k))
    return order[first]


def _clean(w: np.ndarray) -> np.ndarray:
    """Barycentric coordinates clipped to ``[0, 1]`` and renormalized (round-off at edges)."""
    w = np.clip(w, 0.0, None)
    return w / w.sum(axis=1, keepdims=True)
