"""Direction field alignment of the embedded layout arcs (paper, Section 5.2, eqs. (3)-(4)).

Each overlay edge that comes from a layout arc lies inside one target face ``f``. Its direction,
expressed in ``f``'s frame (angle 0 along local edge 0, see :attr:`TriMesh.face_frames`) as a unit
complex number and raised to the 4th power, is ``z``; the field's 4th power there is ``z*(f)``
(:mod:`layoutopt.surface.directions`, after Knoeppel et al. 2013). The energy is the length-weighted mean

    ``E_align = sum_e |e| |z_e - z*(f_e)|^2 / sum_e |e|``.

The paper writes ``(z - z*)^2``, a complex number; we use the squared modulus, which is what makes
the term a real, non-negative penalty: ``0`` when the edge follows any of the four field
directions and ``4`` (for unit ``z*``) when it is at 45 degrees to them, since then
``z = -z*``. The normalization by the total arc length ``sum_e |e|`` is the paper's
``1 / |E_O(A)|``; it makes the term a mean over the arcs, independent of their length.

The value and its exact gradient w.r.t. the positions come from one numba pass
(:mod:`layoutopt.energy._alignment_kernels`) instead of an autograd graph.
"""

from __future__ import annotations

import numpy as np
import torch

from layoutopt.energy import _alignment_kernels as alignment_kernels
from layoutopt.energy.precomputed import precomputed_term

# Arc edges of (numerically) zero length have no direction: their squared in-plane length is
# clamped so that they contribute ``|e| ~ 0`` times a finite value, and a zero gradient, instead
# of NaN.
_MIN_SQ_LENGTH = 1e-300


def _as_tensor(a, dtype: torch.dtype) -> torch.Tensor:
    return (
        a.to(dtype) if isinstance(a, torch.Tensor) else torch.as_tensor(np.asarray(a), dtype=dtype)
    )


def alignment_energy(
    X: torch.Tensor,
    arc_edges: np.ndarray | torch.Tensor,
    edge_face: np.ndarray | torch.Tensor,
    frames: np.ndarray | torch.Tensor,
    z_star: np.ndarray | torch.Tensor,
) -> torch.Tensor:
    """Length-weighted mean 4-RoSy misalignment of the overlay's arc edges.

    Parameters
    ----------
    X : (nv, 3) torch.float64
        Overlay vertex positions; the energy is differentiable with respect to them.
    arc_edges : (na, 2) int64
        Overlay vertex ids of each arc edge (either direction: the 4th power ignores the sign).
    edge_face : (na,) int64
        Target face containing each arc edge.
    frames : (m, 3, 3) float64, numpy or torch
        Target face frames (rows ``x``, ``y``, ``n``), :attr:`TriMesh.face_frames`.
    z_star : (m,) complex, numpy or torch
        Field 4th powers in face frames, e.g. :attr:`layoutopt.surface.directions.Rosy4Field.z`.

    Returns
    -------
    torch.Tensor
        Scalar (float64). Zero when there are no arc edges.

    Raises
    ------
    ValueError
        Inconsistent shapes.
    """
    arc_edges = _as_tensor(arc_edges, torch.int64)
    edge_face = _as_tensor(edge_face, torch.int64)
    frames = _as_tensor(frames, X.dtype)
    zs = z_star if isinstance(z_star, torch.Tensor) else torch.as_tensor(np.asarray(z_star))
    zs = zs.to(torch.complex128)
    if X.ndim != 2 or X.shape[1] != 3:
        raise ValueError(f"alignment_energy: X has shape {tuple(X.shape)}, expected (nv, 3)")
    if arc_edges.ndim != 2 or arc_edges.shape[1] != 2 or edge_face.shape != arc_edges.shape[:1]:
        raise ValueError(
            f"alignment_energy: arc_edges {tuple(arc_edges.shape)} and edge_face "
            f"{tuple(edge_face.shape)} must be (na, 2) and (na,)"
        )
    if frames.ndim != 3 or frames.shape[1:] != (3, 3) or zs.shape != frames.shape[:1]:
        raise ValueError(
            f"alignment_energy: frames {tuple(frames.shape)} and z_star {tuple(zs.shape)} "
            "must be (m, 3, 3) and (m,)"
        )
    if len(arc_edges) == 0:
        return X.new_zeros(())
    Xn = np.ascontiguousarray(X.detach().numpy())
    zn = zs.numpy()
    value, grad = alignment_kernels.alignment(
        Xn,
        np.ascontiguousarray(arc_edges.numpy()),
        np.ascontiguousarray(edge_face.numpy()),
        np.ascontiguousarray(frames.detach().numpy()),
        np.ascontiguousarray(zn.real),
        np.ascontiguousarray(zn.imag),
        _MIN_SQ_LENGTH,
    )
    return precomputed_term(X, value, grad)
