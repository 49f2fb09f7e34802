"""Data carried from one surface to the other through a :class:`~layoutopt.correspond.map.MapPair`
(paper, Section 7.6: co-segmentation transfer).

A field on the source surface reaches the destination by *pulling back*: every destination
vertex (or face centroid) has an image on the source (the inverse map), and the field is read
there. Scalars are interpolated barycentrically (per-vertex fields) or read from the face hit
(per-face fields); labels, which have no average, take the value of the nearest source vertex
(the largest barycentric coordinate) or of the face hit.

The co-segmentation of the paper clusters the source's face normals (k-means) and carries the
labels over, so that both surfaces get the same parts in the same colours.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.cluster.vq import kmeans2

from layoutopt.correspond.map import MapPair, SurfaceMap
from layoutopt.errors import LayoutoptError
from layoutopt.io import write_ply
from layoutopt.render import patch_colors
from layoutopt.surface.mesh import TriMesh

#: Directions of a transfer: A's field onto B, or B's onto A.
DIRECTIONS = ("ab", "ba")


def transfer_field(
    maps: MapPair,
    field: np.ndarray,
    direction: str = "ab",
    labels: bool | None = None,
    on: str | None = None,
) -> np.ndarray:
    """A per-vertex or per-face field of one surface, carried to the other.

    Parameters
    ----------
    maps : MapPair
    field : (n,) or (n, d) array
        On the source surface's vertices or faces.
    direction : {"ab", "ba"}
        ``"ab"``: the field lives on A and goes to B.
    labels : bool, optional
        Treat the field as labels (nearest) rather than scalars (interpolated); default: labels
        for integer and boolean arrays.
    on : {"vertices", "faces"}, optional
        Where the field lives; default from its length (needed only when the source has as many
        vertices as faces).

    Returns
    -------
    (m,) or (m, d) array
        On the destination's vertices (for a per-vertex field) or faces (per-face), the
        field's dtype for labels, float64 for scalars (complex128 for complex ones: both parts
        are interpolated).

    Raises
    ------
    LayoutoptError
        Unknown direction, a field that is not numbers (strings, objects) or has no first axis
        (0-d), or whose length is neither the source's vertex nor face count.

    Examples
    --------
    >>> maps = load_map_pair("out/maps.npz")
    >>> curvature_on_b = transfer_field(maps, curvature_on_a)
    >>> parts_on_b = transfer_field(maps, parts_on_a)  # integer labels: nearest
    """
    if direction not in DIRECTIONS:
        raise LayoutoptError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    field = _checked_field(field)
    F_src = maps.F_a if direction == "ab" else maps.F_b
    nv, nf = int(F_src.max()) + 1, len(F_src)
    on = on or _where(len(field), nv, nf)
    if on not in ("vertices", "faces"):
        raise LayoutoptError(f"'on' must be 'vertices' or 'faces', got {on!r}")
    expected = nv if on == "vertices" else nf
    if len(field) != expected:
        raise LayoutoptError(
            f"the field has {len(field)} entries, the source surface {expected} {on}"
        )
    if labels is None:
        labels = field.dtype.kind in "biu"
    back = "ba" if direction == "ab" else "ab"
    pulled: SurfaceMap = getattr(maps, f"{'vertices' if on == 'vertices' else 'centroids'}_{back}")
    face, bary = pulled.points.face, pulled.points.bary
    if on == "faces":
        return field[face]
    if labels:
        return field[F_src[face, np.argmax(bary, axis=1)]]
    # Complex fields keep both parts (complex128); real ones become float64.
    values = field[F_src[face]].astype(np.result_type(field.dtype, np.float64))
    return np.einsum("ki,ki...->k...", bary, values)


def _checked_field(field) -> np.ndarray:
    """``field`` as an array of numbers with a first axis, or one line saying why not."""
    field = np.asarray(field)
    if field.dtype.kind not in "biufc":
        raise LayoutoptError(
            f"the field holds {field.dtype} values; a field holds numbers (integers, floats, "
            "complex) or booleans"
        )
    if field.ndim == 0:
        raise LayoutoptError(
            "the field is a single value (a 0-d array), not one value per vertex or face"
        )
    return field


def normal_clusters(mesh: TriMesh, k: int = 8, seed: int = 0) -> np.ndarray:
    """(nf,) int64 labels in ``[0, k)``: k-means of the unit face normals.

    Raises
    ------
    LayoutoptError
        ``k`` below 1 or above the face count.
    """
    if not 1 <= k <= mesh.num_faces:
        raise LayoutoptError(f"k must be in [1, {mesh.num_faces}], got {k}")
    _, labels = kmeans2(mesh.face_normals, k, minit="++", seed=seed)
    return labels.astype(np.int64)


def co_segmentation(
    maps: MapPair, mesh_a: TriMesh, k: int = 8, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The co-segmentation of the paper: A's face normals clustered, the labels carried to B.

    Returns
    -------
    labels_a : (nf_a,) int64
    labels_b : (nf_b,) int64

    Examples
    --------
    >>> la, lb = co_segmentation(map_pair(pair.a, pair.b), man, k=8)
    """
    labels_a = normal_clusters(mesh_a.user, k, seed)  # the map is indexed like the user's mesh
    return labels_a, transfer_field(maps, labels_a, "ab", labels=True, on="faces")


def write_labeled_ply(path: str | Path, mesh: TriMesh, labels: np.ndarray) -> None:
    """``mesh`` as PLY with a colour per face (:func:`~layoutopt.render.patch_colors` of the
    labels, so one label has one colour on both surfaces when both use the same label set): the
    mesh the user gave (``mesh.user``), whose faces the labels of a map follow, in the mesh
    file's coordinates like every mesh file the tool writes."""
    rgb = np.round(255 * label_colors(labels)).astype(np.uint8)
    user = mesh.user
    write_ply(path, user.transform.invert(user.V), user.F, face_colors=rgb)


def label_colors(labels: np.ndarray) -> np.ndarray:
    """(k, 3) float RGB of integer labels, fixed per label value (not per set of labels):
    matplotlib's ``tab10`` for up to 10 labels (well separated), else
    :func:`~layoutopt.render.patch_colors`."""
    from matplotlib import colormaps

    labels = np.asarray(labels, dtype=np.int64)
    top = int(labels.max()) + 1 if len(labels) else 0
    if top <= 10:
        table = np.asarray(colormaps["tab10"].colors)[:, :3]
    else:
        table = patch_colors(np.arange(top))
    return table[labels]


def _where(n: int, nv: int, nf: int) -> str:
    if n == nv and n != nf:
        return "vertices"
    if n == nf and n != nv:
        return "faces"
    if n == nv:
        raise LayoutoptError(
            f"the field has {n} entries, both the vertex and the face count: say which"
        )
    raise LayoutoptError(
        f"the field has {n} entries; the source surface has {nv} vertices and {nf} faces"
    )
