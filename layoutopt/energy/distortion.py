"""Per-patch parametrization distortion of an overlay with an exact gradient (paper, Section 5.1).

For each patch, the harmonic map onto its rectangle, or the convex polygon of a patch with 3 or
more than 4 corners (:meth:`PatchSystem.harmonic_map`, see :mod:`layoutopt.energy.patch_system` for
the input contract, the side split, the domains and the treatment of side and degenerate faces) gives per-face Jacobians ``J`` from the 3D triangle (in an orthonormal frame
of its plane) to its uv triangle. Their signed singular values ``s_max = |z| + |w|`` and
``s_min = |z| - |w|`` come from the conformal / anticonformal split ``J = z + w conj`` (closed form,
no cancellation near conformal maps), and

    ``E = sum_f |f| (w_iso (1 / s_min^2 + s_max^2) + w_area (1 - s_min s_max)^2)``.

Flipped faces (``det J <= 0``, i.e. ``s_min <= 0``) stay in the energy with their signed ``s_min``:
``1 / s_min^2`` grows without bound as a face approaches the flip and ``(1 - det J)^2 > 1`` past it,
so flips are expensive but the energy stays finite (the harmonic map of an overlay with obtuse
slivers can flip a face even for a valid embedding, so an infinite barrier would stall the
optimizer). They are counted in the stats. ``s_max`` is not differentiable at conformal faces
(``|w| = 0``); there the gradient uses the subgradient with zero derivative of ``|w|``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.autograd.function import once_differentiable

from layoutopt.energy._face_kernels import distortion_backward, distortion_forward
from layoutopt.energy.geometry import face_geometry
from layoutopt.energy.patch_system import PatchSystem


def patch_distortion(
    system: PatchSystem,
    X: torch.Tensor,
    w_iso: float = 0.5,
    w_area: float = 0.5,
    min_side: float = 0.02,
    fixed: tuple[torch.Tensor, float] | None = None,
    side_knots: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[torch.Tensor, dict]:
    """Distortion energy of Section 5.1 (Eq. 2, summed over patches) of the overlay positions ``X``
    on ``system``'s connectivity, and a report.

    Parameters
    ----------
    system : PatchSystem
        The overlay's patch combinatorics.
    X : (nv, 3) float64 tensor
        Overlay vertex positions (differentiable).
    w_iso, w_area : float
        Weights of ``1 / s_min^2 + s_max^2`` and ``(1 - s_min s_max)^2``.
    min_side : float
        Lower clamp of the rectangle dimensions (unit-area surface units).
    fixed : ((P, 2) tensor, float), optional
        Given rectangles and the blend towards them
        (:meth:`~layoutopt.energy.patch_system.PatchSystem.harmonic_map`).
    side_knots : dict, optional
        Sides parametrized piecewise, T-junctions at their grid places
        (:meth:`~layoutopt.energy.patch_system.PatchSystem.harmonic_map`).

    Returns
    -------
    energy : float64 scalar tensor
    stats : dict
        ``energy_per_patch (P,)``, ``W (P,)``, ``H (P,)``, ``clamped_patches`` (patches with
        a clamped dimension, ids), ``equilateral_patches`` (triangle patches mapped onto the
        equilateral triangle, ids), ``flipped_faces`` (count), ``flipped (k,)`` face ids,
        ``degenerate_faces`` (count), ``degenerate (k,)`` face ids, ``side_faces`` (count),
        ``side (k,)`` face ids and ``side_face_area`` (their total 3D area) of the faces left
        out of the sum, ``min_det`` (smallest ``det J`` of the other faces),
        ``worst_face`` and ``worst_face_energy`` (the largest term of the sum, where slivers
        show up first), ``uv (nc, 2)``,
        ``copy_vertex (nc,)``, ``copy_patch (nc,)``, ``face_copies (nf, 3)``; arrays are
        numpy, detached.
    """
    X = system.check_positions(X)
    geo = face_geometry(X, system.Fo)
    hm = system.harmonic_map(X, min_side, geo, fixed=fixed, side_knots=side_knots)
    face_energy, s_max, s_min = face_distortion(
        X, system.Fo, hm.uv, system.face_copies, geo.double_area, system.energy_faces, w_iso, w_area
    )
    det = s_max * s_min
    per_patch = torch.zeros(system.num_patches, dtype=X.dtype).index_add(
        0, torch.from_numpy(system.face_patch[system.energy_faces]), face_energy
    )
    flipped = system.energy_faces[det <= 0]
    worst = int(torch.argmax(face_energy.detach()))
    stats = {
        "energy_per_patch": per_patch.detach().numpy(),
        "W": hm.W.detach().numpy(),
        "H": hm.H.detach().numpy(),
        "clamped_patches": np.flatnonzero(hm.clamped),
        "equilateral_patches": np.flatnonzero(hm.equilateral),
        "flipped_faces": len(flipped),
        "flipped": flipped,
        "degenerate_faces": int(geo.degenerate.sum()),
        "degenerate": np.flatnonzero(geo.degenerate),
        "side_faces": len(system.side_faces),
        "side": system.side_faces,
        "side_face_area": 0.5 * float(geo.double_area.detach()[system.side_faces].sum()),
        "min_det": float(det.min()),
        "worst_face": int(system.energy_faces[worst]),
        "worst_face_energy": float(face_energy.detach()[worst]),
        "uv": hm.uv.detach().numpy(),
        "copy_vertex": system.copy_vertex,
        "copy_patch": system.copy_patch,
        "face_copies": system.face_copies,
    }
    return face_energy.sum(), stats


def face_distortion(
    X: torch.Tensor,
    F: np.ndarray,
    uv: torch.Tensor,
    face_uv: np.ndarray,
    double_area: torch.Tensor,
    faces: np.ndarray,
    w_iso: float,
    w_area: float,
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Per-face distortion term of Eq. 2 and the signed singular values of the face maps.

    Parameters
    ----------
    X : (nv, 3) float64 tensor
        Vertex positions.
    F : (nf, 3) int array
        Faces (vertex indices).
    uv : (nc, 2) float64 tensor
        Parameter values.
    face_uv : (nf, 3) int array
        Row of ``uv`` of each face corner.
    double_area : (nf,) float64 tensor
        Twice the face areas as :func:`~layoutopt.energy.geometry.face_geometry` computes them
        (floored for degenerate faces); the Jacobian uses it, so that a degenerate face stays
        finite.
    faces : (m,) int array
        The faces to evaluate.
    w_iso, w_area : float
        Term weights.

    Returns
    -------
    energy : (m,) float64 tensor
        ``|f| (w_iso (1 / s_min^2 + s_max^2) + w_area (1 - s_min s_max)^2)`` with ``|f|`` half
        of ``double_area``; differentiable in ``X``, ``uv`` and ``double_area``.
    s_max, s_min : (m,) float64 arrays
        ``s_max = |z| + |w| >= 0`` and ``s_min = |z| - |w|``, negative for orientation-reversing
        maps, where ``J = z + w conj`` in complex notation (``det J = s_max s_min``). ``J`` is
        taken in the frame whose x axis is the face's longest edge, which never has zero length.
    """
    arrays = (
        np.ascontiguousarray(X.detach().numpy()),
        np.ascontiguousarray(F, dtype=np.int64),
        np.ascontiguousarray(uv.detach().numpy()),
        np.ascontiguousarray(face_uv, dtype=np.int64),
        np.ascontiguousarray(double_area.detach().numpy()),
        np.ascontiguousarray(faces, dtype=np.int64),
    )
    energy, s_max, s_min = distortion_forward(*arrays, w_iso, w_area)
    e = _FaceDistortion.apply(X, uv, double_area, arrays, energy, (w_iso, w_area))
    return e, s_max, s_min


class _FaceDistortion(torch.autograd.Function):
    """``(X, uv, A2) -> energy`` with the kernel's values (computed by :func:`face_distortion`)."""

    @staticmethod
    def forward(ctx, X, uv, A2, arrays, energy, weights):
        ctx.arrays, ctx.weights = arrays, weights
        return torch.from_numpy(energy)

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        gX, guv, gA = distortion_backward(
            *ctx.arrays, *ctx.weights, np.ascontiguousarray(g.numpy())
        )
        return torch.from_numpy(gX), torch.from_numpy(guv), torch.from_numpy(gA), None, None, None


def distortion_energy(
    X: torch.Tensor,
    Fo: np.ndarray,
    patch_of_face: np.ndarray,
    corner_mask: np.ndarray,
    w_iso: float = 0.5,
    w_area: float = 0.5,
    min_side: float = 0.02,
    num_patches: int | None = None,
    tjunction_patch: np.ndarray | None = None,
) -> tuple[torch.Tensor, dict]:
    """Distortion energy of an overlay (builds a :class:`PatchSystem`; see the module docstring).

    For repeated evaluation on the same connectivity build the :class:`PatchSystem` once and call
    :func:`patch_distortion`.

    Parameters
    ----------
    X : (nv, 3) float64 tensor
        Overlay vertex positions (differentiable).
    Fo : (nf, 3) int array
        Overlay faces, consistently oriented.
    patch_of_face : (nf,) int array
        Patch label per face in ``[0, P)``.
    corner_mask : (nv,) bool array
        Layout corners.
    w_iso, w_area : float
        Term weights (paper, Section 7: 0.5 each).
    min_side : float
        Lower clamp of the rectangle dimensions.
    num_patches : int or None
        Number of layout patches; pass it so that a patch left without faces is reported (by
        default ``patch_of_face.max() + 1``, which cannot see a missing last patch).
    tjunction_patch : (nv,) int array or None
        The patch each T-junction vertex is a side sample of, ``-1`` elsewhere.

    Returns
    -------
    energy : float64 scalar tensor
    stats : dict
        See :func:`patch_distortion`.
    """
    X = torch.as_tensor(X)
    system = PatchSystem(Fo, patch_of_face, corner_mask, len(X), num_patches, tjunction_patch)
    return patch_distortion(system, X, w_iso, w_area, min_side)
