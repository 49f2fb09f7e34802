"""Harmonic maps of the patches onto their integer grids (paper, Section 5.1 and 7.5).

The energy's harmonic map (:meth:`~layoutopt.energy.patch_system.PatchSystem.harmonic_map`:
arc-length boundary on each side, cotangent Laplacian inside) maps each patch onto its ``W x H``
rectangle. Scaled to ``[0, n] x [0, m]`` (the map is linear in its boundary values, so this is
the harmonic map onto that rectangle exactly) and turned so that its corner 0 is the layout's
corner 0 of the patch, it gives every point of a patch grid coordinates: quad extraction reads
the integer points of it, the map between surfaces its unit square (``n = m = 1``). A cotangent
map can flip triangles where the overlay has obtuse slivers; such patches use the uniform-weight
(Tutte) map instead, which is bijective onto the convex rectangle (Floater 2003).

:class:`GridDomains` goes the other way: it fixes each patch's rectangle to its grid of square
cells, for the energy of a second, quantized optimization stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import EmbeddingError
from layoutopt.overlay.record import NODE, Overlay

#: A uv triangle is flipped when twice its signed area (in grid units) is below ``-FLIP_TOL``.
FLIP_TOL = 1e-12


def patch_grid_maps(
    system: PatchSystem,
    ov: Overlay,
    nm: np.ndarray,
    turn: np.ndarray,
    side_knots: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """uv of every vertex copy on its patch's grid (:func:`_grid_uv`; the unit square when ``nm``
    is all ones): the cotangent map, or the uniform-weight one for the patches where the
    cotangent map flips triangles; ``side_knots``: :meth:`PatchSystem.harmonic_map`'s.

    Returns
    -------
    uv : (nc, 2) float64
    flipped : (k,) int64
        Faces the cotangent map flips.
    fallback : (f,) int64
        Patches mapped with uniform weights.
    """
    X = torch.from_numpy(np.ascontiguousarray(ov.V, dtype=np.float64))
    uv = _grid_uv(system, system.harmonic_map(X, side_knots=side_knots), nm, turn)
    flipped = _flipped_faces(system, uv)
    fallback = np.unique(system.face_patch[flipped])
    if len(fallback):
        uniform = system.harmonic_map(X, weights="uniform", side_knots=side_knots)
        uniform = _grid_uv(system, uniform, nm, turn)
        redo = np.isin(system.copy_patch, fallback)
        uv[redo] = uniform[redo]
        still = _flipped_faces(system, uv)
        if len(still):
            p = int(system.face_patch[still[0]])
            raise EmbeddingError(
                f"patch {p}: {int((system.face_patch[still] == p).sum())} uv triangles flip even "
                f"with uniform weights"
            )
    return uv, flipped, fallback


def patch_corner_nodes(layout) -> np.ndarray:
    """(P, 4) corner node at the start of each side, in ``Layout.patch_sides`` order."""
    return np.array(layout.patch_corners, dtype=np.int64).reshape(-1, 4)


def patch_turns(layout, system: PatchSystem, ov: Overlay) -> np.ndarray:
    """(P,) ``r`` such that the patch system's corner ``k`` is the layout's corner ``k + r``.

    The patch system starts each patch at its corner of smallest overlay index; both go
    counter-clockwise, so they differ by a rotation.
    """
    sys_nodes = ov.vref[system.copy_vertex[system.corners]]
    lay_nodes = patch_corner_nodes(layout)
    turn = np.full(layout.num_patches, -1, dtype=np.int64)
    for r in range(3, -1, -1):
        turn[(sys_nodes == np.roll(lay_nodes, -r, axis=1)).all(axis=1)] = r
    if (turn < 0).any():
        p = int(np.flatnonzero(turn < 0)[0])
        raise EmbeddingError(
            f"patch {p}: overlay corners {sys_nodes[p].tolist()} are not the layout's "
            f"{lay_nodes[p].tolist()} in cyclic order"
        )
    return turn


def tjunction_knots(
    layout,
    system: PatchSystem,
    ov: Overlay,
    side_counts: list[list[list[int]]],
    turn: np.ndarray,
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """``{system side: (ranks, g)}`` for :meth:`PatchSystem.harmonic_map`: on every side with
    T-junctions, the ranks of the boundary half-edges that start at them and their grid
    fractions (quads of the arcs before them over the side's quads).

    Parameters
    ----------
    layout : Layout
    system : PatchSystem
    ov : Overlay
    side_counts : list of list of list of int
        Per patch and layout side the quads of each arc along it
        (:func:`~layoutopt.quads.sizes.side_arc_counts`).
    turn : (P,) int64
        :func:`patch_turns`: system side ``k`` of patch ``p`` is layout side
        ``(k + turn[p]) % 4``; both run counter-clockwise from their first corner, so the
        T-junctions come in the same order.
    """
    patch_of = np.full(len(ov.V), -1, dtype=np.int64)  # per overlay vertex: bar patch
    nodes = np.flatnonzero(ov.vkind == NODE)
    tj = nodes[layout.tjunction_patch[ov.vref[nodes]] >= 0]
    patch_of[tj] = layout.tjunction_patch[ov.vref[tj]]
    chains = system.side_chains()
    out = {}
    for p in np.unique(patch_of[tj]).tolist():
        for s, chain in enumerate(chains[p]):
            ranks = np.flatnonzero(patch_of[chain[:, 0]] == p)
            if not len(ranks):
                continue
            counts = np.asarray(side_counts[p][(s + int(turn[p])) % 4], dtype=np.float64)
            out[int(system.side_ptr[p]) + s] = (ranks, np.cumsum(counts)[:-1] / counts.sum())
    return out


def _grid_uv(system: PatchSystem, hm, nm: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """(nc, 2) uv of every vertex copy in its patch's ``[0, n] x [0, m]``, layout corner 0 at the
    origin and side 0 along the u axis."""
    p = system.copy_patch
    r = turn[p]
    n, m = nm[p, 0].astype(np.float64), nm[p, 1].astype(np.float64)
    # The patch system's rectangle is n wide when its side 0 is a layout side 0 or 2.
    N = np.where(r % 2 == 0, n, m)
    M = np.where(r % 2 == 0, m, n)
    uv = hm.uv.detach().numpy()
    u = uv[:, 0] / hm.W.detach().numpy()[p] * N
    v = uv[:, 1] / hm.H.detach().numpy()[p] * M
    # Rotate system corner k onto layout corner k + r (orientation preserving).
    out = np.empty((len(p), 2))
    for k, (a, b) in enumerate(((u, v), (n - v, u), (n - u, m - v), (v, m - u))):
        sel = r == k
        out[sel, 0], out[sel, 1] = a[sel], b[sel]
    return out


def double_areas(system: PatchSystem, uv: np.ndarray) -> np.ndarray:
    """(nf,) twice the signed uv area of every patch-system face (positive counter-clockwise).

    Parameters
    ----------
    system : PatchSystem
    uv : (nc, 2) float64
        uv of every vertex copy.
    """
    T = uv[system.face_copies]
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


def _flipped_faces(system: PatchSystem, uv: np.ndarray) -> np.ndarray:
    return np.flatnonzero(double_areas(system, uv) < -FLIP_TOL)


@dataclass(frozen=True)
class GridDomains:
    """Fixed rectangles for the patches of a quad layout: ``n_p x m_p`` square cells of side
    ``cell_p`` (the quantized problem; the paper's Section 5 leaves the domain's shape to the
    application, here the quad grid chooses it).

    Attributes
    ----------
    patch_size : (P, 2) int64
        ``(n, m)`` per patch in the layout's side order (``n`` along sides 0 and 2).
    cell : (P,) float64
        Side of the square cells of each patch.
    blend : float
        The rectangles are ``blend`` of these plus ``1 - blend`` of the free ones of Section 5.1
        (averaged opposite sides), in ``[0, 1]``.
    side_counts : list of list of list of int, optional
        For a layout with T-junctions, per patch and side the quads of each arc along it
        (:func:`~layoutopt.quads.sizes.side_arc_counts`): each side is then parametrized arc by
        arc, every T-junction at its grid index (:meth:`knots`), so the energy pulls it there.
    """

    patch_size: np.ndarray
    cell: np.ndarray
    blend: float = 1.0
    side_counts: list | None = None

    def __post_init__(self):
        if not 0.0 <= self.blend <= 1.0:
            raise ValueError(f"blend must be in [0, 1], got {self.blend}")

    def dims(self, layout, system: PatchSystem, ov: Overlay) -> tuple[torch.Tensor, float]:
        """``((P, 2) rectangle dimensions in ``system``'s corner order, blend)`` for
        :meth:`~layoutopt.energy.patch_system.PatchSystem.harmonic_map`."""
        turn = patch_turns(layout, system, ov)
        wh = self.patch_size * self.cell[:, None]
        # The system's side 0 is a layout side 1 or 3 when the turn is odd.
        odd = turn % 2 == 1
        wh[odd] = wh[odd][:, ::-1]
        return torch.from_numpy(np.ascontiguousarray(wh, dtype=np.float64)), self.blend

    def knots(self, layout, system: PatchSystem, ov: Overlay) -> dict | None:
        """:func:`tjunction_knots` of :attr:`side_counts` for
        :meth:`~layoutopt.energy.patch_system.PatchSystem.harmonic_map`; ``None`` without
        T-junctions.

        Raises
        ------
        EmbeddingError
            ``layout`` has T-junctions and :attr:`side_counts` is not given.
        """
        if not layout.tjunctions:
            return None
        if self.side_counts is None:
            raise EmbeddingError("grid domains of a layout with T-junctions need side_counts")
        return tjunction_knots(
            layout, system, ov, self.side_counts, patch_turns(layout, system, ov)
        )
