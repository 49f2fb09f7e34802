"""Patch corner angles of an overlay and a regularizer that keeps them away from degenerate values.

A quad mesh extracted from a layout (paper Section 7.5) maps every patch corner onto a corner of
its integer grid, so a patch whose corner angle on the surface is 180 degrees or more cannot
hold a convex corner quad, and one near 0 degrees holds a sliver. The distortion energy sees a
bad corner only through the few overlay faces around it, whose area is small, so it can trade a
degenerate corner for a little energy elsewhere (it does, next to patches that bridge a feature:
``docs/measurements.md``). This term makes
that trade visible: per (corner, patch) pair the relative deviation of the patch's angle at the
corner from an even split of the angle around it,

    ``E_corner = sum_(c, p) a_p / k_p * max(0, |theta_cp - theta*_c| / theta*_c - tol)^2``,

with ``theta*_c = (Theta_c - pi t_c) / n_c`` over the ``n_c`` patches that have a corner at
``c``, ``a_p`` the 3D area of patch ``p`` and ``k_p`` its corner count, so each corner stands for
its share of the patch and the term integrates over the surface like the distortion energy (the
areas are differentiated too, so the gradient is exact). Deviations up to the relative tolerance
``tol`` cost nothing: the term leaves well-shaped corners to the distortion energy and only
pushes back where a corner degenerates (a pull towards the even split everywhere holds corners
away from where the surface wants them while they travel).

The angle to split (paper, Appendix B) combines two cases. ``Theta_c``, the angle around the
corner, is ``2 pi`` inside the surface and ``pi`` on its boundary (layout nodes lie inside mesh
faces or on boundary edges, where the surface is flat; it is measured over every patch at ``c``
and snapped to that multiple of ``pi``). ``t_c`` is 1 at a T-junction and 0 elsewhere: a
T-junction is no corner of the patch on whose side it lies (its bar patch gets a straight angle
there and no pair), so the two patches at the T-base split the other half turn, ``pi / 2`` each.
A boundary corner of valence 3 splits ``pi`` between its two patches, ``pi / 2`` each too, and
a valence-2 boundary corner keeps its whole half turn. The two never meet: a T-junction lies
inside the layout (:class:`~layoutopt.layout.layout.Layout` refuses one on its boundary, whose
valence-3 nodes are corners of both their patches).
"""

from __future__ import annotations

import numpy as np
import torch

from layoutopt.energy import _corner_kernels as corner_kernels
from layoutopt.energy.precomputed import precomputed_term


def corner_angle_pairs(
    Fo: np.ndarray,
    patch_of_face: np.ndarray,
    corner_mask: np.ndarray,
    tjunction_patch: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (corner, patch) pairs of an overlay and the face corners that make up their angles.

    A T-junction vertex makes no pair with the patch of ``tjunction_patch`` (``-1``: none).

    Returns
    -------
    face, local : (m,) int64 arrays
        Overlay face and local corner (0..2) of every face corner at a layout corner.
    pair : (m,) int64 array
        Index of the (corner, patch) pair each of them belongs to.
    vertex, patch : (K,) int64 arrays
        Overlay vertex and patch of each pair.
    """
    Fo = np.asarray(Fo, dtype=np.int64)
    label = np.asarray(patch_of_face, dtype=np.int64)
    face, local = np.nonzero(np.asarray(corner_mask, dtype=bool)[Fo])
    if tjunction_patch is not None:
        keep = np.asarray(tjunction_patch, dtype=np.int64)[Fo[face, local]] != label[face]
        face, local = face[keep], local[keep]
    P = int(label.max()) + 1
    key = Fo[face, local] * P + label[face]
    ukey, pair = np.unique(key, return_inverse=True)
    return face, local, pair.ravel(), ukey // P, ukey % P


def corner_angles(
    X: torch.Tensor,
    Fo: np.ndarray,
    patch_of_face: np.ndarray,
    corner_mask: np.ndarray,
    tjunction_patch: np.ndarray | None = None,
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Angle of every patch at each of its corners, differentiable in ``X``.

    Parameters
    ----------
    X : (nv, 3) float64 tensor
        Overlay vertex positions.
    Fo : (nf, 3) int array
    patch_of_face : (nf,) int array
    corner_mask : (nv,) bool array
        Layout corners.
    tjunction_patch : (nv,) int array or None
        The patch each T-junction vertex is a side sample of (no corner angle), ``-1`` elsewhere.

    Returns
    -------
    theta : (K,) float64 tensor
        Sum of the angles of the patch's faces at the corner (radians).
    vertex, patch : (K,) int64 arrays
    """
    face, local, pair, vertex, patch = corner_angle_pairs(
        Fo, patch_of_face, corner_mask, tjunction_patch
    )
    F = torch.as_tensor(np.asarray(Fo, dtype=np.int64)[face])
    k = torch.as_tensor(local)
    rows = torch.arange(len(face))
    at = X[F[rows, k]]
    u = X[F[rows, (k + 1) % 3]] - at
    w = X[F[rows, (k + 2) % 3]] - at
    # atan2 of |u x w| and u . w: accurate at every angle (acos is not near 0 and pi).
    angle = torch.atan2(torch.linalg.cross(u, w).norm(dim=1), (u * w).sum(1))
    theta = torch.zeros(len(vertex), dtype=X.dtype).index_add(0, torch.as_tensor(pair), angle)
    return theta, vertex, patch


def corner_energy(
    X: torch.Tensor,
    Fo: np.ndarray,
    patch_of_face: np.ndarray,
    corner_mask: np.ndarray,
    num_patches: int,
    tolerance: float = 0.0,
    tjunction_patch: np.ndarray | None = None,
) -> tuple[torch.Tensor, dict]:
    """The corner regularizer of the module docstring and a report (arguments: those of
    :func:`corner_angles`; only relative deviations beyond ``tolerance`` count).

    The value and its exact gradient w.r.t. ``X`` come from one numba pass
    (:mod:`layoutopt.energy._corner_kernels`) rather than an autograd graph: the same formulas as
    :func:`corner_angles` and the module docstring, with the areas differentiated too.

    Returns
    -------
    energy : float64 scalar tensor
    stats : dict
        ``corner_angles`` (K,) in degrees, ``corner_vertex``, ``corner_patch`` (K,),
        ``min_corner_angle`` and ``max_corner_angle`` (degrees).
    """
    X = torch.as_tensor(X)
    Fo = np.ascontiguousarray(Fo, dtype=np.int64)
    label = np.ascontiguousarray(patch_of_face, dtype=np.int64).ravel()
    mask = np.ascontiguousarray(corner_mask, dtype=np.bool_).ravel()
    if tjunction_patch is None:
        tj = np.full(len(mask), -1, np.int64)
    else:
        tj = np.ascontiguousarray(tjunction_patch, dtype=np.int64).ravel()
    P = max(int(num_patches), int(label.max()) + 1)
    face, local, pair, vertex, patch = corner_kernels.pairs(Fo, label, mask, tj, P)
    Xn = np.ascontiguousarray(X.detach().numpy())
    value, theta, grad = corner_kernels.energy(
        Xn, Fo, label, face, local, pair, vertex, patch, tj, P, float(tolerance)
    )
    energy = precomputed_term(X, value, grad)
    deg = np.degrees(theta)
    stats = {
        "corner_angles": deg,
        "corner_vertex": vertex,
        "corner_patch": patch,
        "min_corner_angle": float(deg.min()),
        "max_corner_angle": float(deg.max()),
    }
    return energy, stats
