"""The per-patch submeshes of an overlay and their harmonic maps onto convex polygons (paper,
Section 5.1 for quads, Appendix B for the other patches; the polygons are
:mod:`layoutopt.energy.domains`).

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

1. The boundary loop splits at the ``k`` corners into ``k`` *sides*, which map counter-clockwise
   onto the edges of the patch's convex domain (:mod:`layoutopt.energy.domains`: a rectangle
   for ``k = 4``, a triangle for ``k = 3``, a regular ``k``-gon for ``k >= 5``).
2. Boundary uv by arc length along each side (the quad extraction can ask for it arc by arc on
   sides with T-junctions, ``side_knots``); interior uv by the harmonic map with the cotangent
   Laplacian of the patch's 3D submesh, boundary values moved to the right-hand side. All patches
   form one block-diagonal system, factored once per evaluation; u and v share the factorization
   (:func:`~layoutopt.energy.sparse_solver.sparse_solve`).

The distortion of the map per face is :mod:`layoutopt.energy.distortion`'s job. Degenerate faces
are kept with a floored area (:mod:`layoutopt.energy.geometry`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.autograd.function import once_differentiable

from layoutopt.energy import _patch_kernels as patch_kernels
from layoutopt.energy.domains import DomainIndex
from layoutopt.energy.geometry import FaceGeometry, face_geometry, safe_norm
from layoutopt.energy.sparse_solver import SparsePattern, sparse_solve
from layoutopt.errors import EmbeddingError, SingularMatrixError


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
        """The patch system of a valid overlay (:class:`~layoutopt.overlay.record.Overlay`:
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
        self.copy_vertex, self.copy_patch, self.face_copies = patch_kernels.copies(Fo, label, nv, P)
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
        status, info, count, bfrom, bto, succ = patch_kernels.topology(
            self.face_copies, self.face_patch, self.copy_patch, self.num_patches
        )
        if status == patch_kernels.TOPOLOGY_ORIENTATION:
            h = info[0]
            f, k = divmod(int(h), 3)
            a = self.copy_vertex[self.face_copies[f, k]]
            b = self.copy_vertex[self.face_copies[f, (k + 1) % 3]]
            raise EmbeddingError(
                f"patch {self.face_patch[f]}: overlay faces are not consistently oriented (or "
                f"non-manifold) at edge ({a}, {b})"
            )
        if status == patch_kernels.TOPOLOGY_SPLIT:
            self._fail(info[0], f"is split into {info[1]} disconnected pieces", count)
        if status == patch_kernels.TOPOLOGY_PINCH:
            c = info[0]
            self._fail(
                self.copy_patch[c],
                "is not a disk: its boundary touches itself at overlay vertex "
                f"{self.copy_vertex[c]}",
                count,
            )
        if status == patch_kernels.TOPOLOGY_DISK:
            self._fail(
                info[0],
                f"is not a disk: Euler characteristic {info[1]}, {info[2]} boundary loops",
                count,
            )
        self._bnd_from, self._bnd_to, self._bnd_succ = bfrom, bto, succ

    def _build_sides(self, is_corner_copy: np.ndarray) -> None:
        """Split each boundary loop at its corners into sides, ordered along the loop."""
        bfrom, bto, succ = self._bnd_from, self._bnd_to, self._bnd_succ
        ncorner, side_ptr, order, side, rank, corners = patch_kernels.sides(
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
        # faces with all three vertices on one side (see the module docstring)
        self.side_faces = patch_kernels.side_faces(
            self.face_copies, bfrom, bto, side, len(self.copy_vertex)
        )
        # Boundary half-edges (and so boundary copies, one per half-edge start) in side order.
        self._bnd_from, self._bnd_to = bfrom[order], bto[order]
        self._bnd_side, self._bnd_rank = side[order], rank[order]
        self._max_side_len = int(self._bnd_rank.max()) + 1
        self._domains = DomainIndex(ncorner, side_ptr, self._bnd_side)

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
        entry, weight, sign, rows, cols, csc, rhs_row, rhs_w, rhs_bnd = patch_kernels.laplacian(
            self.face_copies, slot, n_int
        )
        self.pattern = SparsePattern(rows, cols, n_int, csc_order=csc, symmetric=True)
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

    def _knotted(
        self, t: torch.Tensor, side_knots: dict[int, tuple[np.ndarray, np.ndarray]]
    ) -> torch.Tensor:
        """``t`` (boundary half-edges in side order) mapped piecewise linearly on the sides of
        ``side_knots`` (:meth:`harmonic_map`), differentiably: between two knots (the side's
        ends or the half-edges of ``ranks``) by the arc length of the piece."""
        start = np.searchsorted(self._bnd_side, np.arange(self.num_sides + 1))
        nb = len(t)
        idx, lo, hi, g_lo, g_hi = [], [], [], [], []
        for sd, (ranks, g) in side_knots.items():
            ids = np.arange(start[sd], start[sd + 1])
            r = np.asarray(ranks, dtype=np.int64)
            # Knot slots: the side's start (t = 0, slot nb), its knots, its end (t = 1, nb + 1).
            knot = np.concatenate([[nb], ids[r], [nb + 1]])
            gk = np.concatenate([[0.0], np.asarray(g, dtype=np.float64), [1.0]])
            piece = np.searchsorted(r, np.arange(len(ids)), side="right")
            idx.append(ids)
            lo.append(knot[piece])
            hi.append(knot[piece + 1])
            g_lo.append(gk[piece])
            g_hi.append(gk[piece + 1])
        if not idx:
            return t
        idx_t = torch.from_numpy(np.concatenate(idx))
        tt = torch.cat([t, t.new_tensor([0.0, 1.0])])
        a = tt[torch.from_numpy(np.concatenate(lo))]
        span = tt[torch.from_numpy(np.concatenate(hi))] - a
        frac = (t[idx_t] - a) / torch.where(span > 0, span, torch.ones_like(span))
        g0 = torch.from_numpy(np.concatenate(g_lo))
        g1 = torch.from_numpy(np.concatenate(g_hi))
        return t.index_put((idx_t,), g0 + (g1 - g0) * frac)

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
        fixed: tuple[torch.Tensor, float] | None = None,
        side_knots: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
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
        fixed : ((P, 2) tensor, float), optional
            Given rectangle dimensions in this system's corner order and the blend towards them
            (quad layouts only; :class:`~layoutopt.energy.grid_maps.GridDomains`); the free
            rectangles of Section 5.1 when omitted.
        side_knots : dict, optional
            ``{side: (ranks, g)}``: on these sides the boundary is parametrized piecewise
            linearly instead of by arc length as a whole, the half-edge of rank ``ranks[j]``
            starting at the fraction ``g[j]`` (increasing) of the side and arc length in
            between (T-junctions at their grid places,
            :func:`~layoutopt.energy.grid_maps.tjunction_knots`: the quad extraction's map and
            the quantized stage's energy). Differentiable in ``X``.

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
        if side_knots:
            t = self._knotted(t, side_knots)
        uv_b, dom = self._domains.boundary_uv(side_len, t, min_side, fixed)

        if weights not in ("cotangent", "uniform"):
            raise ValueError(f"weights must be 'cotangent' or 'uniform', got {weights!r}")
        cot = geo.cot if weights == "cotangent" else torch.ones_like(geo.cot)
        lap = self.laplacian_values(cot)
        rhs = self.boundary_rhs(cot, uv_b)
        uv_i = self.solve_interior(lap, rhs)
        uv = torch.cat([uv_i, uv_b])[self._slot]
        return HarmonicMap(uv, side_length=side_len, **dom)


class _LaplacianValues(torch.autograd.Function):
    """Flat cotangents ``(3 nf,)`` -> values of the Laplacian's pattern (kernel sums)."""

    @staticmethod
    def forward(ctx, cot, lap, nnz):
        ctx.lap, ctx.ncot = lap, len(cot)
        c = np.ascontiguousarray(cot.detach().numpy())
        return torch.from_numpy(patch_kernels.laplacian_values(c, *lap, nnz))

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        gcot = patch_kernels.laplacian_values_backward(
            *ctx.lap, np.ascontiguousarray(g.numpy()), ctx.ncot
        )
        return torch.from_numpy(gcot), None, None


class _BoundaryRhs(torch.autograd.Function):
    """Flat cotangents ``(3 nf,)`` and boundary uv ``(nb, 2)`` -> ``-L_IB u_B (n, 2)``."""

    @staticmethod
    def forward(ctx, cot, uv_b, rhs, n):
        c = np.ascontiguousarray(cot.detach().numpy())
        u = np.ascontiguousarray(uv_b.detach().numpy())
        ctx.arrays = (c, u, *rhs)
        return torch.from_numpy(patch_kernels.boundary_rhs(c, u, *rhs, n))

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        gcot, guv = patch_kernels.boundary_rhs_backward(
            *ctx.arrays, np.ascontiguousarray(g.numpy())
        )
        return torch.from_numpy(gcot), torch.from_numpy(guv), None, None
