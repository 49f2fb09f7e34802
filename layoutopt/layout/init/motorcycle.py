"""The motorcycle graph of a quad mesh, and its quad layout with T-junctions.

All separatrices (:mod:`~layoutopt.layout.init.separatrices`) advance one edge per round and each
stops at the first vertex that lies on a trail already (its own included). Cells are still
rectangles, far fewer than in the base complex, but a trail ending on another one is a
T-junction: a corner of the two cells on its stem side and a sample on the side of the third.
:func:`layout_from_motorcycle` makes it a layout with T-junctions (paper, Appendix B). A cell
whose boundary passes a vertex twice (*pinched*, e.g. wrapped around a handle) cannot be a
layout patch (a polygon visits each node once); such graphs are refused, with the counts:
splitting the cell would take a cut through it that no trail makes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.init.base_complex import QuadLayout
from layoutopt.layout.init.separatrices import (
    CellError,
    Cells,
    cage_nodes,
    cut_cells,
    find_nodes,
    irregular_outgoing,
    patch_polygons,
    refuse_valence_two,
    trace,
    trace_arcs,
)
from layoutopt.layout.quadmesh import QuadMesh


@dataclass
class MotorcycleGraph:
    """The motorcycle graph of a quad mesh: rectangular patches with T-junctions on their sides.

    Everything is in quad-mesh vertex ids. Patch sides follow the :class:`QuadLayout` convention
    (counter-clockwise, side ``k`` from corner ``k`` to corner ``k + 1``, ``n`` along sides 0
    and 2, ``m`` along 1 and 3, the same ``patch_quads`` indexing).

    Attributes
    ----------
    nodes : (k,) int64
        Graph nodes, ascending: the irregular vertices and the regular vertices where trails meet
        (T-junctions, and crossings where two trails stopped on a third from both sides).
    arcs : list of (l,) int64 arrays
        Trail pieces between nodes, as vertex chains node ... node.
    patch_corners : (P, 4) int64
        Corner vertices of each patch, counter-clockwise.
    patch_sides : list of list of (l,) int64 arrays
        Per patch its 4 sides as vertex chains corner ``k`` ... corner ``k + 1``.
    patch_side_arcs : list of list of list of (int, int)
        Per patch and side the ``(arc, sign)`` pieces along it (``sign = -1``: against the arc's
        vertex order); a side has more than one piece where T-junctions lie on it.
    patch_side_tnodes : list of list of (t,) int64 arrays
        Per patch and side the T-junction vertices strictly inside it, in side order.
    patch_size : (P, 2) int64
        ``(n, m)`` quads per patch.
    patch_quads : list of (n, m) int64 arrays
        The quads of each patch.
    quad_patch : (num_quads,) int64
        Patch of each quad.
    tjunctions : (T,) int64
        T-junction vertices: regular vertices where a trail (the stem) stopped on another (the
        bar).
    tjunction_patch : (T,) int64
        The patch on the bar side, for which the T-junction is a side sample.
    tjunction_side : (T,) int64
        The side of that patch it lies on.
    tjunction_bar : (T, 2) int64
        The two arcs of the bar meeting straight at the T-junction, in that side's direction.
    tjunction_stem : (T,) int64
        The arc ending at the T-junction from the other side.
    irregular_valence : dict
        ``{valence: count}`` of the irregular vertices.
    counts : dict
        ``quads``, ``irregular``, ``nodes``, ``tjunctions``, ``arcs``, ``patches``,
        ``thin_patches`` (one quad wide), ``pinched_patches`` (boundary passing a vertex twice,
        e.g. around a handle: no :class:`~layoutopt.layout.layout.Layout` polygon yet) and
        ``longest_trail`` (edges).
    """

    nodes: np.ndarray
    arcs: list[np.ndarray]
    patch_corners: np.ndarray
    patch_sides: list[list[np.ndarray]]
    patch_side_arcs: list[list[list[tuple[int, int]]]]
    patch_side_tnodes: list[list[np.ndarray]]
    patch_size: np.ndarray
    patch_quads: list[np.ndarray]
    quad_patch: np.ndarray
    tjunctions: np.ndarray
    tjunction_patch: np.ndarray
    tjunction_side: np.ndarray
    tjunction_bar: np.ndarray
    tjunction_stem: np.ndarray
    irregular_valence: dict[int, int]
    counts: dict[str, int]


def motorcycle_graph(
    V: np.ndarray, Q: np.ndarray | list[list[int]], name: str = "quad mesh"
) -> MotorcycleGraph:
    """Separatrices stopped at the first trail they hit, and the rectangles they cut out.

    All separatrices leave their irregular vertex together and advance one edge per round, in
    a fixed order within a round (ascending half-edge id); one stops on reaching a vertex that
    already lies on a trail or is irregular, or when the next edge is already traced (two
    trails meeting head-on).

    Parameters
    ----------
    V : (n, 3) array of float
        Quad-mesh vertices.
    Q : (m, 4) array of int
        Quads, counter-clockwise seen from outside.
    name : str
        Shown in error messages.

    Returns
    -------
    MotorcycleGraph

    Raises
    ------
    MeshError
        Invalid quad mesh.
    LayoutError
        No irregular vertex (a torus grid has no motorcycles), a vertex of valence 2, or a cell
        that is not a rectangular grid.

    Examples
    --------
    >>> from layoutopt.surface.shapes import cube_grid
    >>> L, ids = cube_grid(3)
    >>> Q = np.concatenate([np.stack([s[:-1, :-1], s[1:, :-1], s[1:, 1:], s[:-1, 1:]], -1)
    ...                     .reshape(-1, 4) for s in ids])
    >>> mg = motorcycle_graph(L, Q)
    >>> len(mg.patch_size), len(mg.tjunctions)
    (6, 0)
    """
    return _motorcycle_graph(QuadMesh(V, Q, name=name))


def _motorcycle_graph(qm: QuadMesh) -> MotorcycleGraph:
    """:func:`motorcycle_graph` of a checked quad mesh."""
    name = qm.name
    refuse_valence_two(qm)
    if not len(qm.irregular):
        raise LayoutError(f"{name}: no irregular vertex, so no motorcycles to trace")
    he_sep, longest = trace(qm, irregular_outgoing(qm), stop_on_trail=True)
    is_node = find_nodes(qm, he_sep)
    try:
        cells = cut_cells(qm, he_sep, simple=False)
    except CellError as exc:
        raise LayoutError(
            f"{name}: motorcycle graph: {exc} ({exc.num_cells} cells for "
            f"{len(qm.irregular)} irregular vertices)"
        ) from None
    arcs, he_arc, he_sign = trace_arcs(qm, he_sep, is_node)
    sides, side_arcs, side_tnodes, side_of_pos = _sides(qm, cells, is_node, he_arc, he_sign)
    tj, tj_pos, bar, stem = _tjunctions(qm, cells, he_sep, is_node, he_arc)
    P = len(cells.size)
    nodes = np.flatnonzero(is_node).astype(np.int64)
    counts = {
        "quads": qm.num_quads,
        "irregular": len(qm.irregular),
        "nodes": len(nodes),
        "tjunctions": len(tj),
        "arcs": len(arcs),
        "patches": P,
        "thin_patches": int((cells.size.min(axis=1) == 1).sum()),
        "pinched_patches": int(cells.pinched.sum()),
        "longest_trail": longest,
    }
    return MotorcycleGraph(
        nodes=nodes,
        arcs=arcs,
        patch_corners=qm.he_vertex[cells.boundary_flat[cells.side_offsets]].reshape(-1, 4),
        patch_sides=sides,
        patch_side_arcs=side_arcs,
        patch_side_tnodes=side_tnodes,
        patch_size=cells.size,
        patch_quads=cells.grids,
        quad_patch=cells.quad_cell,
        tjunctions=tj,
        tjunction_patch=np.searchsorted(cells.offsets, tj_pos, side="right") - 1,
        tjunction_side=side_of_pos[tj_pos],
        tjunction_bar=bar,
        tjunction_stem=stem,
        irregular_valence=qm.valence_histogram(),
        counts=counts,
    )


def layout_from_motorcycle(
    V: np.ndarray,
    Q: np.ndarray | list[list[int]],
    spacing: float | None = None,
    name: str = "quad mesh",
) -> QuadLayout:
    """The motorcycle graph of a closed pure-quad mesh as a quad layout with T-junctions.

    Nodes are the graph's nodes (irregular vertices, T-junctions and crossings), arcs its trail
    pieces, patches its rectangles; a patch's side is the chain of pieces between two of its
    corners, and every T-junction is a side sample of the patch over its bar
    (:attr:`QuadLayout.tjunctions`; paper, Appendix B).

    Parameters
    ----------
    V, Q, name
        As for :func:`motorcycle_graph`.
    spacing : float, optional
        Arc-sample spacing, as for
        :func:`~layoutopt.layout.init.base_complex.layout_from_quad_mesh`.

    Returns
    -------
    QuadLayout
        ``Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)`` is its layout.

    Raises
    ------
    MeshError, LayoutError
        As for :func:`motorcycle_graph`; and a graph with pinched patches (module docstring).

    Examples
    --------
    >>> ql = layout_from_motorcycle(Vq, Q)
    >>> lay = Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)
    >>> lay.num_tjunctions == ql.counts["tjunctions"]
    True
    """
    qm = QuadMesh(V, Q, name=name)
    mg = _motorcycle_graph(qm)
    pinched = mg.counts["pinched_patches"]
    if pinched:
        p = next(i for i, sides in enumerate(mg.patch_sides) if _repeats(sides))
        raise LayoutError(
            f"{name}: motorcycle graph has {pinched} pinched patch(es) (first: patch {p}, whose "
            "boundary passes a vertex twice, e.g. around a handle); a layout patch cannot visit "
            "a node twice"
        )
    is_node = np.zeros(qm.num_vertices, bool)
    is_node[mg.nodes] = True
    Vc, node_vertex, arc_nodes, num_corners = cage_nodes(qm, mg.arcs, is_node, spacing)
    node_of = np.full(qm.num_vertices, -1, dtype=np.int64)
    node_of[mg.nodes] = np.arange(num_corners)  # the corners come first, in vertex order
    boundaries = [[piece for side in sides for piece in side] for sides in mg.patch_side_arcs]
    polygons = patch_polygons(arc_nodes, boundaries)
    # Each piece as (first node, last node, quads along it), in the side's direction.
    pieces = [
        [(*(arc_nodes[a][0], arc_nodes[a][-1])[::sign], len(mg.arcs[a]) - 1) for a, sign in b]
        for b in boundaries
    ]
    tjunctions = {int(node_of[v]): int(p) for v, p in zip(mg.tjunctions, mg.tjunction_patch)}
    counts = {
        **mg.counts,
        "quad_vertices": qm.num_vertices,
        "genus": qm.genus,
        "corners": num_corners,
        "samples": len(Vc) - num_corners,
    }
    return QuadLayout(
        Vc=Vc,
        polygons=polygons,
        node_vertex=node_vertex,
        patch_corners=node_of[mg.patch_corners],
        patch_size=mg.patch_size,
        patch_quads=mg.patch_quads,
        quad_patch=mg.quad_patch,
        irregular_valence=mg.irregular_valence,
        counts=counts,
        patch_pieces=pieces,
        tjunctions=tjunctions,
    )


def _repeats(sides: list[np.ndarray]) -> bool:
    """Whether a cell boundary given as side vertex chains passes a vertex twice."""
    loop = np.concatenate([s[:-1] for s in sides])
    return len(np.unique(loop)) < len(loop)


def _sides(
    qm: QuadMesh, cells: Cells, is_node: np.ndarray, he_arc: np.ndarray, he_sign: np.ndarray
) -> tuple[list, list, list, np.ndarray]:
    """Per cell and side: the vertex chain, its ``(arc, sign)`` pieces and the T-nodes inside.

    Returns the three per-patch lists of :class:`MotorcycleGraph` and ``side_of_pos``, the side
    of every position of ``cells.boundary_flat``.
    """
    tip, B = qm.he_tip, cells.boundary_flat
    side_of_pos = np.zeros(len(B), dtype=np.int64)
    bounds = np.append(cells.side_offsets, len(B)).tolist()
    sides, side_arcs, side_tnodes = [], [], []
    for p in range(len(cells.size)):
        rows, arc_rows, t_rows = [], [], []
        for k in range(4):
            lo, hi = bounds[4 * p + k], bounds[4 * p + k + 1]
            hs = B[lo:hi]
            side_of_pos[lo:hi] = k
            rows.append(np.concatenate([qm.he_vertex[hs[:1]], tip[hs]]))
            # A new piece starts after every node (a T-junction) inside the side.
            inside = is_node[tip[hs[:-1]]]
            heads = np.concatenate([hs[:1], hs[1:][inside]])
            arc_rows.append(list(zip(he_arc[heads].tolist(), he_sign[heads].tolist())))
            t_rows.append(tip[hs[:-1]][inside])
        sides.append(rows)
        side_arcs.append(arc_rows)
        side_tnodes.append(t_rows)
    return sides, side_arcs, side_tnodes, side_of_pos


def _tjunctions(
    qm: QuadMesh, cells: Cells, he_sep: np.ndarray, is_node: np.ndarray, he_arc: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nodes where a cell's boundary goes straight on, ascending.

    Returns
    -------
    tj : (T,) int64
        T-junction vertices.
    pos : (T,) int64
        Position in ``cells.boundary_flat`` of the boundary half-edge entering each one.
    bar : (T, 2) int64
        Arcs of that half-edge and of the next boundary half-edge (the bar, in side order).
    stem : (T,) int64
        Arc of the third traced edge at the node.
    """
    tip, B = qm.he_tip, cells.boundary_flat
    pos = np.flatnonzero(is_node[tip[B]] & (cells.turn[B] == 2))
    pos = pos[np.argsort(tip[B[pos]], kind="stable")]
    tj = tip[B[pos]]
    cell = np.searchsorted(cells.offsets, pos, side="right") - 1
    after = pos + 1
    wrap = after == cells.offsets[cell + 1]
    after[wrap] = cells.offsets[cell[wrap]]
    bar_in, bar_out = B[pos], B[after]
    out = np.flatnonzero(he_sep)
    out = out[np.argsort(qm.he_vertex[out], kind="stable")]
    first = np.searchsorted(qm.he_vertex[out], tj)
    stem = np.full(len(tj), -1, dtype=np.int64)
    for r in range(3):  # a T-junction has 3 traced edges: twin(bar_in), bar_out, the stem
        h = out[first + r]
        is_stem = (h != qm.he_twin[bar_in]) & (h != bar_out)
        stem[is_stem] = he_arc[h[is_stem]]
    return tj, pos, np.stack([he_arc[bar_in], he_arc[bar_out]], axis=1), stem
