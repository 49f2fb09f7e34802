"""The convex polygon each patch's harmonic map goes onto (paper, Section 5.1 for quads, Appendix B
for the other patches).

A patch's boundary loop splits at its ``k`` corners into ``k`` *sides* (:mod:`layoutopt.energy.
patch_system`). Side 0 starts at the patch's corner with the smallest overlay vertex index, which
maps to ``(0, 0)``; the sides map counter-clockwise onto the edges of a convex polygon, side 0
along the u axis:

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

Boundary points are placed by arc length along their side (:meth:`DomainIndex.boundary_uv`).
"""

from __future__ import annotations

import numpy as np
import torch

from layoutopt.errors import EmbeddingError

# Rectangle corner k (counter-clockwise from (0, 0)) in units of (W, H), and the direction of side
# k from corner k to corner k + 1.
_CORNER_UV = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
_SIDE_DIR = np.roll(_CORNER_UV, -1, axis=0) - _CORNER_UV

#: A triangle patch maps onto the triangle of its side lengths when each is at most
#: ``1 - TRIANGLE_MARGIN`` times the sum of the other two (its smallest angle is then above
#: about 6 degrees); otherwise onto the equilateral triangle with the mean side.
TRIANGLE_MARGIN = 0.05


class DomainIndex:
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
        self,
        side_len: torch.Tensor,
        t: torch.Tensor,
        min_side: float,
        fixed: tuple[torch.Tensor, float] | None = None,
    ) -> tuple[torch.Tensor, dict]:
        """uv of every boundary half-edge's start and the domains (the fields of
        :class:`HarmonicMap` other than ``uv`` and ``side_length``).

        ``fixed = (dims, blend)`` (quad layouts only): the rectangles are ``blend dims + (1 -
        blend)`` the free ones, ``dims`` (P, 2) in this system's corner order
        (:class:`~layoutopt.energy.grid_maps.GridDomains`)."""
        P = self.num_patches
        if fixed is not None and not self.all_quads:
            raise EmbeddingError("fixed rectangle domains need a layout of quad patches only")
        if self.all_quads:
            k = self.bnd_local
            W_raw, H_raw, W, H, uv_b, corner = _rectangles(
                side_len.reshape(P, 4), t, k, self.quad_of_row, min_side, fixed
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
    L: torch.Tensor,
    t: torch.Tensor,
    k: np.ndarray,
    rect: np.ndarray,
    min_side: float,
    fixed: tuple[torch.Tensor, float] | None = None,
) -> tuple[torch.Tensor, ...]:
    """Rectangles of quad patches (Section 5.1) and the uv of boundary points on them.

    Parameters
    ----------
    L : (Q, 4) tensor
        Side lengths of the quad patches.
    t, k, rect : (r,) arrays
        Arc-length fraction along its side, side (0..3) and rectangle of every boundary point.
    fixed : ((Q, 2) tensor, float), optional
        Given dimensions and the blend towards them (:meth:`DomainIndex.boundary_uv`).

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
    if fixed is not None:
        dims, blend = fixed
        W = blend * dims[:, 0] + (1.0 - blend) * W
        H = blend * dims[:, 1] + (1.0 - blend) * H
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
