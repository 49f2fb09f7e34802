"""Layouts from an existing quad mesh: its base complex, and its motorcycle graph.

The irregular vertices of a closed quad mesh (valence other than 4) and the *separatrices* they
emit (edge chains leaving them and going straight through every regular vertex, see
:attr:`~layoutopt.layout.quadmesh.QuadMesh.straight`) cut the surface into cells that are grids of
quads. Two ways of stopping the separatrices give two partitions:

* **Base complex** (:func:`layout_from_quad_mesh`). Every separatrix runs on, crossing the others,
  until it reaches an irregular vertex or an edge that is already traced (the same line traced
  from its other end). Corners are the irregular vertices and the crossings (valence 4); every
  cell is an ``n x m`` grid with its four corners at layout corners, so the cells are the quad
  patches of a layout (the paper's initial layouts are "derived from a given quad mesh",
  Section 7, and its quad extraction sizes each dual loop, Section 7.5). On fine meshes
  whose irregular vertices are not aligned the separatrices wrap around the surface and nearly
  every quad becomes its own patch; such a *degenerate* base complex is refused with its counts.
* **Motorcycle graph** (:func:`motorcycle_graph`). All separatrices advance one edge per round
  and each stops at the first vertex that lies on a trail already (its own included). Cells are
  still rectangles, far fewer, but a trail ending on another one is a T-junction: a corner of the
  two cells on its stem side and a sample on the side of the third.
  :func:`layout_from_motorcycle` makes it a layout with T-junctions (paper, Appendix B). A cell
  whose boundary passes a vertex twice (*pinched*, e.g. wrapped around a handle) cannot be a
  layout patch (a polygon visits each node once); such graphs are refused, with the counts:
  splitting the cell would take a cut through it that no trail makes.

A quad grid on a torus has no irregular vertex and no separatrix at all;
:func:`layout_from_quad_mesh` then cuts it along two straight edge loops in each direction (see
:func:`_torus_seeds`: one loop per direction through vertex 0 would leave a single patch whose
boundary passes vertex 0 four times, which :class:`~layoutopt.layout.layout.Layout` refuses).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import LayoutError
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


# ---------------------------------------------------------------------- public entry points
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
        Quads, counter-clockwise seen from outside (see :class:`~layoutopt.layout.quadmesh.QuadMesh`).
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
    _refuse_valence_two(qm)
    if len(qm.irregular):
        he_sep, longest = _trace(qm, _irregular_outgoing(qm), stop_on_trail=False)
    else:
        he_sep, longest = _trace(qm, _torus_seeds(qm), stop_on_trail=False)
    is_node = _nodes(qm, he_sep)

    def degenerate(why: str, cells: int) -> LayoutError:
        return LayoutError(
            f"{name}: base complex is degenerate: {why} ({cells} cells for "
            f"{len(qm.irregular)} irregular vertices, separatrices up to {longest} edges)"
        )

    try:
        cells = _cells(qm, he_sep)
    except _CellError as exc:
        raise degenerate(str(exc), exc.num_cells) from None
    P = len(cells.size)
    if max_patches_per_irregular is not None and P > max_patches_per_irregular * max(
        1, len(qm.irregular)
    ):
        raise degenerate(f"more than {max_patches_per_irregular:g} patches per irregular vertex", P)
    arcs, he_arc, he_sign = _arcs(qm, he_sep, is_node)
    # In the base complex every node on a cell's boundary is one of its corners (separatrices
    # only cross or end at irregular vertices), so each side is a single arc.
    side_heads = cells.boundary_flat[cells.side_offsets]
    on_side = is_node[qm.he_tip[cells.boundary_flat]] & (cells.turn[cells.boundary_flat] != 1)
    if on_side.any():
        v = int(qm.he_tip[cells.boundary_flat[np.flatnonzero(on_side)[0]]])
        raise degenerate(f"vertex {v} is a T-junction on a cell side", P)
    side_arc = he_arc[side_heads].reshape(-1, 4)
    side_sign = he_sign[side_heads].reshape(-1, 4)
    Vc, node_vertex, arc_nodes, num_corners = _cage_nodes(qm, arcs, is_node, spacing)
    polygons = []
    for a_row, s_row in zip(side_arc.tolist(), side_sign.tolist()):
        poly: list[int] = []
        for a, s in zip(a_row, s_row):
            chain = arc_nodes[a] if s > 0 else arc_nodes[a][::-1]
            poly.extend(chain[:-1])
        polygons.append(poly)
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
    _refuse_valence_two(qm)
    if not len(qm.irregular):
        raise LayoutError(f"{name}: no irregular vertex, so no motorcycles to trace")
    he_sep, longest = _trace(qm, _irregular_outgoing(qm), stop_on_trail=True)
    is_node = _nodes(qm, he_sep)
    try:
        cells = _cells(qm, he_sep, simple=False)
    except _CellError as exc:
        raise LayoutError(
            f"{name}: motorcycle graph: {exc} ({exc.num_cells} cells for "
            f"{len(qm.irregular)} irregular vertices)"
        ) from None
    arcs, he_arc, he_sign = _arcs(qm, he_sep, is_node)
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
        Arc-sample spacing, as for :func:`layout_from_quad_mesh`.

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
    Vc, node_vertex, arc_nodes, num_corners = _cage_nodes(qm, mg.arcs, is_node, spacing)
    node_of = np.full(qm.num_vertices, -1, dtype=np.int64)
    node_of[mg.nodes] = np.arange(num_corners)  # the corners come first, in vertex order
    polygons, pieces = [], []
    for sides in mg.patch_side_arcs:
        poly: list[int] = []
        row = []
        for side in sides:
            for a, sign in side:
                chain = arc_nodes[a] if sign > 0 else arc_nodes[a][::-1]
                poly.extend(chain[:-1])
                row.append((int(chain[0]), int(chain[-1]), len(mg.arcs[a]) - 1))
        polygons.append(poly)
        pieces.append(row)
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


# ---------------------------------------------------------------------- separatrices
def _refuse_valence_two(qm: QuadMesh) -> None:
    two = np.flatnonzero(qm.valence == 2)
    if len(two):
        raise LayoutError(
            f"{qm.name}: {len(two)} vertices of valence 2 (first: vertex {two[0]}); they would be "
            f"arc samples, a layout corner needs valence >= 3"
        )


def _irregular_outgoing(qm: QuadMesh) -> np.ndarray:
    """(s,) the half-edges leaving irregular vertices, ascending: one separatrix each."""
    return np.flatnonzero(qm.valence[qm.he_vertex] != 4)


def _trace(qm: QuadMesh, starts: np.ndarray, stop_on_trail: bool) -> tuple[np.ndarray, int]:
    """Trace straight edge chains from the half-edges ``starts``.

    ``stop_on_trail=False`` (base complex): each chain is traced to the end before the next one
    starts, passes straight through regular vertices (crossing other chains) and stops at an
    irregular vertex or before an edge that is already traced. ``stop_on_trail=True``
    (motorcycle graph): all chains advance one edge per round and also stop on reaching any
    vertex that lies on a trail or is irregular.

    Returns
    -------
    he_sep : (H,) bool
        Half-edges (both directions) of the traced edges.
    longest : int
        Edges of the longest chain.
    """
    straight, tip, edge = qm.straight.tolist(), qm.he_tip.tolist(), qm.he_edge.tolist()
    traced = bytearray(qm.num_edges)
    length = [0] * len(starts)
    if not stop_on_trail:
        for i, h in enumerate(starts.tolist()):
            while h >= 0 and not traced[edge[h]]:
                traced[edge[h]] = 1
                length[i] += 1
                h = straight[h]
    else:
        on_trail = bytearray(qm.num_vertices)
        for v in qm.irregular.tolist():
            on_trail[v] = 1
        active = list(enumerate(starts.tolist()))
        while active:
            moving = []
            for i, h in active:
                if traced[edge[h]]:
                    continue  # head-on: the other trail took this edge first
                traced[edge[h]] = 1
                length[i] += 1
                w = tip[h]
                if not on_trail[w]:
                    on_trail[w] = 1
                    moving.append((i, straight[h]))
            active = moving
    is_traced = np.frombuffer(bytes(traced), dtype=np.uint8).astype(bool)
    return is_traced[qm.he_edge], max(length, default=0)


def _straight_loop(qm: QuadMesh, h0: int) -> np.ndarray:
    """(l,) the closed chain of half-edges ``h0, straight[h0], ...`` on an all-regular mesh."""
    straight = qm.straight.tolist()
    loop, h = [h0], straight[h0]
    while h != h0:
        loop.append(h)
        h = straight[h]
    return np.array(loop, dtype=np.int64)


def _torus_seeds(qm: QuadMesh) -> np.ndarray:
    """Four half-edges whose straight loops cut a quad torus grid (no irregular vertex) into
    rectangles: the two loops through vertex 0, and in each direction a parallel loop through
    the vertex halfway along the other loop, between vertex 0 and the next crossing.

    On an ``N x M`` grid (``N, M >= 3``) the cut has 4 corners of valence 4, 8 arcs and 4
    patches. A single loop per direction would leave one patch with all four corners at
    vertex 0, which a :class:`~layoutopt.layout.layout.Layout` cannot hold.
    """
    h1 = int(np.flatnonzero(qm.he_vertex == 0)[0])
    h2 = int(qm.he_twin[qm.he_prev[h1]])
    loops = [_straight_loop(qm, h1), _straight_loop(qm, h2)]
    seeds = [h1, h2]
    for along, other in ((loops[1], loops[0]), (loops[0], loops[1])):
        on_other = np.zeros(qm.num_vertices, bool)
        on_other[qm.he_tip[other]] = True
        hits = int(np.flatnonzero(on_other[qm.he_tip[along]])[0]) + 1  # edges to the crossing
        if hits < 2:
            raise LayoutError(
                f"{qm.name}: quad torus without irregular vertices cannot be cut into "
                f"rectangles: its straight loops through vertex 0 cross again after {hits} edge "
                f"(a helical grid)"
            )
        seeds.append(int(qm.he_next[along[hits // 2 - 1]]))
    return np.array(seeds, dtype=np.int64)


def _nodes(qm: QuadMesh, he_sep: np.ndarray) -> np.ndarray:
    """(n,) bool: irregular vertices and vertices where the traced edges do not just pass
    straight through (valence other than 0 or 2 in the traced graph, or a bend)."""
    sep_valence = np.bincount(qm.he_vertex[he_sep], minlength=qm.num_vertices)
    into = np.flatnonzero(he_sep)
    into = into[(qm.valence[qm.he_tip[into]] == 4) & (sep_valence[qm.he_tip[into]] == 2)]
    bend = np.zeros(qm.num_vertices, bool)
    bend[qm.he_tip[into[~he_sep[qm.straight[into]]]]] = True
    return (qm.valence != 4) | ((sep_valence > 0) & (sep_valence != 2)) | bend


def _arcs(
    qm: QuadMesh, he_sep: np.ndarray, is_node: np.ndarray
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Traced chains between nodes.

    Returns
    -------
    arcs : list of (l,) int64
        Vertex chains node ... node.
    he_arc : (H,) int64
        Arc of each traced half-edge, ``-1`` elsewhere.
    he_sign : (H,) int64
        ``+1`` where the half-edge runs along its arc's vertex order, ``-1`` against it.
    """
    straight, tip, twin = qm.straight.tolist(), qm.he_tip.tolist(), qm.he_twin.tolist()
    node = is_node.tolist()
    he_arc = [-1] * qm.num_halfedges
    he_sign = [0] * qm.num_halfedges
    arcs = []
    for h0 in np.flatnonzero(he_sep & is_node[qm.he_vertex]).tolist():
        if he_arc[h0] >= 0:
            continue
        a, h, chain = len(arcs), h0, [int(qm.he_vertex[h0])]
        while True:
            he_arc[h], he_sign[h] = a, 1
            he_arc[twin[h]], he_sign[twin[h]] = a, -1
            chain.append(tip[h])
            if node[tip[h]]:
                break
            h = straight[h]
        arcs.append(np.array(chain, dtype=np.int64))
    he_arc, he_sign = np.array(he_arc, dtype=np.int64), np.array(he_sign, dtype=np.int64)
    if (he_arc[he_sep] < 0).any():
        raise LayoutError(f"{qm.name}: a traced edge loop has no corner on it")
    return arcs, he_arc, he_sign


# ---------------------------------------------------------------------- cells
class _CellError(Exception):
    """A cell that is not a rectangular grid; ``num_cells`` is the cell count, for the message."""

    def __init__(self, what: str, num_cells: int):
        super().__init__(what)
        self.num_cells = num_cells


@dataclass
class _Cells:
    """The cells cut out by the traced edges, each checked to be a rectangular grid.

    ``boundary_flat`` holds each cell's boundary half-edges (cell on their left) in order, cell
    after cell (``offsets (P + 1,)``), starting at corner 0; ``side_offsets (4 P,)`` are the
    positions where sides 0..3 of each cell start. ``turn[h]`` counts the cell's quads at
    ``he_tip[h]`` between ``h`` and the next boundary half-edge (1: a corner, 2: straight on).
    ``pinched (P,)`` marks cells whose boundary passes a vertex twice.
    """

    quad_cell: np.ndarray
    boundary_flat: np.ndarray
    offsets: np.ndarray
    side_offsets: np.ndarray
    turn: np.ndarray
    size: np.ndarray
    grids: list[np.ndarray]
    pinched: np.ndarray


def _cells(qm: QuadMesh, he_sep: np.ndarray, simple: bool = True) -> _Cells:
    """Cut the quads along the traced half-edges and check that every cell is an ``n x m`` grid.

    A cell with one boundary loop, exactly four corners (one cell quad at the vertex) and no
    reflex vertex (three or more), around regular interior vertices, is a flat disk with a
    rectangle's boundary: an ``n x m`` grid. Its rows are then filled from side 0 inwards
    (``patch_quads`` of :class:`QuadLayout`) and counted against the cell. The grid may be
    *pinched*: its boundary passes a vertex twice (a cell wrapping around a handle); ``simple``
    refuses that, as a :class:`~layoutopt.layout.layout.Layout` polygon cannot visit a node twice.

    Raises
    ------
    _CellError
        Naming the first cell that is not a rectangular grid and why.
    """
    nxt, twin, face, tip = qm.he_next, qm.he_twin, qm.he_face, qm.he_tip
    H = qm.num_halfedges
    inner = np.flatnonzero(~he_sep)
    A = sp.coo_matrix(
        (np.ones(len(inner)), (face[inner], face[twin[inner]])), shape=(qm.num_quads,) * 2
    )
    P, quad_cell = connected_components(A, directed=False)
    B = np.flatnonzero(he_sep)
    cur, t = nxt[B], np.ones(len(B), dtype=np.int64)
    while True:
        go = ~he_sep[cur]
        if not go.any():
            break
        cur[go] = nxt[twin[cur[go]]]
        t[go] += 1
    turn = np.zeros(H, dtype=np.int64)
    turn[B] = t
    cell_B = quad_cell[face[B]]

    def fail(what: str, cells: np.ndarray) -> None:
        if cells.any():
            c = int(np.flatnonzero(cells)[0])
            raise _CellError(f"cell {c} {what(c) if callable(what) else what}", P)

    per_cell = np.bincount(cell_B, minlength=P)
    fail("has no boundary", per_cell == 0)
    pos = np.full(H, -1, dtype=np.int64)
    pos[B] = np.arange(len(B))
    _, cycle = connected_components(
        sp.coo_matrix((np.ones(len(B)), (pos[B], pos[cur])), shape=(len(B),) * 2),
        directed=True,
        connection="weak",
    )
    loops = np.bincount(np.unique(np.stack([cell_B, cycle], 1), axis=0)[:, 0], minlength=P)
    fail(lambda c: f"has {loops[c]} boundary loops (not a disk)", loops != 1)
    reflex = np.zeros(P, bool)
    reflex[cell_B[t >= 3]] = True
    fail(lambda c: f"has a reflex corner at vertex {tip[B[(cell_B == c) & (t >= 3)][0]]}", reflex)
    corners = np.bincount(cell_B[t == 1], minlength=P)
    fail(lambda c: f"has {corners[c]} corners, a rectangle has 4", corners != 4)
    distinct = np.bincount(np.unique(np.stack([cell_B, tip[B]], 1), axis=0)[:, 0], minlength=P)
    pinched = distinct != per_cell
    if simple:

        def repeated(c: int) -> str:
            v, count = np.unique(tip[B[cell_B == c]], return_counts=True)
            return f"touches itself at vertex {v[count > 1][0]}"

        fail(repeated, pinched)

    # Order each boundary loop from its first corner (smallest half-edge leaving a corner).
    nextb = np.full(H, -1, dtype=np.int64)
    nextb[B] = cur
    prevb = np.full(H, -1, dtype=np.int64)
    prevb[cur] = B
    leaves_corner = B[turn[prevb[B]] == 1]
    _, first = np.unique(quad_cell[face[leaves_corner]], return_index=True)
    nextb_list, flat = nextb.tolist(), []
    for h0 in leaves_corner[first].tolist():
        h = h0
        while True:
            flat.append(h)
            h = nextb_list[h]
            if h == h0:
                break
    flat = np.array(flat, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(per_cell)])
    prev_pos = np.arange(len(flat)) - 1
    prev_pos[offsets[:-1]] = offsets[1:] - 1
    side_offsets = np.flatnonzero(turn[flat[prev_pos]] == 1)
    L = np.diff(np.append(side_offsets, len(flat))).reshape(P, 4)
    fail(
        lambda c: f"has sides of {', '.join(map(str, L[c]))} edges, not a rectangle",
        (L[:, 0] != L[:, 2]) | (L[:, 1] != L[:, 3]),
    )
    size = L[:, :2].copy()
    fail(
        lambda c: f"has {np.bincount(quad_cell)[c]} quads, not {size[c, 0]} x {size[c, 1]}",
        np.bincount(quad_cell, minlength=P) != size[:, 0] * size[:, 1],
    )
    grids = _fill_grids(qm, he_sep, quad_cell, flat, side_offsets[0::4], size, fail)
    return _Cells(quad_cell, flat, offsets, side_offsets, turn, size, grids, pinched)


def _fill_grids(qm, he_sep, quad_cell, flat, side0, size, fail) -> list[np.ndarray]:
    """Row by row from side 0: the half-edges of row ``j + 1`` are the twins of the half-edges
    opposite row ``j``'s; all cells advance together."""
    nxt, twin, face = qm.he_next, qm.he_twin, qm.he_face
    n, m = size[:, 0], size[:, 1]
    cell = np.repeat(np.arange(len(size)), n)
    col = np.arange(len(cell)) - np.repeat(np.cumsum(n) - n, n)
    cur = flat[np.repeat(side0, n) + col]
    base = np.repeat(np.cumsum(n * m) - n * m, n) + col * m[cell]
    out = np.full(int((n * m).sum()), -1, dtype=np.int64)
    bad = np.zeros(len(size), bool)
    live, j = np.arange(len(cell)), 0
    while len(live):
        out[base[live] + j] = face[cur[live]]
        bad[cell[live][quad_cell[face[cur[live]]] != cell[live]]] = True
        top = nxt[nxt[cur[live]]]
        last = m[cell[live]] == j + 1
        bad[cell[live][he_sep[top] != last]] = True
        j += 1
        live, top = live[~last], top[~last]
        cur[live] = twin[top]
    fail("is not a rectangular grid of quads", bad)
    splits = np.cumsum(n * m)[:-1]
    return [g.reshape(a, b) for g, a, b in zip(np.split(out, splits), n.tolist(), m.tolist())]


def _sides(
    qm: QuadMesh, cells: _Cells, is_node: np.ndarray, he_arc: np.ndarray, he_sign: np.ndarray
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
    qm: QuadMesh, cells: _Cells, he_sep: np.ndarray, is_node: np.ndarray, he_arc: np.ndarray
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


# ---------------------------------------------------------------------- cage nodes
def _cage_nodes(
    qm: QuadMesh, arcs: list[np.ndarray], is_node: np.ndarray, spacing: float | None
) -> tuple[np.ndarray, np.ndarray, list[list[int]], int]:
    """Corners, then the kept samples of every arc (a midpoint on arcs of one edge).

    Returns
    -------
    Vc : (k, 3) float64
    node_vertex : (k,) int64
        ``-1`` for inserted midpoints.
    arc_nodes : list of list of int
        Node chain of each arc, corner ... corner.
    num_corners : int
    """
    if spacing is not None and not (np.isfinite(spacing) and spacing > 0):
        raise LayoutError(f"{qm.name}: sample spacing must be a positive number, got {spacing}")
    corners = np.flatnonzero(is_node)
    nv = qm.num_vertices
    # Arcs of one edge get their midpoint as an extra vertex nv + i, so all arcs have an
    # intermediate vertex to keep.
    short = [a for a, ch in enumerate(arcs) if len(ch) == 2]
    chains = list(arcs)
    for i, a in enumerate(short):
        chains[a] = np.array([arcs[a][0], nv + i, arcs[a][1]], dtype=np.int64)
    ends = np.array([arcs[a] for a in short], dtype=np.int64).reshape(-1, 2)
    X = np.concatenate([qm.V, 0.5 * (qm.V[ends[:, 0]] + qm.V[ends[:, 1]])])
    lens = np.array([len(c) for c in chains], dtype=np.int64)
    off = np.concatenate([[0], np.cumsum(lens)])
    flat = np.concatenate(chains)
    arc = np.repeat(np.arange(len(chains)), lens)
    local = np.arange(len(flat)) - off[arc]
    step = np.linalg.norm(np.diff(X[flat], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    s = s - s[off[arc]]
    total = s[off[1:] - 1]
    interior = (local > 0) & (local < lens[arc] - 1)
    if spacing is None:
        keep = interior
    else:
        # Evenly spaced targets j * total / k; keep the intermediate vertex nearest each.
        k = np.maximum(2, np.rint(total / spacing)).astype(np.int64)
        frac = s * k[arc] / np.where(total > 0, total, 1.0)[arc]
        j = np.rint(frac).astype(np.int64)
        cand = np.flatnonzero(interior & (j > 0) & (j < k[arc]))
        order = cand[np.lexsort((np.abs(frac[cand] - j[cand]), j[cand], arc[cand]))]
        first = np.ones(len(order), bool)
        first[1:] = (arc[order][1:] != arc[order][:-1]) | (j[order][1:] != j[order][:-1])
        keep = np.zeros(len(flat), bool)
        keep[order[first]] = True
        # Arcs left without a sample keep the intermediate vertex nearest their middle.
        bare = np.bincount(arc[keep], minlength=len(chains)) == 0
        mid = np.flatnonzero(interior & bare[arc])
        mid = mid[np.lexsort((np.abs(s[mid] - 0.5 * total[arc[mid]]), arc[mid]))]
        if len(mid):
            take = np.ones(len(mid), bool)
            take[1:] = arc[mid][1:] != arc[mid][:-1]
            keep[mid[take]] = True
    node_of = np.full(nv, -1, dtype=np.int64)
    node_of[corners] = np.arange(len(corners))
    ids = np.full(len(flat), -1, dtype=np.int64)
    ids[~interior] = node_of[flat[~interior]]
    ids[keep] = len(corners) + np.arange(int(keep.sum()))
    vertex_of_node = np.concatenate([corners, flat[keep]])
    node_vertex = np.where(vertex_of_node < nv, vertex_of_node, -1).astype(np.int64)
    kept = ids >= 0
    per_arc = np.bincount(arc[kept], minlength=len(chains))
    arc_nodes = [x.tolist() for x in np.split(ids[kept], np.cumsum(per_arc)[:-1])]
    return X[vertex_of_node], node_vertex, arc_nodes, len(corners)
