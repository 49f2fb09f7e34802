"""The per-patch submeshes of an overlay and their harmonic maps onto rectangles (paper, Section 5.1).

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

Patches are separated by the edges whose two faces carry different labels (and by the overlay's own
boundary edges). An overlay vertex gets one *copy* per patch it touches, so the overlay falls apart
into one submesh per patch. Copies are numbered patch by patch, and inside a patch by overlay
vertex index; :attr:`PatchSystem.copy_vertex` and :attr:`PatchSystem.copy_patch` map them back.

Every patch must be a disk (one connected piece, one boundary loop, Euler characteristic 1) whose
boundary loop, oriented with the patch on the left, passes through exactly 4 corners. Anything else
raises :class:`~layoutopt.errors.EmbeddingError` naming the patch: the design supports quad patches
only (paper, Section 5.1; Appendix B for the general case), and an invalid patch means an invalid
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

1. The boundary loop splits at the corners into 4 *sides*. Side 0 starts at the patch's corner with
   the smallest overlay vertex index, which maps to ``(0, 0)``; sides 0..3 map counter-clockwise
   onto the bottom, right, top and left edges of the rectangle ``[0, W] x [0, H]``. ``W`` is the
   mean 3D length of sides 0 and 2, ``H`` that of sides 1 and 3, each clamped from below to
   ``min_side`` (Section 6, "Patch Validity"; 0.02 on unit-area surfaces, as in the reference implementation) with a
   plain ``torch.clamp``: the energy stays continuous and the gradient of a clamped dimension is
   zero (the uv of the patch still pushes its boundary outward, since a too-large rectangle
   stretches the patch).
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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from layoutopt.energy.sparse_solve import SparsePattern, sparse_solve
from layoutopt.errors import EmbeddingError, SingularMatrixError

#: A face is degenerate when twice its area is at most this times its squared longest edge.
DEGENERATE_TOL = 1e-12

# Rectangle corner k (counter-clockwise from (0, 0)) in units of (W, H), and the direction of side
# k from corner k to corner k + 1.
_CORNER_UV = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
_SIDE_DIR = np.roll(_CORNER_UV, -1, axis=0) - _CORNER_UV


@dataclass
class HarmonicMap:
    """Result of :meth:`PatchSystem.harmonic_map` (all tensors differentiable in ``X``).

    Attributes
    ----------
    uv : (nc, 2) float64 tensor
        uv of every vertex copy, in its patch's rectangle.
    W, H : (P,) float64 tensor
        Rectangle dimensions after clamping to ``min_side``.
    W_raw, H_raw : (P,) float64 tensor
        Means of the embedded lengths of opposite sides before clamping.
    side_length : (P, 4) float64 tensor
        Embedded 3D length of each side, in side order.
    """

    uv: torch.Tensor
    W: torch.Tensor
    H: torch.Tensor
    W_raw: torch.Tensor
    H_raw: torch.Tensor
    side_length: torch.Tensor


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

    Raises
    ------
    EmbeddingError
        A face whose three vertices coincide (nothing finite can be computed for it).
    """
    P = X[torch.as_tensor(F)]  # (nf, 3, 3)
    a = torch.roll(P, -1, dims=1) - P  # corner k -> k + 1
    b = torch.roll(P, 1, dims=1) - P  # corner k -> k - 1
    dots = (a * b).sum(-1)
    A2 = safe_norm(torch.linalg.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]))
    lmax2 = (a * a).sum(-1).max(dim=1).values
    if bool((lmax2 == 0).any()):
        f = int(torch.nonzero(lmax2 == 0)[0, 0])
        raise EmbeddingError(f"overlay face {f} has three coincident vertices")
    floor = DEGENERATE_TOL * lmax2
    degenerate = (A2 <= floor).detach().numpy()
    A2 = torch.maximum(A2, floor)
    return FaceGeometry(A2, dots, dots / A2[:, None], degenerate)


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

    Raises
    ------
    EmbeddingError
        Inconsistent orientation, a patch that is empty, split, not a disk, or (with
        ``corner_mask``) does not have exactly 4 corners on its boundary.

    Attributes
    ----------
    num_patches : int
    copy_vertex, copy_patch : (nc,) int64 arrays
        Overlay vertex and patch of each vertex copy.
    face_copies : (nf, 3) int64 array
        ``Fo`` in copy indices.
    is_boundary_copy : (nc,) bool array
    corners : (P, 4) int64 array
        Corner copies of each patch in side order (``corners[p, 0]`` maps to ``(0, 0)``); only with
        ``corner_mask``.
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

    def __init__(
        self,
        Fo: np.ndarray,
        patch_of_face: np.ndarray,
        corner_mask: np.ndarray | None = None,
        num_vertices: int | None = None,
        num_patches: int | None = None,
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

        # One copy per (patch, vertex): sorting the keys numbers copies patch by patch.
        key = label[:, None] * nv + Fo
        ukey, inv = np.unique(key.ravel(), return_inverse=True)
        self.copy_vertex = ukey % nv
        self.copy_patch = ukey // nv
        self.face_copies = inv.reshape(-1, 3).astype(np.int64)
        nc = len(ukey)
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
            self._build_sides(corner_mask)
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
        fc, label, P = self.face_copies, self.face_patch, self.num_patches
        nc = len(self.copy_vertex)
        he_from = fc.ravel()
        he_to = np.roll(fc, -1, axis=1).ravel()
        code = he_from * nc + he_to
        order = np.argsort(code, kind="stable")
        scode = code[order]
        dup = np.flatnonzero(np.diff(scode) == 0)
        if len(dup):
            h = order[dup[0]]
            a, b = self.copy_vertex[he_from[h]], self.copy_vertex[he_to[h]]
            raise EmbeddingError(
                f"patch {label[h // 3]}: overlay faces are not consistently oriented (or "
                f"non-manifold) at edge ({a}, {b})"
            )
        # Twin of each half-edge inside the same patch (copies are patch-local, so codes are too).
        pos = np.searchsorted(scode, he_to * nc + he_from)
        pos = np.minimum(pos, len(scode) - 1)
        has_twin = scode[pos] == he_to * nc + he_from
        twin = np.where(has_twin, order[pos], -1)

        inner = np.flatnonzero(has_twin)
        nf = len(fc)
        adj = coo_matrix((np.ones(len(inner)), (inner // 3, twin[inner] // 3)), shape=(nf, nf))
        _, comp = connected_components(adj, directed=False)
        comp_patch = np.zeros(comp.max() + 1, np.int64)
        comp_patch[comp] = label
        pieces = np.bincount(comp_patch, minlength=P)
        if (pieces > 1).any():
            bad = np.flatnonzero(pieces > 1)
            self._fail(bad[0], f"is split into {pieces[bad[0]]} disconnected pieces", len(bad))

        bnd = np.flatnonzero(~has_twin)
        bfrom, bto = he_from[bnd], he_to[bnd]
        out_deg = np.bincount(bfrom, minlength=nc)
        in_deg = np.bincount(bto, minlength=nc)
        pinch = (out_deg > 1) | (in_deg > 1)
        if pinch.any():
            c = np.flatnonzero(pinch)
            ps = np.unique(self.copy_patch[c])
            self._fail(
                self.copy_patch[c[0]],
                "is not a disk: its boundary touches itself at overlay vertex "
                f"{self.copy_vertex[c[0]]}",
                len(ps),
            )
        # A boundary half-edge's successor starts where it ends (unique by the pinch check).
        start_of = -np.ones(nc, np.int64)
        start_of[bfrom] = np.arange(len(bnd))
        succ = start_of[bto]
        nb = len(bnd)
        if nb:
            g = coo_matrix((np.ones(nb), (np.arange(nb), succ)), shape=(nb, nb))
            _, loop = connected_components(g, directed=False)
            loop_patch = np.zeros(loop.max() + 1, np.int64)
            loop_patch[loop] = label[bnd // 3]
            loops = np.bincount(loop_patch, minlength=P)
        else:
            loops = np.zeros(P, np.int64)
        nV = np.bincount(self.copy_patch, minlength=P)
        nF = np.bincount(label, minlength=P)
        nH = 3 * nF
        nB = np.bincount(label[bnd // 3], minlength=P)
        chi = nV - (nH + nB) // 2 + nF
        bad = np.flatnonzero((loops != 1) | (chi != 1))
        if len(bad):
            p = bad[0]
            self._fail(
                p,
                f"is not a disk: Euler characteristic {chi[p]}, {loops[p]} boundary loops",
                len(bad),
            )
        self._bnd_from, self._bnd_to, self._bnd_succ = bfrom, bto, succ

    def _build_sides(self, corner_mask: np.ndarray) -> None:
        """Split each boundary loop at its 4 corners into sides, ordered along the loop."""
        P = self.num_patches
        bfrom, bto, succ = self._bnd_from, self._bnd_to, self._bnd_succ
        nb = len(bfrom)
        head = corner_mask[self.copy_vertex[bfrom]]  # half-edges leaving a corner start a side
        bpatch = self.copy_patch[bfrom]
        ncorner = np.bincount(bpatch[head], minlength=P)
        if (ncorner != 4).any():
            bad = np.flatnonzero(ncorner != 4)
            self._fail(
                bad[0],
                f"has {ncorner[bad[0]]} corners on its boundary, expected 4 (only quad patches "
                "are supported)",
                len(bad),
            )
        # Rank along each side by pointer jumping (Wyllie): parent -> predecessor until a head.
        pred = np.empty(nb, np.int64)
        pred[succ] = np.arange(nb)
        parent = np.where(head, np.arange(nb), pred)
        rank = (~head).astype(np.int64)
        while True:
            grand = parent[parent]
            rank = rank + rank[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
        # rank[head] stays 0, so the last update of an already converged parent adds nothing.
        side_head = parent
        # Order the 4 heads of a patch along its loop, starting at its smallest-index corner
        # (copies are sorted by vertex inside a patch, so the smallest copy).
        heads = np.flatnonzero(head)
        tails = np.flatnonzero(head[succ])
        next_head = np.empty(nb, np.int64)
        next_head[side_head[tails]] = succ[tails]
        heads = heads[np.lexsort((bfrom[heads], bpatch[heads]))]
        first = heads[::4]  # 4 heads per patch, patches in order
        side_seq = np.empty((P, 4), np.int64)
        side_seq[:, 0] = first
        for k in range(1, 4):
            side_seq[:, k] = next_head[side_seq[:, k - 1]]
        side_index = np.empty(nb, np.int64)
        side_index[side_seq.ravel()] = np.arange(4 * P)
        side = side_index[side_head]  # global side id 4 p + k of every boundary half-edge
        order = np.lexsort((rank, side))
        self.corners = bfrom[side_seq]
        self.side_faces = self._find_side_faces(bfrom, bto, side)
        # Boundary half-edges (and so boundary copies, one per half-edge start) in side order.
        self._bnd_from, self._bnd_to = bfrom[order], bto[order]
        self._bnd_side, self._bnd_rank = side[order], rank[order]
        self._max_side_len = int(self._bnd_rank.max()) + 1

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
        # Weight m = 3 f + k (corner k) couples the ends of the opposite edge.
        fc = self.face_copies
        i = np.roll(fc, -1, axis=1).ravel()
        j = np.roll(fc, -2, axis=1).ravel()
        si, sj = slot[i], slot[j]
        ii, jj = si < n_int, sj < n_int
        m = np.arange(len(i))
        both = ii & jj
        rows = np.concatenate([si[both], sj[both], si[ii], sj[jj]])
        cols = np.concatenate([sj[both], si[both], si[ii], sj[jj]])
        widx = np.concatenate([m[both], m[both], m[ii], m[jj]])
        sign = np.concatenate([-np.ones(2 * both.sum()), np.ones(ii.sum() + jj.sum())])
        entry_key, entry = np.unique(rows * max(n_int, 1) + cols, return_inverse=True)
        self.pattern = SparsePattern(entry_key // max(n_int, 1), entry_key % max(n_int, 1), n_int)
        self._lap_entry = torch.from_numpy(entry.ravel())
        self._lap_w = torch.from_numpy(widx)
        self._lap_sign = torch.from_numpy(sign)
        # -L_IB u_B: an interior end gains w times the boundary end's value.
        ib = ii & ~jj
        jb = jj & ~ii
        self._rhs_row = torch.from_numpy(np.concatenate([si[ib], sj[jb]]))
        self._rhs_w = torch.from_numpy(np.concatenate([m[ib], m[jb]]))
        self._rhs_bnd = torch.from_numpy(np.concatenate([sj[ib], si[jb]]) - n_int)

    # ------------------------------------------------------------------ evaluation
    def side_chains(self) -> list[list[np.ndarray]]:
        """Per patch, its 4 sides as ``(k, 2)`` arrays of overlay vertex pairs along the loop."""
        if self.corners is None:
            raise EmbeddingError("PatchSystem was built without corner_mask: no sides")
        v_from = self.copy_vertex[self._bnd_from]
        v_to = self.copy_vertex[self._bnd_to]
        cuts = np.searchsorted(self._bnd_side, np.arange(1, 4 * self.num_patches))
        chains = np.split(np.stack([v_from, v_to], 1), cuts)
        return [chains[4 * p : 4 * p + 4] for p in range(self.num_patches)]

    def laplacian_values(self, cot: torch.Tensor) -> torch.Tensor:
        """``(nnz,)`` values of the interior cotangent Laplacian ``L_II`` on :attr:`pattern`.

        ``L[i, j] = -(cot a + cot b) / 2`` over the two corners opposite edge ``ij`` inside the
        patch, ``L[i, i] = -sum_j L[i, j]`` (positive semidefinite convention).
        """
        w = 0.5 * cot.reshape(-1)
        vals = torch.zeros(self.pattern.nnz, dtype=w.dtype)
        return vals.index_add(0, self._lap_entry, self._lap_sign * w[self._lap_w])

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
        """Rectangle dimensions and harmonic uv of every vertex copy (Section 5.1).

        Parameters
        ----------
        X : (nv, 3) float64 tensor
            Overlay vertex positions.
        min_side : float
            Lower clamp of ``W`` and ``H``.
        geometry : FaceGeometry or None
            :func:`face_geometry` of ``X`` when the caller already has it.
        weights : {"cotangent", "uniform"}
            Laplacian edge weights. ``"uniform"`` (every edge weight 1, Tutte's embedding) gives
            a map that is bijective onto the convex rectangle whatever the triangle shapes
            (Floater 2003); quad extraction falls back to it where the cotangent map flips.

        Returns
        -------
        HarmonicMap
            uv of every vertex copy (index with :attr:`face_copies` for per-face uv), ``W``,
            ``H``, their unclamped values and the side lengths.
        """
        if self.corners is None:
            raise EmbeddingError("PatchSystem was built without corner_mask: no rectangle map")
        X = self.check_positions(X)
        P = self.num_patches
        geo = face_geometry(X, self._Fo_t) if geometry is None else geometry
        v_from = torch.from_numpy(self.copy_vertex[self._bnd_from])
        v_to = torch.from_numpy(self.copy_vertex[self._bnd_to])
        side = torch.from_numpy(self._bnd_side)
        rank = torch.from_numpy(self._bnd_rank)
        lb = safe_norm(X[v_to] - X[v_from])
        # Arc length before each half-edge within its side: a padded per-side cumulative sum.
        grid = torch.zeros(4 * P, self._max_side_len, dtype=X.dtype).index_put((side, rank), lb)
        csum = torch.cumsum(grid, dim=1)
        side_len = csum[:, -1]
        # A side of zero length (coincident corners) has all its points at t = 0.
        safe_len = torch.where(side_len > 0, side_len, torch.ones_like(side_len))
        t = (csum[side, rank] - lb) / safe_len[side]
        L = side_len.reshape(P, 4)
        W_raw = 0.5 * (L[:, 0] + L[:, 2])
        H_raw = 0.5 * (L[:, 1] + L[:, 3])
        W = torch.clamp(W_raw, min=min_side)
        H = torch.clamp(H_raw, min=min_side)
        k = self._bnd_side % 4
        base = torch.from_numpy(_CORNER_UV[k]) + torch.from_numpy(_SIDE_DIR[k]) * t[:, None]
        dims = torch.stack([W, H], 1)[torch.from_numpy(self._bnd_side // 4)]
        uv_b = base * dims

        if weights not in ("cotangent", "uniform"):
            raise ValueError(f"weights must be 'cotangent' or 'uniform', got {weights!r}")
        cot = geo.cot if weights == "cotangent" else torch.ones_like(geo.cot)
        lap = self.laplacian_values(cot)
        w = 0.5 * cot.reshape(-1)
        rhs = torch.zeros(self.pattern.n, 2, dtype=X.dtype).index_add(
            0, self._rhs_row, w[self._rhs_w, None] * uv_b[self._rhs_bnd]
        )
        uv_i = self.solve_interior(lap, rhs)
        uv = torch.cat([uv_i, uv_b])[self._slot]
        return HarmonicMap(uv, W, H, W_raw, H_raw, L)


def singular_values(
    X: torch.Tensor,
    F: np.ndarray | torch.Tensor,
    uv: torch.Tensor,
    double_area: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Signed singular values of the affine maps from 3D triangles to uv triangles.

    Parameters
    ----------
    X : (nv, 3) float64 tensor
        Vertex positions.
    F : (nf, 3) int array or tensor
        Faces (vertex indices into ``X``).
    uv : (nf, 3, 2) float64 tensor
        uv of each face corner.
    double_area : (nf,) float64 tensor or None
        Twice the face areas as :func:`face_geometry` computes them (floored for degenerate
        faces), if already at hand.

    Returns
    -------
    s_max, s_min : (nf,) float64 tensors
        ``s_max = |z| + |w| >= 0`` and ``s_min = |z| - |w|``, negative for orientation-reversing
        maps, where ``J = z + w conj`` in complex notation; ``det J = s_max s_min``.
    """
    A2 = face_geometry(X, F).double_area if double_area is None else double_area
    P = X[torch.as_tensor(F)]
    # Frame x axis along the face's longest edge, so that it never has zero length; rolling the
    # corners keeps the orientation.
    edge2 = ((torch.roll(P, -1, dims=1) - P) ** 2).sum(-1)
    k0 = torch.argmax(edge2.detach(), dim=1)
    idx = (k0[:, None] + torch.arange(3)[None, :]) % 3
    P = torch.take_along_dim(P, idx[:, :, None], dim=1)
    Q = torch.take_along_dim(uv, idx[:, :, None], dim=1)
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    q1, q2 = Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]
    l2 = (e1 * e1).sum(-1)
    l = torch.sqrt(l2)
    g12 = (e1 * e2).sum(-1)
    # In the frame (e1 / l, n x e1 / l): e1 = (l, 0), e2 = (g12 / l, A2 / l); J = Q M^-1.
    J0 = q1 / l[:, None]
    J1 = (l2[:, None] * q2 - g12[:, None] * q1) / (l * A2)[:, None]
    a, c = J0[:, 0], J0[:, 1]
    b, d = J1[:, 0], J1[:, 1]
    z = 0.5 * safe_norm(torch.stack([a + d, c - b], -1))
    w = 0.5 * safe_norm(torch.stack([a - d, c + b], -1))
    return z + w, z - w
