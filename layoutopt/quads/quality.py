"""Quality of quad meshes (paper, Section 7.5): Verdict's per-quad measures, a summary, and the
distance between a quad mesh and its surface.

Per quad, the scaled Jacobian, the smallest and largest interior angle and the aspect ratio come
from VTK's Verdict library through pyvista's cell-quality filter (:func:`quad_quality`), the
reference implementation users and papers quote; nothing here re-derives them. For a quad
``P0..P3`` with edges ``e_i = P_{i+1} - P_i`` Verdict defines

* scaled Jacobian: ``min_i n . (e_{i-1} x e_i) / (|e_{i-1}| |e_i|)`` with ``n`` the unit normal of
  ``(e_0 - e_2) x (e_1 - e_3)``: the smallest sine of a corner angle, negative at a reflex corner
  of a planar quad (1 for a rectangle);
* minimum / maximum angle: the corner angles in degrees; when any corner is reflex the maximum is
  ``360`` minus the largest unsigned angle (the reflex angle itself);
* aspect ratio: ``max_i |e_i| sum_i |e_i| / (2 |e_0 x e_1 + e_2 x e_3|)`` (1 for a square).

:func:`quality_summary` condenses them (min, mean and 1st percentile of the scaled Jacobian, the
inverted quads ``SJ <= 0``, the shares of quads with a corner over 135 and 150 degrees, irregular
vertices by valence) and adds the surface fidelity of :func:`surface_distance`: one-sided and
symmetric Hausdorff and RMS distances between the quad mesh and the triangle surface (libigl
point-to-mesh distances between dense samples of each and the other), relative to the surface's
bounding-box diagonal.

:func:`patch_corner_angles` measures an embedding rather than a quad mesh: the angle of every
patch at each of its corners, where a quad grid mapped into the patch has its corner quads. A
patch corner over 180 degrees (or near 0) cannot hold a convex corner quad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import EmbeddingError, MeshError
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.record import NODE
from layoutopt.surface.mesh import TriMesh

#: Verdict measures computed per quad, by pyvista's names.
MEASURES = ("scaled_jacobian", "min_angle", "max_angle", "aspect_ratio")

#: Maximum-angle thresholds (degrees) whose exceedance shares :func:`quality_summary` reports.
ANGLE_THRESHOLDS = (135.0, 150.0)

#: Default barycentric lattice order of the surface samples (:func:`surface_samples`).
SAMPLE_ORDER = 5

#: A quad whose area is below this fraction of the median quad area is *degenerate* (zero
#: area: coincident corners, a collapsed side); Verdict's measures of it are meaningless (an
#: aspect ratio of -1.8e27), so :func:`quality_summary` counts it and leaves it out.
DEGENERATE_AREA = 1e-12


@dataclass(frozen=True)
class QuadQuality:
    """Verdict's measures of every quad of a mesh.

    Attributes
    ----------
    scaled_jacobian : (m,) float64
        In ``[-1, 1]``; ``<= 0`` is an inverted (or degenerate) quad.
    min_angle, max_angle : (m,) float64
        Smallest and largest corner angle, degrees (the maximum is reflex, over 180, when a
        corner is).
    aspect_ratio : (m,) float64
        ``>= 1``, 1 for a square.
    """

    scaled_jacobian: np.ndarray
    min_angle: np.ndarray
    max_angle: np.ndarray
    aspect_ratio: np.ndarray

    def __len__(self) -> int:
        return len(self.scaled_jacobian)


def quad_quality(V: np.ndarray, Q: np.ndarray) -> QuadQuality:
    """Verdict's scaled Jacobian, minimum and maximum angle and aspect ratio of every quad.

    Parameters
    ----------
    V : (n, 3) array of float
        Vertices.
    Q : (m, 4) array of int
        Quads (any orientation; Verdict's sign convention is per quad, see the module docstring).

    Returns
    -------
    QuadQuality

    Raises
    ------
    MeshError
        ``Q`` is not an ``(m, 4)`` index array into ``V``.

    Examples
    --------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> q = quad_quality(V, np.array([[0, 1, 2, 3]]))
    >>> float(q.scaled_jacobian[0]), float(q.max_angle[0])
    (1.0, 90.0)
    """
    import pyvista as pv

    V, Q = _check_quads(V, Q)
    cells = np.hstack([np.full((len(Q), 1), 4, dtype=np.int64), Q]).ravel()
    poly = pv.PolyData(V, cells).cell_quality(list(MEASURES))
    return QuadQuality(*(np.asarray(poly.cell_data[m], dtype=np.float64) for m in MEASURES))


def surface_samples(V: np.ndarray, F: np.ndarray, order: int = SAMPLE_ORDER):
    """Points of a triangle mesh for distance queries: its vertices and, in every triangle, the
    barycentric lattice points of ``order`` strictly inside it (``(order-1)(order-2)/2`` each).

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int
    order : int
        Lattice order, ``>= 3`` (3: the centroid; 5: six points per triangle).

    Returns
    -------
    points : (n + k m, 3) float64
        Vertices first, then the triangles' points, triangle by triangle.
    weights : (k m,) float64
        Area each triangle point stands for (its triangle's area over ``k``), for integrals.
    """
    if order < 3:
        raise MeshError(f"sample lattice order must be >= 3, got {order}")
    i, j = np.meshgrid(np.arange(1, order), np.arange(1, order), indexing="ij")
    keep = (i + j) < order
    B = np.stack([i[keep], j[keep], order - i[keep] - j[keep]], axis=1) / order  # (k, 3)
    T = V[F]  # (m, 3, 3)
    inner = np.einsum("kc,mcd->mkd", B, T).reshape(-1, 3)
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    return np.concatenate([V, inner]), np.repeat(area / len(B), len(B))


def quad_triangles(V: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quad mesh as triangles: four per quad around the mean of its corners.

    The fan around the centre treats both diagonals alike (a non-planar quad has no preferred
    split); for a planar quad it covers exactly the quad.

    Returns
    -------
    Vt : (n + m, 3) float64
        ``V`` followed by the quad centres.
    Ft : (4 m, 3) int64
    """
    V, Q = _check_quads(V, Q)
    centre = len(V) + np.arange(len(Q))
    Ft = np.stack(
        [np.stack([Q[:, k], Q[:, (k + 1) % 4], centre], axis=1) for k in range(4)], axis=1
    ).reshape(-1, 3)
    return np.concatenate([V, V[Q].mean(axis=1)]), Ft


def surface_distance(
    Vq: np.ndarray, Q: np.ndarray, V: np.ndarray, F: np.ndarray, order: int = SAMPLE_ORDER
) -> dict:
    """Hausdorff and RMS distances between a quad mesh and a triangle surface, relative to the
    surface's bounding-box diagonal.

    Each mesh is sampled (:func:`surface_samples`; the quad mesh through :func:`quad_triangles`)
    and every sample's distance to the other mesh is libigl's exact point-to-triangle distance.
    The one-sided Hausdorff distance is the largest over all samples (vertices included), the
    RMS the area-weighted root mean square over the triangle samples; the symmetric Hausdorff is
    the larger one-sided one, the symmetric RMS the root of the area-weighted mean over both
    sample sets.

    Parameters
    ----------
    Vq : (nq, 3) array of float
    Q : (mq, 4) array of int
        The quad mesh.
    V : (n, 3) array of float
    F : (m, 3) array of int
        The surface, in the same coordinates.
    order : int
        Sampling density (:func:`surface_samples`).

    Returns
    -------
    dict
        ``hausdorff_q2s`` (quads to surface), ``hausdorff_s2q``, ``hausdorff``, ``rms_q2s``,
        ``rms_s2q``, ``rms``, all over the diagonal, and ``diagonal`` itself.
    """
    import igl

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    Vt, Ft = quad_triangles(Vq, Q)
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    out = {}
    sums = []
    for name, (A, FA), (B, FB) in (("q2s", (Vt, Ft), (V, F)), ("s2q", (V, F), (Vt, Ft))):
        P, w = surface_samples(A, FA, order)
        d2, _, _ = igl.point_mesh_squared_distance(P, B, FB)
        face_d2 = d2[len(A) :]
        out[f"hausdorff_{name}"] = float(np.sqrt(d2.max())) / diag
        out[f"rms_{name}"] = float(np.sqrt(np.dot(w, face_d2) / w.sum())) / diag
        sums.append((np.dot(w, face_d2), w.sum()))
    out["hausdorff"] = max(out["hausdorff_q2s"], out["hausdorff_s2q"])
    out["rms"] = float(np.sqrt(sum(s for s, _ in sums) / sum(a for _, a in sums))) / diag
    out["diagonal"] = diag
    return out


def quality_summary(
    V: np.ndarray,
    Q: np.ndarray,
    surface: tuple[np.ndarray, np.ndarray] | None = None,
    quality: QuadQuality | None = None,
    order: int = SAMPLE_ORDER,
) -> dict:
    """The numbers a quad mesh is judged by (paper, Section 7.5), flat and JSON-ready.

    Parameters
    ----------
    V : (n, 3) array of float
    Q : (m, 4) array of int
        A closed, manifold, consistently oriented quad mesh
        (:class:`~layoutopt.layout.quadmesh.QuadMesh` checks it).
    surface : (V (k, 3), F (l, 3)), optional
        The triangle surface it remeshes, in the same coordinates: adds the distances of
        :func:`surface_distance`.
    quality : QuadQuality, optional
        :func:`quad_quality` of the mesh when the caller has it.
    order : int
        Sampling density of the distances.

    Returns
    -------
    dict
        ``quads``, ``vertices``, ``degenerate`` (zero-area quads, :func:`degenerate_quads`: left
        out of every quality measure below); ``sj_min``, ``sj_mean``, ``sj_p1`` (1st percentile),
        ``inverted`` (quads with ``SJ <= 0``); ``min_angle_min``, ``max_angle_max``,
        ``max_angle_mean``, ``max_angle_over_135`` and ``max_angle_over_150`` (shares of the
        quads, in ``[0, 1]``); ``aspect_mean``, ``aspect_max``; ``irregular`` (vertices of valence
        other than 4) and ``irregular_valence`` (``{valence: count}``); with ``surface`` the
        distances (``hausdorff*``, ``rms*``, relative to its bounding-box diagonal).

    Raises
    ------
    MeshError
        ``Q`` is not a closed, manifold, oriented quad mesh over ``V``.

    Examples
    --------
    >>> s = quality_summary(quads.V, quads.Q, surface=(mesh.V, mesh.F))
    >>> s["sj_min"], s["inverted"], s["hausdorff"]
    """
    qm = QuadMesh(V, Q, name="quad mesh")
    q = quad_quality(qm.V, qm.Q) if quality is None else quality
    if len(q) != qm.num_quads:
        raise MeshError(f"quality has {len(q)} values for {qm.num_quads} quads")
    ok = ~degenerate_quads(qm.V, qm.Q)
    if not ok.any():
        raise MeshError(f"all {qm.num_quads} quads are degenerate (zero area)")
    sj, amin, amax, aspect = (
        x[ok] for x in (q.scaled_jacobian, q.min_angle, q.max_angle, q.aspect_ratio)
    )
    out = {
        "quads": qm.num_quads,
        "vertices": qm.num_vertices,
        "degenerate": int((~ok).sum()),
        "sj_min": float(sj.min()),
        "sj_mean": float(sj.mean()),
        "sj_p1": float(np.percentile(sj, 1)),
        "inverted": int((sj <= 0).sum()),
        "min_angle_min": float(amin.min()),
        "max_angle_max": float(amax.max()),
        "max_angle_mean": float(amax.mean()),
        **{f"max_angle_over_{t:g}": float((amax > t).mean()) for t in ANGLE_THRESHOLDS},
        "aspect_mean": float(aspect.mean()),
        "aspect_max": float(aspect.max()),
        "irregular": len(qm.irregular),
        "irregular_valence": qm.valence_histogram(),
    }
    if surface is not None:
        out.update(surface_distance(qm.V, qm.Q, *surface, order=order))
    return out


def degenerate_quads(V: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(m,) bool: the quads of (nearly) zero area, below :data:`DEGENERATE_AREA` times the
    median quad area (the area of a quad is half the norm of its diagonals' cross product)."""
    P = np.asarray(V, dtype=np.float64)[np.asarray(Q)]
    area = 0.5 * np.linalg.norm(np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1]), axis=1)
    return area <= DEGENERATE_AREA * np.median(area)


def evaluate_quads(quads, mesh: TriMesh | None = None, order: int = SAMPLE_ORDER) -> dict:
    """:func:`quality_summary` of a quad mesh object, with its distances to ``mesh``.

    Parameters
    ----------
    quads : QuadExtraction or QuadMesh
        What :func:`~layoutopt.quads.extract.extract_quads` returns (or any object with ``V (n,
        3)`` and ``Q (m, 4)``), in ``mesh``'s coordinates, where extraction puts it.
    mesh : TriMesh, optional
        The surface it remeshes: adds the distances of :func:`surface_distance`.
    order : int
        Sampling density of the distances.

    Examples
    --------
    >>> evaluate_quads(extract_quads(emb, sizes), emb.mesh)["sj_min"]
    """
    surface = None if mesh is None else (mesh.V, mesh.F)
    return quality_summary(quads.V, quads.Q, surface=surface, order=order)


def patch_corner_angles(emb: Embedding, overlay=None) -> np.ndarray:
    """The angle (degrees) of every patch at each of its corners.

    The angle of patch ``p`` at a corner is the sum of the angles of the overlay triangles of
    ``p`` meeting there. A corner lies inside a surface face or on a boundary edge, so the
    angles of all patches around it sum to 360 or 180 (a T-junction's bar patch included).

    Parameters
    ----------
    emb : Embedding
        A valid embedding.
    overlay : Overlay, optional
        ``build_overlay(emb)`` when the caller has it.

    Returns
    -------
    (P, K) float64
        Row ``p``: the patch's angle at the corner where each of its sides starts, in
        ``Layout.patch_corners[p]`` order (``K`` the most sides of a patch; NaN pads shorter
        patches; a T-junction is no corner of the patch on whose side it lies).

    Raises
    ------
    EmbeddingError
        The embedding is invalid.

    Examples
    --------
    >>> A = patch_corner_angles(emb)
    >>> int((A > 180).sum())  # reflex patch corners: no convex corner quad fits there
    """
    ov = build_overlay(emb) if overlay is None else overlay
    if not ov.is_valid:
        raise EmbeddingError(f"invalid embedding: {ov.reason}")
    lay = emb.layout
    P = ov.V[ov.F]
    a = np.roll(P, -1, axis=1) - P
    b = np.roll(P, 1, axis=1) - P
    cos = np.einsum("fkd,fkd->fk", a, b) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    f, k = np.nonzero(ov.corner_mask[ov.F])
    v = ov.F[f, k]
    if not (ov.vkind[v] == NODE).all():
        raise EmbeddingError("an overlay corner vertex is not a layout node")
    N = lay.num_nodes
    key = ov.patch_of_face[f] * N + ov.vref[v]
    total = {int(x): s for x, s in zip(*_sum_by(key, ang[f, k]))}
    K = max(len(c) for c in lay.patch_corners)
    out = np.full((lay.num_patches, K), np.nan)
    for p, corners in enumerate(lay.patch_corners):
        for i, node in enumerate(corners.tolist()):
            out[p, i] = total[p * N + node]
    return out


def _sum_by(key: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, inv = np.unique(key, return_inverse=True)
    return u, np.bincount(inv, weights=values)


def _check_quads(V: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    V = np.ascontiguousarray(V, dtype=np.float64)
    Q = np.asarray(Q)
    if V.ndim != 2 or V.shape[1] != 3:
        raise MeshError(f"vertex array has shape {V.shape}, expected (n, 3)")
    if Q.ndim != 2 or Q.shape[1] != 4 or len(Q) == 0:
        raise MeshError(f"quad array has shape {Q.shape}, expected (m, 4) with m > 0")
    if Q.dtype.kind not in "iu" or Q.min() < 0 or Q.max() >= len(V):
        raise MeshError(f"quad indices must be integers in 0..{len(V) - 1}")
    return V, np.ascontiguousarray(Q, dtype=np.int64)
