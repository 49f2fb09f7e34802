"""Separatrices of a quad mesh, the cells they cut out, and the cage nodes on their arcs.

The irregular vertices of a closed quad mesh (valence other than 4) and the *separatrices* they
emit (edge chains leaving them and going straight through every regular vertex, see
:attr:`~layoutopt.layout.quadmesh.QuadMesh.straight`) cut the surface into cells that are grids of
quads. How the separatrices stop decides the partition: running on until an irregular vertex or
an edge already traced gives the base complex (:mod:`~layoutopt.layout.init.base_complex`),
stopping at the first trail hit gives the motorcycle graph
(:mod:`~layoutopt.layout.init.motorcycle`). This module traces them (:func:`trace`), finds the
nodes and arcs of the traced graph, checks that every cell is an ``n x m`` grid
(:func:`cut_cells`) and samples the arcs into cage nodes (:func:`cage_nodes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import LayoutError
from layoutopt.layout.quadmesh import QuadMesh


# ---------------------------------------------------------------------- separatrices
def refuse_valence_two(qm: QuadMesh) -> None:
    two = np.flatnonzero(qm.valence == 2)
    if len(two):
        raise LayoutError(
            f"{qm.name}: {len(two)} vertices of valence 2 (first: vertex {two[0]}); they would be "
            f"arc samples, a layout corner needs valence >= 3"
        )


def irregular_outgoing(qm: QuadMesh) -> np.ndarray:
    """(s,) the half-edges leaving irregular vertices, ascending: one separatrix each."""
    return np.flatnonzero(qm.valence[qm.he_vertex] != 4)


def trace(qm: QuadMesh, starts: np.ndarray, stop_on_trail: bool) -> tuple[np.ndarray, int]:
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


def straight_loop(qm: QuadMesh, h0: int) -> np.ndarray:
    """(l,) the closed chain of half-edges ``h0, straight[h0], ...`` on an all-regular mesh."""
    straight = qm.straight.tolist()
    loop, h = [h0], straight[h0]
    while h != h0:
        loop.append(h)
        h = straight[h]
    return np.array(loop, dtype=np.int64)


def torus_seeds(qm: QuadMesh) -> np.ndarray:
    """Four half-edges whose straight loops cut a quad torus grid (no irregular vertex) into
    rectangles: the two loops through vertex 0, and in each direction a parallel loop through
    the vertex halfway along the other loop, between vertex 0 and the next crossing.

    On an ``N x M`` grid (``N, M >= 3``) the cut has 4 corners of valence 4, 8 arcs and 4
    patches. A single loop per direction would leave one patch with all four corners at
    vertex 0, which a :class:`~layoutopt.layout.layout.Layout` cannot hold.
    """
    h1 = int(np.flatnonzero(qm.he_vertex == 0)[0])
    h2 = int(qm.he_twin[qm.he_prev[h1]])
    loops = [straight_loop(qm, h1), straight_loop(qm, h2)]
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


def find_nodes(qm: QuadMesh, he_sep: np.ndarray) -> np.ndarray:
    """(n,) bool: irregular vertices and vertices where the traced edges do not just pass
    straight through (valence other than 0 or 2 in the traced graph, or a bend)."""
    sep_valence = np.bincount(qm.he_vertex[he_sep], minlength=qm.num_vertices)
    into = np.flatnonzero(he_sep)
    into = into[(qm.valence[qm.he_tip[into]] == 4) & (sep_valence[qm.he_tip[into]] == 2)]
    bend = np.zeros(qm.num_vertices, bool)
    bend[qm.he_tip[into[~he_sep[qm.straight[into]]]]] = True
    return (qm.valence != 4) | ((sep_valence > 0) & (sep_valence != 2)) | bend


def trace_arcs(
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
class CellError(Exception):
    """A cell that is not a rectangular grid; ``num_cells`` is the cell count, for the message."""

    def __init__(self, what: str, num_cells: int):
        super().__init__(what)
        self.num_cells = num_cells


@dataclass
class Cells:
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


def cut_cells(qm: QuadMesh, he_sep: np.ndarray, simple: bool = True) -> Cells:
    """Cut the quads along the traced half-edges and check that every cell is an ``n x m`` grid.

    A cell with one boundary loop, exactly four corners (one cell quad at the vertex) and no
    reflex vertex (three or more), around regular interior vertices, is a flat disk with a
    rectangle's boundary: an ``n x m`` grid. Its rows are then filled from side 0 inwards
    (``patch_quads`` of :class:`~layoutopt.layout.init.base_complex.QuadLayout`) and counted
    against the cell. The grid may be *pinched*: its boundary passes a vertex twice (a cell
    wrapping around a handle); ``simple`` refuses that, as a
    :class:`~layoutopt.layout.layout.Layout` polygon cannot visit a node twice.

    Raises
    ------
    CellError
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
            raise CellError(f"cell {c} {what(c) if callable(what) else what}", P)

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

    flat = _ordered_boundaries(qm, B, cur, turn, quad_cell)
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
    return Cells(quad_cell, flat, offsets, side_offsets, turn, size, grids, pinched)


def _ordered_boundaries(
    qm: QuadMesh, B: np.ndarray, nextb: np.ndarray, turn: np.ndarray, quad_cell: np.ndarray
) -> np.ndarray:
    """Each cell's boundary loop in order, from its first corner (the smallest half-edge leaving
    a corner), cell after cell.

    Parameters
    ----------
    B : (b,) int64
        The boundary half-edges, ascending.
    nextb : (b,) int64
        The boundary half-edge after each one, on the same cell.
    turn : (H,) int64
        See :class:`Cells`.
    quad_cell : (num_quads,) int64
        Cell of each quad.

    Returns
    -------
    (b,) int64
        ``Cells.boundary_flat``.
    """
    H = qm.num_halfedges
    next_of = np.full(H, -1, dtype=np.int64)
    next_of[B] = nextb
    prev_of = np.full(H, -1, dtype=np.int64)
    prev_of[nextb] = B
    leaves_corner = B[turn[prev_of[B]] == 1]
    _, first = np.unique(quad_cell[qm.he_face[leaves_corner]], return_index=True)
    next_list, flat = next_of.tolist(), []
    for h0 in leaves_corner[first].tolist():
        h = h0
        while True:
            flat.append(h)
            h = next_list[h]
            if h == h0:
                break
    return np.array(flat, dtype=np.int64)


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


# ---------------------------------------------------------------------- cage nodes
def cage_nodes(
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


def patch_polygons(
    arc_nodes: list[list[int]], boundaries: list[list[tuple[int, int]]]
) -> list[list[int]]:
    """Per patch its cage polygon: the node chains of its boundary pieces in order.

    Parameters
    ----------
    arc_nodes : list of list of int
        Node chain of each arc (:func:`cage_nodes`).
    boundaries : list of list of (int, int)
        Per patch its boundary counter-clockwise from corner 0 as ``(arc, sign)`` pieces
        (``sign = -1``: against the arc's node order).

    Returns
    -------
    list of list of int
        Per patch the chains joined, each without its last node (the next one's first).
    """
    polygons = []
    for pieces in boundaries:
        poly: list[int] = []
        for a, sign in pieces:
            chain = arc_nodes[a] if sign > 0 else arc_nodes[a][::-1]
            poly.extend(chain[:-1])
        polygons.append(poly)
    return polygons
