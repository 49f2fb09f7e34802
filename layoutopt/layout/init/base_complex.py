"""The base complex of a quad mesh as a quad layout.

Every separatrix (:mod:`~layoutopt.layout.init.separatrices`) runs on, crossing the others,
until it reaches an irregular vertex or an edge that is already traced (the same line traced from
its other end). Corners are the irregular vertices and the crossings (valence 4); every cell is an
``n x m`` grid with its four corners at layout corners, so the cells are the quad patches of a
layout (the paper's initial layouts are "derived from a given quad mesh", Section 7, and its quad
extraction sizes each dual loop, Section 7.5). On fine meshes whose irregular vertices are not
aligned the separatrices wrap around the surface and nearly every quad becomes its own patch;
such a *degenerate* base complex is refused with its counts.

A quad grid on a torus has no irregular vertex and no separatrix at all;
:func:`layout_from_quad_mesh` then cuts it along two straight edge loops in each direction (see
:func:`~layoutopt.layout.init.separatrices.torus_seeds`: one loop per direction through vertex 0
would leave a single patch whose boundary passes vertex 0 four times, which
:class:`~layoutopt.layout.layout.Layout` refuses).

:class:`QuadLayout`, the layout with each patch's grid of input quads, is also what
:func:`~layoutopt.layout.init.motorcycle.layout_from_motorcycle` returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.init.separatrices import (
    CellError,
    cage_nodes,
    cut_cells,
    find_nodes,
    irregular_outgoing,
    patch_polygons,
    refuse_valence_two,
    torus_seeds,
    trace,
    trace_arcs,
)
from layoutopt.layout.quadmesh import QuadMesh

#: Default of ``max_patches_per_irregular``: a base complex with more patches than this many
#: per irregular vertex is refused as degenerate.
MAX_PATCHES_PER_IRREGULAR = 20.0


@dataclass
class QuadLayout:
    """A quad layout read from a quad mesh, as a polygon cage plus the grid of every patch.

    Patch ``p`` is ``polygons[p]``; its corner 0 is ``polygons[p][0]`` and its sides, in the
    order :class:`~layoutopt.layout.layout.Layout` lists them (``Layout.patches[p][k]``), run
    counter-clockwise: side ``k`` from corner ``k`` to corner ``k + 1``. ``patch_size[p] = (n, m)``
    counts quads: ``n`` edges along sides 0 and 2, ``m`` along sides 1 and 3.
    ``patch_quads[p][i, j]`` is the input quad in column ``i`` (``0 .. n - 1``, counted along side
    0 from corner 0) and row ``j`` (``0 .. m - 1``, counted from side 0 towards side 2).

    Attributes
    ----------
    Vc : (k, 3) float64
        Node positions in the quad mesh's coordinates: the corners first (nodes ``0 .. c - 1``,
        in ascending quad-vertex id), then the arc samples.
    polygons : list of list of int
        One polygon per patch, counter-clockwise like the quads, starting at corner 0; valid input
        of ``Layout(len(Vc), polygons)``.
    node_vertex : (k,) int64
        Quad-mesh vertex of each node; ``-1`` for the midpoint inserted on an arc of one edge
        (every arc keeps at least one sample so that it can bend).
    patch_corners : (P, 4) int64
        Node ids of each patch's corners, counter-clockwise from corner 0.
    patch_size : (P, 2) int64
        ``(n, m)`` per patch, see above.
    patch_quads : list of (n, m) int64 arrays
        The quads of each patch, see above.
    quad_patch : (num_quads,) int64
        Patch of each input quad.
    irregular_valence : dict
        ``{valence: count}`` of the quad mesh's irregular vertices.
    counts : dict
        ``quads``, ``quad_vertices``, ``genus``, ``irregular``, ``corners``, ``arcs``,
        ``samples``, ``patches`` and ``longest_separatrix`` (edges of the longest traced
        separatrix or cut loop); from a motorcycle graph its counts
        (:class:`MotorcycleGraph`) with ``corners``, ``samples`` and ``quad_vertices``.
    patch_pieces : list of list of (int, int, int)
        Per patch its boundary counter-clockwise from corner 0 as ``(node, node, quads)``
        pieces between consecutive nodes on it: the four sides, or with T-junctions their
        parts.
    tjunctions : dict of int to int
        ``{node: patch}``: the T-junctions and the patch on whose side each lies
        (``Layout(len(Vc), polygons, tjunctions=tjunctions)``); empty for a base complex.
    """

    Vc: np.ndarray
    polygons: list[list[int]]
    node_vertex: np.ndarray
    patch_corners: np.ndarray
    patch_size: np.ndarray
    patch_quads: list[np.ndarray]
    quad_patch: np.ndarray
    irregular_valence: dict[int, int]
    counts: dict[str, int]
    patch_pieces: list[list[tuple[int, int, int]]]
    tjunctions: dict[int, int] = field(default_factory=dict)


def layout_from_quad_mesh(
    V: np.ndarray,
    Q: np.ndarray | list[list[int]],
    spacing: float | None = None,
    max_patches_per_irregular: float | None = MAX_PATCHES_PER_IRREGULAR,
    name: str = "quad mesh",
) -> QuadLayout:
    """The base complex of a closed pure-quad mesh as a quad layout (see the module docstring).

    Parameters
    ----------
    V : (n, 3) array of float
        Quad-mesh vertices.
    Q : (m, 4) array of int
        Quads, counter-clockwise seen from outside (see
        :class:`~layoutopt.layout.quadmesh.QuadMesh`).
    spacing : float, optional
        Arc-sample spacing (arc length in the units of ``V``): of an arc's intermediate quad
        vertices those nearest to ``round(length / spacing)`` evenly spaced points are kept,
        at least one per arc. ``None`` keeps them all.
    max_patches_per_irregular : float, optional
        Refuse base complexes with more patches than this per irregular vertex; ``None``
        accepts any.
    name : str
        Shown in error messages.

    Returns
    -------
    QuadLayout

    Raises
    ------
    MeshError
        The quads do not form a closed, connected, oriented manifold quad mesh.
    LayoutError
        A vertex of valence 2 (it would be an arc sample, not a corner), a cell that is not a
        rectangular grid, or a degenerate base complex; the message gives the counts.

    Examples
    --------
    >>> from layoutopt.layout import Layout
    >>> from layoutopt.surface.shapes import cube_grid
    >>> L, ids = cube_grid(4)
    >>> Q = np.concatenate([np.stack([s[:-1, :-1], s[1:, :-1], s[1:, 1:], s[:-1, 1:]], -1)
    ...                     .reshape(-1, 4) for s in ids])
    >>> ql = layout_from_quad_mesh(L, Q)
    >>> Layout(len(ql.Vc), ql.polygons).num_patches, ql.patch_size[0].tolist()
    (6, [4, 4])
    """
    qm = QuadMesh(V, Q, name=name)
    refuse_valence_two(qm)
    if len(qm.irregular):
        he_sep, longest = trace(qm, irregular_outgoing(qm), stop_on_trail=False)
    else:
        he_sep, longest = trace(qm, torus_seeds(qm), stop_on_trail=False)
    is_node = find_nodes(qm, he_sep)

    def degenerate(why: str, cells: int) -> LayoutError:
        return LayoutError(
            f"{name}: base complex is degenerate: {why} ({cells} cells for "
            f"{len(qm.irregular)} irregular vertices, separatrices up to {longest} edges)"
        )

    try:
        cells = cut_cells(qm, he_sep)
    except CellError as exc:
        raise degenerate(str(exc), exc.num_cells) from None
    P = len(cells.size)
    if max_patches_per_irregular is not None and P > max_patches_per_irregular * max(
        1, len(qm.irregular)
    ):
        raise degenerate(f"more than {max_patches_per_irregular:g} patches per irregular vertex", P)
    arcs, he_arc, he_sign = trace_arcs(qm, he_sep, is_node)
    # In the base complex every node on a cell's boundary is one of its corners (separatrices
    # only cross or end at irregular vertices), so each side is a single arc.
    side_heads = cells.boundary_flat[cells.side_offsets]
    on_side = is_node[qm.he_tip[cells.boundary_flat]] & (cells.turn[cells.boundary_flat] != 1)
    if on_side.any():
        v = int(qm.he_tip[cells.boundary_flat[np.flatnonzero(on_side)[0]]])
        raise degenerate(f"vertex {v} is a T-junction on a cell side", P)
    side_arc = he_arc[side_heads].reshape(-1, 4)
    side_sign = he_sign[side_heads].reshape(-1, 4)
    Vc, node_vertex, arc_nodes, num_corners = cage_nodes(qm, arcs, is_node, spacing)
    polygons = patch_polygons(
        arc_nodes, [list(zip(a, s)) for a, s in zip(side_arc.tolist(), side_sign.tolist())]
    )
    corner_of_vertex = np.full(qm.num_vertices, -1, dtype=np.int64)
    corner_of_vertex[node_vertex[:num_corners]] = np.arange(num_corners)
    patch_corners = corner_of_vertex[qm.he_vertex[side_heads]].reshape(-1, 4)
    pieces = [
        [(int(c[i]), int(c[(i + 1) % 4]), int(nm[i % 2])) for i in range(4)]
        for c, nm in zip(patch_corners, cells.size)
    ]
    counts = {
        "quads": qm.num_quads,
        "quad_vertices": qm.num_vertices,
        "genus": qm.genus,
        "irregular": len(qm.irregular),
        "corners": num_corners,
        "arcs": len(arcs),
        "samples": len(Vc) - num_corners,
        "patches": P,
        "longest_separatrix": longest,
    }
    return QuadLayout(
        Vc=Vc,
        polygons=polygons,
        node_vertex=node_vertex,
        patch_corners=patch_corners,
        patch_size=cells.size,
        patch_quads=cells.grids,
        quad_patch=cells.quad_cell,
        irregular_valence=qm.valence_histogram(),
        counts=counts,
        patch_pieces=pieces,
    )
