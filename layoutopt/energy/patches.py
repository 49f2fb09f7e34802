"""The per-patch submeshes of an overlay and their harmonic maps onto convex polygons (paper,
Section 5.1 for quads, Appendix B for the other patches).

:class:`PatchSystem` is the combinatorics shared by every patch-wise computation: the distortion
energy (:mod:`layoutopt.energy.distortion`), the Hencky ablation (:mod:`layoutopt.energy.hencky`)
and quad extraction, which evaluates the same harmonic map on an integer grid.

Input contract (the overlay, given as plain arrays so that this module does not depend on how it is
built):

* ``X (nv, 3)`` float64 torch tensor: overlay vertex positions; the caller builds ``X`` as a
  differentiable function of the embedding's variables, and the energy is differentiable in ``X``.
* ``Fo (nf, 3)`` int64: overlay faces, consistently oriented (counter-clockwise seen from outside,
  the mesh convention of :mod:`layoutopt.surface.mesh`).
* ``patch_of_face (nf,)`` int64 in ``[0, P)``: patch label of each face; every label must occur.
* ``corner_mask (nv,)`` bool: overlay vertices that are layout corners (valence >= 3 nodes).
* ``tjunction_patch (nv,)`` int64, optional: for a T-junction (``docs/contracts.md``) the patch
  on whose side it lies, which does not turn there; ``-1`` elsewhere. A vertex copy is a *corner
  of its patch* when its vertex is in ``corner_mask`` and the patch is not its
  ``tjunction_patch`` (paper, Appendix B: a corner of the two patches at the T-base, a sample of
  the one over the T-bar).

Patches are separated by the edges whose two faces carry different labels (and by the overlay's own
boundary edges). An overlay vertex gets one *copy* per patch it touches, so the overlay falls apart
into one submesh per patch. Copies are numbered patch by patch, and inside a patch by overlay
vertex index; :attr:`PatchSystem.copy_vertex` and :attr:`PatchSystem.copy_patch` map them back.

Every patch must be a disk (one connected piece, one boundary loop, Euler characteristic 1) whose
boundary loop, oriented with the patch on the left, passes through at least 3 of its corners (a
two-corner patch has no convex polygon to map onto). Anything else raises
:class:`~layoutopt.errors.EmbeddingError` naming the patch: an invalid patch means an invalid
embedding, which the optimizer must reject (backtrack) rather than evaluate. Nothing is skipped.

*Side faces*: a face whose three vertices all lie on one side of its patch (the ear
``c1 - node - c2`` that a triangulation cuts off where an arc bends at a node inside a target face)
maps onto a segment of the rectangle's edge whatever the positions: its Jacobian is singular by
construction and ``1 / s_min^2`` infinite. Such a face has only boundary vertices, so it plays no
part in the harmonic map; it is left out of the energy sum and reported (``side_faces``, their ids
and total 3D area) rather than skipped silently (the reference implementation dropped such faces without a word).
The overlay's ear clipping avoids them where the polygon has another ear; the few it cannot avoid
(a polygon made of two arc edges and a piece of a face edge) are the ones counted here.

Per patch (Section 5.1), evaluated for all patches at once:

1. The boundary loop splits at the ``k`` corners into ``k`` *sides*. Side 0 starts at the patch's
   corner with the smallest overlay vertex index, which maps to ``(0, 0)``; the sides map
   counter-clockwise onto the edges of a convex polygon, side 0 along the u axis (the domain,
   :func:`polygon_domains`):

   * ``k = 4``: the rectangle ``[0, W] x [0, H]``, sides 0..3 onto its bottom, right, top and left
     edges. ``W`` is the mean 3D length of sides 0 and 2, ``H`` that of sides 1 and 3 (Section
     5.1), each clamped from below to ``min_side`` (Section 6, "Patch Validity"; 0.02 on
     unit-area surfaces, as in the reference implementation) with a plain ``torch.clamp``: the
     energy stays continuous and the gradient of a clamped dimension is zero (the uv of the
     patch still pushes its boundary outward, since a too-large rectangle stretches the patch).
   * ``k = 3``: the triangle with the embedded side lengths (each clamped to ``min_side``) when
     every side is at most ``1 - TRIANGLE_MARGIN`` times the sum of the other two, else the
     equilateral triangle with the mean side length (Appendix B; the margin keeps the fitted
     triangle away from a flat one, whose harmonic map would be nearly singular).
   * ``k >= 5``: the regular ``k``-gon with the mean side length (clamped to ``min_side``).
     Convex whatever the lengths, so the harmonic map stays bijective in theory (Appendix B's
     one requirement); fitting the side lengths would need a convex polygon with given sides,
     which need not be unique or exist.
2. Boundary uv by arc length along each side; interior uv by the harmonic map with the cotangent
   Laplacian of the patch's 3D submesh, boundary values moved to the right-hand side. All patches
   form one block-diagonal system, factored once per evaluation; u and v share the factorization
   (:func:`~layoutopt.energy.sparse_solve.sparse_solve`).
The distortion of the map per face is :mod:`layoutopt.energy.distortion`'s job.

Degenerate faces (twice the 3D area below ``DEGENERATE_TOL`` times the squared longest edge) are
kept: their double area is floored at that value for the cotangent weights, the Jacobian and the
area weight, which keeps everything finite (and large), and they are counted in the stats. A face
whose three vertices coincide raises :class:`~layoutopt.errors.EmbeddingError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.autograd.function import once_differentiable

from layoutopt.energy import _face_kernels as K
from layoutopt.energy import _patch_kernels as PK
from layoutopt.energy.sparse_solve import SparsePattern, sparse_solve
from layoutopt.errors import EmbeddingError, SingularMatrixError

#: A face is degenerate when twice its area is at most this times its squared longest edge.
DEGENERATE_TOL = 1e-12

# Rectangle corner k (counter-clockwise from (0, 0)) in units of (W, H), and the direction of side
# k from corner k to corner k + 1.
_CORNER_UV = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
_SIDE_DIR = np.roll(_CORNER_UV, -1, axis=0) - _CORNER_UV

#: A triangle patch maps onto the triangle of its side lengths when each is at most
#: ``1 - TRIANGLE_MARGIN`` times the sum of the other two (its smallest angle is then above
#: about 6 degrees); otherwise onto the equilateral triangle with the mean side.
TRIANGLE_MARGIN = 0.05


@dataclass
class HarmonicMap:
    """Result of :meth:`PatchSystem.harmonic_map` (all tensors differentiable in ``X``).

    Attributes
    ----------
    uv : (nc, 2) float64 tensor
        uv of every vertex copy, in its patch's domain.
    W, H : (P,) float64 tensor
        Rectangle dimensions after clamping to ``min_side``; for the other patches the width
        and height of their polygon.
    W_raw, H_raw : (P,) float64 tensor
        Means of the embedded lengths of opposite sides before clamping; ``W``, ``H`` for
        patches that are not quads.
    side_length : (num_sides,) float64 tensor
        Embedded 3D length of each side (patch ``p``'s sides at
        ``PatchSystem.side_ptr[p] : side_ptr[p + 1]``).
    corner_uv : (num_sides, 2) float64 tensor
        The domain's corner at the start of each side.
    clamped : (P,) bool array
        Patches whose domain ``min_side`` enlarged.
    equilateral : (P,) bool array
        Triangle patches mapped onto the equilateral triangle (their side lengths failed the
        triangle inequality with :data:`TRIANGLE_MARGIN`).
    """

    uv: torch.Tensor
    W: torch.Tensor
    H: torch.Tensor
    W_raw: torch.Tensor
    H_raw: torch.Tensor
    side_length: torch.Tensor
    corner_uv: torch.Tensor
    clamped: np.ndarray
    equilateral: np.ndarray


@dataclass
class FaceGeometry:
    """Per-face 3D quantities shared by the distortion and Hencky energies.

    Attributes
    ----------
    double_area : (nf,) float64 tensor
        Twice the face area, floored for degenerate faces (see the module docstring).
    dots : (nf, 3) float64 tensor
        At corner ``k``, the dot product of the two edges leaving it.
    cot : (nf, 3) float64 tensor
        Cotangent of the angle at corner ``k``, ``dots / double_area``.
    degenerate : (nf,) bool array
        Faces whose area was floored.
    """

    double_area: torch.Tensor
    dots: torch.Tensor
    cot: torch.Tensor
    degenerate: np.ndarray


def safe_norm(v: torch.Tensor) -> torch.Tensor:
    """Euclidean norm over the last axis with a zero (not NaN) gradient at the zero vector."""
    sq = (v * v).sum(-1)
    pos = sq > 0
    return torch.where(
        pos, torch.sqrt(torch.where(pos, sq, torch.ones_like(sq))), torch.zeros_like(sq)
    )


def face_geometry(X: torch.Tensor, F: np.ndarray | torch.Tensor) -> FaceGeometry:
    """Double areas, corner dot products and cotangents of the faces ``F (nf, 3)`` of ``X (nv, 3)``.

    Differentiable in ``X``; values and derivatives come from numba kernels
    (:mod:`layoutopt.energy._face_kernels`).

    Raises
    ------
    EmbeddingError
        A face whose three vertices coincide (nothing finite can be computed for it).
    """
    Xn = np.ascontiguousarray(X.detach().numpy())
    Fn = np.ascontiguousarray(F.numpy() if isinstance(F, torch.Tensor) else F, dtype=np.int64)
    A2, dots, degenerate, lmax2 = K.geometry_forward(Xn, Fn, DEGENERATE_TOL)
    if (lmax2 == 0).any():
        raise EmbeddingError(
            f"overlay face {int(np.flatnonzero(lmax2 == 0)[0])} has three coincident vertices"
        )
    A2_t, dots_t, cot_t = _FaceGeometry.apply(X, (Xn, Fn, A2, dots, degenerate))
    return FaceGeometry(A2_t, dots_t, cot_t, degenerate)


class _FaceGeometry(torch.autograd.Function):
    """``X -> (A2, dots, cot)`` with the kernel's values (computed by :func:`face_geometry`)."""

    @staticmethod
    def forward(ctx, X, arrays):
        ctx.arrays = arrays
        _, _, A2, dots, _ = arrays
        return torch.from_numpy(A2), torch.from_numpy(dots), torch.from_numpy(dots / A2[:, None])

    @staticmethod
    @once_differentiable
    def backward(ctx, gA2, gdots, gcot):
        Xn, Fn, A2, dots, degenerate = ctx.arrays

        def arr(g, shape):
            return np.zeros(shape) if g is None else np.ascontiguousarray(g.numpy())

        gX = K.geometry_backward(
            Xn,
            Fn,
            A2,
            dots,
            degenerate,
            DEGENERATE_TOL,
            arr(gA2, A2.shape),
            arr(gdots, dots.shape),
            arr(gcot, dots.shape),
        )
        return torch.from_numpy(gX), None


class PatchSystem:
    """Combinatorics of the per-patch submeshes of an overlay, built once per overlay connectivity.

    Holds the vertex copies, each patch's boundary loop split into sides, and the sparsity pattern
    of the block-diagonal interior Laplacian, so that evaluating an energy for new positions ``X``
    on the same connectivity is a handful of vectorized torch operations and one factorization.

    Parameters
    ----------
    Fo : (nf, 3) array of int
        Overlay faces, consistently oriented.
    patch_of_face : (nf,) array of int
        Patch label of each face, in ``[0, P)``.
    corner_mask : (nv,) array of bool or None
        Layout corners. ``None`` builds only what the Hencky energy needs (no corners, no sides;
        patches must still be disks).
    num_vertices : int or None
        ``nv``; defaults to ``len(corner_mask)``, else ``Fo.max() + 1``.
    num_patches : int or None
        ``P``; defaults to ``patch_of_face.max() + 1``. A patch without faces is an error.
    tjunction_patch : (nv,) array of int or None
        The patch each T-junction vertex is a side sample of (not a corner), ``-1`` elsewhere;
        ``None``: no T-junctions.

    Raises
    ------
    EmbeddingError
        Inconsistent orientation, a patch that is empty, split, not a disk, or (with
        ``corner_mask``) has fewer than 3 corners on its boundary.

    Attributes
    ----------
    num_patches : int
    copy_vertex, copy_patch : (nc,) int64 arrays
        Overlay vertex and patch of each vertex copy.
    face_copies : (nf, 3) int64 array
        ``Fo`` in copy indices.
    is_boundary_copy : (nc,) bool array
    corners : (P, kmax) int64 array
        Corner copies of each patch in side order (``corners[p, 0]`` maps to ``(0, 0)``), ``-1``
        past its corner count (``(P, 4)`` for quad layouts); only with ``corner_mask``.
    num_corners : (P,) int64 array
        Corners (= sides) of each patch; only with ``corner_mask``.
    side_ptr : (P + 1,) int64 array
        Patch ``p`` has the sides ``side_ptr[p] .. side_ptr[p + 1] - 1`` (``4 p .. 4 p + 3`` in
        quad layouts); only with ``corner_mask``.
    side_faces : (k,) int64 array
        Faces with all three vertices on one side of their patch, left out of the distortion
        energy; only with ``corner_mask``.
    energy_faces : (nf - k,) int64 array
        The other faces, the ones per-face energies are summed over.

    Examples
    --------
    >>> system = PatchSystem(ov.F, ov.patch_of_face, ov.corner_mask, ov.num_vertices)
    >>> hm = system.harmonic_map(X)  # X: (nv, 3) float64 tensor of overlay positions
    >>> hm.uv.shape, hm.W, hm.H
    """

    @classmethod
    def of_overlay(cls, ov, num_patches: int) -> PatchSystem:
        """The patch system of a valid overlay (:class:`~layoutopt.overlay.overlay.Overlay`:
        faces, labels, corners and T-junctions) of a layout with ``num_patches`` patches."""
        return cls(
            ov.F,
            ov.patch_of_face,
            ov.corner_mask,
            ov.num_vertices,
            num_patches,
            ov.tjunction_patch,
        )

    def __init__(
        self,
        Fo: np.ndarray,
        patch_of_face: np.ndarray,
        corner_mask: np.ndarray | None = None,
        num_vertices: int | None = None,
        num_patches: int | None = None,
        tjunction_patch: np.ndarray | None = None,
    ):
        Fo = np.ascontiguousarray(Fo, dtype=np.int64)
        label = np.ascontiguousarray(patch_of_face, dtype=np.int64).ravel()
        if Fo.ndim != 2 or Fo.shape[1] != 3 or len(Fo) == 0:
            raise EmbeddingError(
                f"overlay face array has shape {Fo.shape}, expected (nf, 3), nf > 0"
            )
        if label.shape != (len(Fo),):
            raise EmbeddingError(
                f"patch_of_face has {label.size} entries for {len(Fo)} overlay faces"
            )
        if num_vertices is None:
            num_vertices = len(corner_mask) if corner_mask is not None else int(Fo.max()) + 1
        nv = int(num_vertices)
        if Fo.min() < 0 or Fo.max() >= nv:
            raise EmbeddingError(f"an overlay face references a vertex outside [0, {nv})")
        P = int(label.max()) + 1 if num_patches is None else int(num_patches)
        if label.min() < 0 or label.max() >= P:
            raise EmbeddingError(f"a patch label is outside [0, {P})")
        faces_per_patch = np.bincount(label, minlength=P)
        if (faces_per_patch == 0).any():
            empty = np.flatnonzero(faces_per_patch == 0)
            raise EmbeddingError(
                f"patch {empty[0]} has no overlay faces ({len(empty)} empty patches)"
            )
        self.num_patches = P
        self.num_vertices = nv
        self.Fo = Fo
        self._Fo_t = torch.from_numpy(Fo)
        self.face_patch = label

        # One copy per (patch, vertex), numbered patch by patch and by vertex inside a patch.
        self.copy_vertex, self.copy_patch, self.face_copies = PK.copies(Fo, label, nv, P)
        nc = len(self.copy_vertex)
        self._check_topology()
        self.is_boundary_copy = np.zeros(nc, bool)
        self.is_boundary_copy[self._bnd_from] = True
        self.corners = None
        self.side_faces = np.zeros(0, np.int64)
        if corner_mask is not None:
            corner_mask = np.asarray(corner_mask, dtype=bool).ravel()
            if corner_mask.shape != (nv,):
                raise EmbeddingError(
                    f"corner_mask has {corner_mask.size} entries for {nv} vertices"
                )
            is_corner_copy = corner_mask[self.copy_vertex]
            if tjunction_patch is not None:
                tjunction_patch = np.asarray(tjunction_patch, dtype=np.int64).ravel()
                if tjunction_patch.shape != (nv,):
                    raise EmbeddingError(
                        f"tjunction_patch has {tjunction_patch.size} entries for {nv} vertices"
                    )
                is_corner_copy &= tjunction_patch[self.copy_vertex] != self.copy_patch
            self._build_sides(is_corner_copy)
        keep = np.ones(len(Fo), bool)
        keep[self.side_faces] = False
        self.energy_faces = np.flatnonzero(keep)
        self._build_laplacian()

    # ------------------------------------------------------------------ topology
    def _fail(self, patch: int, what: str, count: int) -> None:
        more = f" ({count} patches fail this check)" if count > 1 else ""
        raise EmbeddingError(f"patch {patch} {what}{more}")

    def _check_topology(self) -> None:
        """Orientation, connectivity and disk topology of every patch; boundary successor map."""
        status, info, count, bfrom, bto, succ = PK.topology(
            self.face_copies, self.face_patch, self.copy_patch, self.num_patches
        )
        if status == PK.TOPOLOGY_ORIENTATION:
            h = info[0]
            f, k = divmod(int(h), 3)
            a = self.copy_vertex[self.face_copies[f, k]]
            b = self.copy_vertex[self.face_copies[f, (k + 1) % 3]]
            raise EmbeddingError(
                f"patch {self.face_patch[f]}: overlay faces are not consistently oriented (or "
                f"non-manifold) at edge ({a}, {b})"
            )
        if status == PK.TOPOLOGY_SPLIT:
            self._fail(info[0], f"is split into {info[1]} disconnected pieces", count)
        if status == PK.TOPOLOGY_PINCH:
            c = info[0]
            self._fail(
                self.copy_patch[c],
                "is not a disk: its boundary touches itself at overlay vertex "
                f"{self.copy_vertex[c]}",
                count,
            )
        if status == PK.TOPOLOGY_DISK:
            self._fail(
                info[0],
                f"is not a disk: Euler characteristic {info[1]}, {info[2]} boundary loops",
                count,
            )
        self._bnd_from, self._bnd_to, self._bnd_succ = bfrom, bto, succ

    def _build_sides(self, is_corner_copy: np.ndarray) -> None:
        """Split each boundary loop at its corners into sides, ordered along the loop."""
        bfrom, bto, succ = self._bnd_from, self._bnd_to, self._bnd_succ
        ncorner, side_ptr, order, side, rank, corners = PK.sides(
            bfrom, succ, is_corner_copy, self.copy_patch, self.num_patches
        )
        if (ncorner < 3).any():
            bad = np.flatnonzero(ncorner < 3)
            self._fail(
                bad[0],
                f"has {ncorner[bad[0]]} corners on its boundary; the distortion energy needs at "
                "least 3 (a convex polygon to map onto)",
                len(bad),
            )
        self.corners = corners
        self.num_corners = ncorner
        self.side_ptr = side_ptr
        self.side_faces = self._find_side_faces(bfrom, bto, side)
        # Boundary half-edges (and so boundary copies, one per half-edge start) in side order.
        self._bnd_from, self._bnd_to = bfrom[order], bto[order]
        self._bnd_side, self._bnd_rank = side[order], rank[order]
        self._max_side_len = int(self._bnd_rank.max()) + 1
        self._domains = _DomainIndex(ncorner, side_ptr, self._bnd_side)

    def _find_side_faces(self, bfrom: np.ndarray, bto: np.ndarray, side: np.ndarray) -> np.ndarray:
        """Ids of the faces whose three vertices lie on one side (see the module docstring)."""
        nc = len(self.copy_vertex)
        # A copy lies on the side its outgoing boundary half-edge belongs to and on the side its
        # incoming one belongs to (two different sides only at corners); -1 for interior copies.
        s_out = -np.ones(nc, np.int64)
        s_in = -np.ones(nc, np.int64)
        s_out[bfrom] = side
        s_in[bto] = side
        fc = self.face_copies
        on_b = self.is_boundary_copy[fc].all(axis=1)
        o, i = s_out[fc], s_in[fc]
        bad = np.zeros(len(fc), bool)
        for s in (o[:, 0], i[:, 0]):
            bad |= ((s == o[:, 1]) | (s == i[:, 1])) & ((s == o[:, 2]) | (s == i[:, 2]))
        return np.flatnonzero(bad & on_b)

    def _build_laplacian(self) -> None:
        """Sparsity of the interior cotangent Laplacian and of its boundary right-hand side."""
        nc = len(self.copy_vertex)
        interior = np.flatnonzero(~self.is_boundary_copy)
        boundary = self._bnd_from  # every boundary copy once, in side order when sides exist
        n_int = len(interior)
        slot = np.empty(nc, np.int64)
        slot[interior] = np.arange(n_int)
        slot[boundary] = n_int + np.arange(len(boundary))
        self._slot = torch.from_numpy(slot)
        self.interior = interior
        entry, weight, sign, rows, cols, csc, rhs_row, rhs_w, rhs_bnd = PK.laplacian(
            self.face_copies, slot, n_int
        )
        self.pattern = SparsePattern(rows, cols, n_int, csc_order=csc)
        self._lap = (entry, weight, sign)
        # -L_IB u_B: an interior end gains w times the boundary end's value.
        self._rhs = (rhs_row, rhs_w, rhs_bnd)

    # ------------------------------------------------------------------ evaluation
    @property
    def num_sides(self) -> int:
        return int(self.side_ptr[-1])

    def side_chains(self) -> list[list[np.ndarray]]:
        """Per patch, its sides as ``(k, 2)`` arrays of overlay vertex pairs along the loop."""
        if self.corners is None:
            raise EmbeddingError("PatchSystem was built without corner_mask: no sides")
        v_from = self.copy_vertex[self._bnd_from]
        v_to = self.copy_vertex[self._bnd_to]
        cuts = np.searchsorted(self._bnd_side, np.arange(1, self.num_sides))
        chains = np.split(np.stack([v_from, v_to], 1), cuts)
        ptr = self.side_ptr
        return [chains[ptr[p] : ptr[p + 1]] for p in range(self.num_patches)]

    def laplacian_values(self, cot: torch.Tensor) -> torch.Tensor:
        """``(nnz,)`` values of the interior cotangent Laplacian ``L_II`` on :attr:`pattern`.

        ``L[i, j] = -(cot a + cot b) / 2`` over the two corners opposite edge ``ij`` inside the
        patch, ``L[i, i] = -sum_j L[i, j]`` (positive semidefinite convention).
        """
        return _LaplacianValues.apply(cot.reshape(-1), self._lap, self.pattern.nnz)

    def boundary_rhs(self, cot: torch.Tensor, uv_b: torch.Tensor) -> torch.Tensor:
        """``(n_int, 2)`` right-hand side ``-L_IB u_B`` of the harmonic map for the boundary
        values ``uv_b`` (boundary copies in side order) and the corner cotangents ``cot``."""
        return _BoundaryRhs.apply(cot.reshape(-1), uv_b, self._rhs, self.pattern.n)

    def check_positions(self, X: torch.Tensor) -> torch.Tensor:
        """``X`` as a tensor; raises :class:`EmbeddingError` unless it is ``(nv, 3)`` float64."""
        X = torch.as_tensor(X)
        if X.dtype != torch.float64 or X.shape != (self.num_vertices, 3):
            raise EmbeddingError(
                f"overlay positions have shape {tuple(X.shape)} and dtype {X.dtype}, "
                f"expected ({self.num_vertices}, 3) float64"
            )
        return X

    def solve_interior(self, lap: torch.Tensor, rhs: torch.Tensor) -> torch.Tensor:
        """Solve ``L_II x = rhs``, reporting a singular system as an :class:`EmbeddingError`."""
        try:
            return sparse_solve(lap, rhs, self.pattern)
        except SingularMatrixError as exc:
            raise EmbeddingError(f"patch Laplacian is singular: {exc}") from None

    def harmonic_map(
        self,
        X: torch.Tensor,
        min_side: float = 0.02,
        geometry: FaceGeometry | None = None,
        weights: str = "cotangent",
    ) -> HarmonicMap:
        """Domain polygons and harmonic uv of every vertex copy (Section 5.1, Appendix B).

        Parameters
        ----------
        X : (nv, 3) float64 tensor
            Overlay vertex positions.
        min_side : float
            Lower clamp of ``W`` and ``H`` (of the side lengths of the other polygons).
        geometry : FaceGeometry or None
            :func:`face_geometry` of ``X`` when the caller already has it.
        weights : {"cotangent", "uniform"}
            Laplacian edge weights. ``"uniform"`` (every edge weight 1, Tutte's embedding) gives
            a map that is bijective onto the convex domain whatever the triangle shapes
            (Floater 2003); quad extraction falls back to it where the cotangent map flips.

        Returns
        -------
        HarmonicMap
            uv of every vertex copy (index with :attr:`face_copies` for per-face uv), the
            domains, their unclamped dimensions and the side lengths.
        """
        if self.corners is None:
            raise EmbeddingError("PatchSystem was built without corner_mask: no domain map")
        X = self.check_positions(X)
        geo = face_geometry(X, self._Fo_t) if geometry is None else geometry
        v_from = torch.from_numpy(self.copy_vertex[self._bnd_from])
        v_to = torch.from_numpy(self.copy_vertex[self._bnd_to])
        side = torch.from_numpy(self._bnd_side)
        rank = torch.from_numpy(self._bnd_rank)
        lb = safe_norm(X[v_to] - X[v_from])
        # Arc length before each half-edge within its side: a padded per-side cumulative sum.
        grid = torch.zeros(self.num_sides, self._max_side_len, dtype=X.dtype).index_put(
            (side, rank), lb
        )
        csum = torch.cumsum(grid, dim=1)
        side_len = csum[:, -1]
        # A side of zero length (coincident corners) has all its points at t = 0.
        safe_len = torch.where(side_len > 0, side_len, torch.ones_like(side_len))
        t = (csum[side, rank] - lb) / safe_len[side]
        uv_b, dom = self._domains.boundary_uv(side_len, t, min_side)

        if weights not in ("cotangent", "uniform"):
            raise ValueError(f"weights must be 'cotangent' or 'uniform', got {weights!r}")
        cot = geo.cot if weights == "cotangent" else torch.ones_like(geo.cot)
        lap = self.laplacian_values(cot)
        rhs = self.boundary_rhs(cot, uv_b)
        uv_i = self.solve_interior(lap, rhs)
        uv = torch.cat([uv_i, uv_b])[self._slot]
        return HarmonicMap(uv, side_length=side_len, **dom)


class _DomainIndex:
    """The constant index arrays that place every boundary half-edge on its patch's domain.

    Quad patches map onto rectangles exactly as in Section 5.1; when every patch is a quad the
    arrays are those of the plain ``4 p + k`` side numbering and :meth:`boundary_uv` runs the
    rectangle formula on all of them at once, with the same operations in the same order as
    for a quad-only system (so quad layouts evaluate bitwise as before the polygon domains).
    """

    def __init__(self, ncorner: np.ndarray, side_ptr: np.ndarray, bnd_side: np.ndarray):
        P = len(ncorner)
        side_patch = np.repeat(np.arange(P), ncorner)
        local = np.arange(len(side_patch)) - side_ptr[side_patch]
        quad = ncorner == 4
        self.num_patches = P
        self.all_quads = bool(quad.all())
        self.bnd_local = local[bnd_side]
        bnd_patch = side_patch[bnd_side]
        # Quad patches: their sides as rows of 4, their boundary rows and rectangle index.
        self.quads = np.flatnonzero(quad)
        qindex = np.cumsum(quad) - 1
        self.quad_sides = side_ptr[self.quads][:, None] + np.arange(4)
        self.quad_rows = np.flatnonzero(quad[bnd_patch])
        self.quad_of_row = qindex[bnd_patch[self.quad_rows]]
        # Other patches: their sides in order, the unit regular polygon's corner of each, the
        # next side along the loop, and the triangles among them.
        self.polys = np.flatnonzero(~quad)
        pindex = np.cumsum(~quad) - 1
        self.poly_sides = np.flatnonzero(~quad[side_patch])
        self.poly_of_side = pindex[side_patch[self.poly_sides]]
        n = ncorner[side_patch[self.poly_sides]]
        k = local[self.poly_sides]
        self.unit_corner = regular_polygon_corners(n, k)
        position = np.full(len(side_patch), -1, np.int64)
        position[self.poly_sides] = np.arange(len(self.poly_sides))
        nxt = side_ptr[side_patch[self.poly_sides]] + (k + 1) % n
        self.next_side = position[nxt]
        self.poly_rows = np.flatnonzero(~quad[bnd_patch])
        self.side_of_poly_row = position[bnd_side[self.poly_rows]]
        self.poly_counts = ncorner[self.polys].astype(np.float64)
        tri = ncorner[self.polys] == 3
        self.triangles = np.flatnonzero(tri)  # among self.polys
        self.triangle_sides = position[side_ptr[self.polys[tri]]][:, None] + np.arange(3)

    def boundary_uv(
        self, side_len: torch.Tensor, t: torch.Tensor, min_side: float
    ) -> tuple[torch.Tensor, dict]:
        """uv of every boundary half-edge's start and the domains (the fields of
        :class:`HarmonicMap` other than ``uv`` and ``side_length``)."""
        P = self.num_patches
        if self.all_quads:
            k = self.bnd_local
            W_raw, H_raw, W, H, uv_b, corner = _rectangles(
                side_len.reshape(P, 4), t, k, self.quad_of_row, min_side
            )
            clamped = ((W_raw < min_side) | (H_raw < min_side)).detach().numpy()
            dom = dict(W=W, H=H, W_raw=W_raw, H_raw=H_raw, corner_uv=corner.reshape(-1, 2))
            return uv_b, dict(dom, clamped=clamped, equilateral=np.zeros(P, bool))
        dt = side_len.dtype
        uv_b = torch.zeros((len(t), 2), dtype=dt)
        W, H = torch.zeros(P, dtype=dt), torch.zeros(P, dtype=dt)
        W_raw, H_raw = torch.zeros(P, dtype=dt), torch.zeros(P, dtype=dt)
        corner_uv = torch.zeros((len(side_len), 2), dtype=dt)
        clamped, equilateral = np.zeros(P, bool), np.zeros(P, bool)
        if len(self.quads):
            rows, q = torch.from_numpy(self.quad_rows), torch.from_numpy(self.quads)
            wr, hr, w, h, uv, corner = _rectangles(
                side_len[torch.from_numpy(self.quad_sides)],
                t[rows],
                self.bnd_local[self.quad_rows],
                self.quad_of_row,
                min_side,
            )
            uv_b = uv_b.index_put((rows,), uv)
            W, H, W_raw, H_raw = (
                x.index_put((q,), y) for x, y in ((W, w), (H, h), (W_raw, wr), (H_raw, hr))
            )
            corner_uv = corner_uv.index_put(
                (torch.from_numpy(self.quad_sides.ravel()),), corner.reshape(-1, 2)
            )
            clamped[self.quads] = ((wr < min_side) | (hr < min_side)).detach().numpy()
        if len(self.polys):
            C, small, eq = polygon_domains(
                side_len[torch.from_numpy(self.poly_sides)],
                self.poly_of_side,
                self.poly_counts,
                self.unit_corner,
                self.triangle_sides,
                self.triangles,
                min_side,
            )
            rows, sp = torch.from_numpy(self.poly_rows), torch.from_numpy(self.side_of_poly_row)
            a, b = C[sp], C[torch.from_numpy(self.next_side)[sp]]
            uv_b = uv_b.index_put((rows,), a + t[rows][:, None] * (b - a))
            corner_uv = corner_uv.index_put((torch.from_numpy(self.poly_sides),), C)
            # Width and height of each polygon (reports only).
            idx = torch.from_numpy(self.poly_of_side)[:, None].expand(-1, 2)
            n = len(self.polys)
            hi = torch.zeros((n, 2), dtype=dt).scatter_reduce(0, idx, C, "amax", include_self=False)
            lo = torch.zeros((n, 2), dtype=dt).scatter_reduce(0, idx, C, "amin", include_self=False)
            ext = hi - lo
            p = torch.from_numpy(self.polys)
            W, H = W.index_put((p,), ext[:, 0]), H.index_put((p,), ext[:, 1])
            W_raw, H_raw = W_raw.index_put((p,), ext[:, 0]), H_raw.index_put((p,), ext[:, 1])
            clamped[self.polys] = small
            equilateral[self.polys] = eq
        dom = dict(W=W, H=H, W_raw=W_raw, H_raw=H_raw, corner_uv=corner_uv)
        return uv_b, dict(dom, clamped=clamped, equilateral=equilateral)


def _rectangles(
    L: torch.Tensor, t: torch.Tensor, k: np.ndarray, rect: np.ndarray, min_side: float
) -> tuple[torch.Tensor, ...]:
    """Rectangles of quad patches (Section 5.1) and the uv of boundary points on them.

    Parameters
    ----------
    L : (Q, 4) tensor
        Side lengths of the quad patches.
    t, k, rect : (r,) arrays
        Arc-length fraction along its side, side (0..3) and rectangle of every boundary point.

    Returns
    -------
    W_raw, H_raw, W, H : (Q,) tensors
    uv : (r, 2) tensor
    corners : (Q, 4, 2) tensor
    """
    W_raw = 0.5 * (L[:, 0] + L[:, 2])
    H_raw = 0.5 * (L[:, 1] + L[:, 3])
    W = torch.clamp(W_raw, min=min_side)
    H = torch.clamp(H_raw, min=min_side)
    base = torch.from_numpy(_CORNER_UV[k]) + torch.from_numpy(_SIDE_DIR[k]) * t[:, None]
    dims = torch.stack([W, H], 1)
    uv = base * dims[torch.from_numpy(rect)]
    return W_raw, H_raw, W, H, uv, torch.from_numpy(_CORNER_UV)[None] * dims[:, None]


def regular_polygon_corners(n: np.ndarray, k: np.ndarray) -> np.ndarray:
    """(m, 2) corner ``k`` of the regular ``n``-gon with unit sides, corner 0 at the origin and
    side 0 along the u axis, counter-clockwise: ``sum_{j < k} (cos 2 pi j / n, sin 2 pi j / n)``."""
    n, k = np.asarray(n, dtype=np.int64), np.asarray(k, dtype=np.int64)
    # The sum of the first k unit steps in closed form (a geometric series of e^{2 pi i / n}).
    a = np.pi / n
    r = np.sin(k * a) / np.sin(a)
    return np.stack([r * np.cos((k - 1) * a), r * np.sin((k - 1) * a)], axis=1)


def polygon_domains(
    L: torch.Tensor,
    polygon: np.ndarray,
    count: np.ndarray,
    unit_corner: np.ndarray,
    triangle_sides: np.ndarray,
    triangles: np.ndarray,
    min_side: float,
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Convex domains of the patches with 3 or at least 5 corners (module docstring, Appendix B).

    Parameters
    ----------
    L : (s,) tensor
        Embedded side lengths, polygon by polygon, each polygon's sides in order.
    polygon : (s,) int array
        Polygon of each side.
    count : (n,) float array
        Sides of each polygon.
    unit_corner : (s, 2) array
        :func:`regular_polygon_corners` of each side's start corner.
    triangle_sides : (t, 3) int array
        Rows of ``L`` of the polygons that are triangles.
    triangles : (t,) int array
        Those polygons.
    min_side : float
        Lower clamp of the side lengths.

    Returns
    -------
    corners : (s, 2) tensor
        The domain's corner at the start of each side (differentiable in ``L``).
    clamped : (n,) bool array
        Polygons whose domain the clamp enlarged.
    equilateral : (n,) bool array
        Triangles mapped onto the equilateral triangle.
    """
    n = len(count)
    pol = torch.from_numpy(polygon)
    mean = torch.zeros(n, dtype=L.dtype).index_add(0, pol, L) / torch.from_numpy(count)
    side = torch.clamp(mean, min=min_side)
    corners = side[pol][:, None] * torch.from_numpy(unit_corner)
    clamped = (mean < min_side).detach().numpy()
    equilateral = np.zeros(n, bool)
    if len(triangles):
        Lt = torch.clamp(L[torch.from_numpy(triangle_sides)], min=min_side)
        d = Lt.detach().numpy()
        fits = (d <= (1.0 - TRIANGLE_MARGIN) * (d.sum(1, keepdims=True) - d)).all(axis=1)
        equilateral[triangles[~fits]] = True
        clamped[triangles[fits]] = (
            (L[torch.from_numpy(triangle_sides[fits])] < min_side).any(1).numpy()
        )
        if fits.any():
            a, b, c = Lt[torch.from_numpy(fits)].unbind(1)
            # Corner 2 from the law of cosines; y > 0 (counter-clockwise) by the margin.
            x = (a * a + c * c - b * b) / (2.0 * a)
            y = torch.sqrt(c * c - x * x)
            zero = torch.zeros_like(a)
            tri = torch.stack([zero, zero, a, zero, x, y], 1).reshape(-1, 2)
            rows = torch.from_numpy(triangle_sides[fits].ravel())
            corners = corners.index_put((rows,), tri)
    return corners, clamped, equilateral


class _LaplacianValues(torch.autograd.Function):
    """Flat cotangents ``(3 nf,)`` -> values of the Laplacian's pattern (kernel sums)."""

    @staticmethod
    def forward(ctx, cot, lap, nnz):
        ctx.lap, ctx.ncot = lap, len(cot)
        c = np.ascontiguousarray(cot.detach().numpy())
        return torch.from_numpy(PK.laplacian_values(c, *lap, nnz))

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        gcot = PK.laplacian_values_backward(*ctx.lap, np.ascontiguousarray(g.numpy()), ctx.ncot)
        return torch.from_numpy(gcot), None, None


class _BoundaryRhs(torch.autograd.Function):
    """Flat cotangents ``(3 nf,)`` and boundary uv ``(nb, 2)`` -> ``-L_IB u_B (n, 2)``."""

    @staticmethod
    def forward(ctx, cot, uv_b, rhs, n):
        c = np.ascontiguousarray(cot.detach().numpy())
        u = np.ascontiguousarray(uv_b.detach().numpy())
        ctx.arrays = (c, u, *rhs)
        return torch.from_numpy(PK.boundary_rhs(c, u, *rhs, n))

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        gcot, guv = PK.boundary_rhs_backward(*ctx.arrays, np.ascontiguousarray(g.numpy()))
        return torch.from_numpy(gcot), torch.from_numpy(guv), None, None


class PatchSystemCache:
    """The last :class:`PatchSystem` built, reused while the overlay's combinatorics stay put.

    Everything a :class:`PatchSystem` holds is a function of its inputs ``Fo``, ``patch_of_face``,
    ``corner_mask``, ``num_vertices``, ``num_patches`` and ``tjunction_patch`` alone (never of positions), so an
    evaluation whose inputs are equal to the last build's, entry for entry, gets that system back;
    any difference builds a new one. A build that fails (an invalid patch) raises and leaves the
    cache as it was.

    In an optimization run the combinatorics of the overlay change at almost every iteration (on
    the bunny at 6k faces, 80-95% of the patches gain or lose an overlay vertex from one iteration
    to the next), so the cache pays off where one embedding's combinatorics are evaluated again:
    finite-difference checks, repeated evaluations, line searches with tiny steps.

    Attributes
    ----------
    hits, builds : int
        Lookups answered from the cache and systems built.

    Examples
    --------
    >>> cache = PatchSystemCache()
    >>> system = cache.get(ov.F, ov.patch_of_face, ov.corner_mask, len(ov.V), layout.num_patches)
    >>> cache.get(ov.F, ov.patch_of_face, ov.corner_mask, len(ov.V), layout.num_patches) is system
    True
    """

    def __init__(self):
        self._key: tuple | None = None
        self._system: PatchSystem | None = None
        self.hits = 0
        self.builds = 0

    def get(
        self,
        Fo: np.ndarray,
        patch_of_face: np.ndarray,
        corner_mask: np.ndarray | None,
        num_vertices: int,
        num_patches: int,
        tjunction_patch: np.ndarray | None = None,
    ) -> PatchSystem:
        """The :class:`PatchSystem` of these inputs (see :class:`PatchSystem` for them)."""
        key = (
            np.array(Fo, dtype=np.int64),
            np.array(patch_of_face, dtype=np.int64).ravel(),
            None if corner_mask is None else np.array(corner_mask, dtype=bool).ravel(),
            int(num_vertices),
            int(num_patches),
            None if tjunction_patch is None else np.array(tjunction_patch, dtype=np.int64).ravel(),
        )
        if self._key is not None and _same_key(self._key, key):
            self.hits += 1
            return self._system
        system = PatchSystem(*key)
        self._key, self._system = key, system
        self.builds += 1
        return system


def _same_key(a: tuple, b: tuple) -> bool:
    """Entry-for-entry equality of two cache keys (arrays, ``None`` or ints)."""
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (
                isinstance(x, np.ndarray)
                and isinstance(y, np.ndarray)
                and x.shape == y.shape
                and np.array_equal(x, y)
            ):
                return False
        elif x != y:
            return False
    return True
