"""Combinatorial layouts: corners, arcs sampled by valence-2 nodes, patches, rotation system.

A layout is built from a *polygon cage*: polygons over node ids, oriented counter-clockwise seen
from outside (like the target mesh's faces). Nodes of valence >= 3 are corners; valence-2 nodes
are arc samples; an arc is a maximal chain corner - samples - corner; a patch is a polygon,
seen as a cycle of oriented arcs. The rotation system (cyclic order of arcs at each corner) is
implied by the patch cycles. See ``docs/contracts.md`` for the exact field conventions.

*T-junctions* (paper, Appendix B). A valence-3 node where one patch's boundary goes straight on
(the *bar* patch) while the third arc ends there (the *stem*) is a corner of the two patches on
the stem's side and a sample on a side of the bar patch. Valence alone cannot tell it from a
corner of all three, so the caller names them: ``tjunctions = {node: bar patch}``. The node
stays a corner of the layout (an arc end: it carries its arcs, is kept by resampling and never
merges); only the bar patch's polygon does not turn there. :attr:`Layout.patch_sides` splits
every patch boundary at its own corners, so a side may consist of several arcs.

*Open layouts* (for surfaces with boundary, paper Appendix B) have edges with a patch on one side
only: the *boundary edges*, which form the layout's boundary loops, walked with the patches on
their left. A boundary node has two boundary edges; a valence-2 boundary node may be a corner of
its one patch (the corner of a grid on a disk), so such corners are named explicitly
(``corners``). The rotation at a boundary corner is an open fan, from its outgoing boundary
segment counter-clockwise to its incoming one. A T-junction lies inside the layout: at a
valence-3 boundary node the boundary itself goes straight on and both patches have a corner.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from layoutopt.errors import LayoutError


class Layout:
    """A layout (abstract 2-cell complex) whose edges may carry sample nodes.

    Parameters
    ----------
    num_nodes : int
        Number of nodes (corners and arc samples), ids ``0 .. num_nodes - 1``.
    polygons : list of list of int
        Patch boundaries as node cycles, patch on the left (counter-clockwise from outside).
    corners : iterable of int, optional
        Nodes that are corners whatever their valence: valence-2 nodes on the layout boundary
        that are patch corners (valence-2 nodes elsewhere are always samples).
    allow_boundary : bool
        Accept edges with a patch on one side only (an open layout, for a surface with boundary).
    tjunctions : dict of int to int, optional
        T-junctions (module docstring): node -> the patch for which it is a side sample. Each
        node must have valence 3, lie on that patch's boundary and not on the layout boundary.

    Raises
    ------
    LayoutError
        When the polygons do not form a connected, oriented 2-manifold cell complex (closed unless
        ``allow_boundary``), or a T-junction is not a valence-3 node on the boundary of its patch
        inside the layout.

    Attributes
    ----------
    tjunctions : dict of int to int
        The T-junctions, by ascending node.
    tjunction_patch : (N,) int64 array
        Bar patch of every T-junction node, ``-1`` for the other nodes.
    patch_sides : list of list of list of (int, int)
        Per patch its sides: the ``(arc, sign)`` runs between consecutive corners of the patch,
        in the order of :attr:`patches` (which starts every cycle at a corner of its patch).
    patch_corners : list of (k_p,) int64 arrays
        Per patch the corner node at the start of each side.

    Examples
    --------
    >>> layout = Layout(8, polygons)  # a cube layout: 8 corners, 6 quad patches
    >>> layout.num_arcs, layout.genus, layout.rotation[0]
    >>> disk = Layout(9, grid_2x2, corners=[0, 2, 6, 8], allow_boundary=True)
    >>> disk.num_boundary_loops, disk.boundary_loops[0]
    """

    def __init__(
        self,
        num_nodes: int,
        polygons: list[list[int]],
        corners=(),
        allow_boundary: bool = False,
        tjunctions: dict[int, int] | None = None,
    ):
        self.num_nodes = int(num_nodes)
        self.polygons = [[int(v) for v in p] for p in polygons]
        self.allow_boundary = bool(allow_boundary)
        self._marked = sorted({int(c) for c in corners})
        self._check_complex()
        self._check_tjunctions(tjunctions or {})
        self._build_arcs()
        self._build_patches()
        self._build_rotation()

    # ------------------------------------------------------------------ construction
    def _check_complex(self) -> None:
        n = self.num_nodes
        if not self.polygons:
            raise LayoutError("layout has no patches")
        directed: dict[tuple[int, int], int] = {}
        for pi, poly in enumerate(self.polygons):
            if len(poly) < 2:
                raise LayoutError(f"patch {pi} has {len(poly)} node(s); a patch needs at least 2")
            if len(set(poly)) != len(poly):
                raise LayoutError(f"patch {pi} visits a node twice")
            for v in poly:
                if not 0 <= v < n:
                    raise LayoutError(f"patch {pi} references node {v}, outside 0..{n - 1}")
            for a, b in zip(poly, poly[1:] + poly[:1]):
                if (a, b) in directed:
                    raise LayoutError(
                        f"edge ({a}, {b}) is used twice in the same direction (patches "
                        f"{directed[(a, b)]} and {pi}): non-manifold or inconsistently oriented"
                    )
                directed[(a, b)] = pi
        boundary = [(a, b) for a, b in directed if (b, a) not in directed]
        if boundary and not self.allow_boundary:
            a, b = boundary[0]
            raise LayoutError(
                f"edge ({a}, {b}) has a patch on one side only: the cage is not closed"
            )
        used = np.zeros(n, bool)
        for poly in self.polygons:
            used[poly] = True
        if not used.all():
            raise LayoutError(f"node {int(np.flatnonzero(~used)[0])} belongs to no patch")
        self._directed = directed
        nbrs: list[list[int]] = [[] for _ in range(n)]
        for a, b in directed:
            nbrs[a].append(b)
        for a, b in boundary:
            nbrs[b].append(a)
        self._neighbours = nbrs
        self._boundary_edges = boundary
        self._check_boundary()
        self.valence = np.array([len(x) for x in nbrs], dtype=np.int64)
        # connectivity of the node graph
        seen = np.zeros(n, bool)
        stack = [0]
        seen[0] = True
        while stack:
            v = stack.pop()
            for w in nbrs[v]:
                if not seen[w]:
                    seen[w] = True
                    stack.append(w)
        if not seen.all():
            raise LayoutError("layout graph is not connected")
        self.is_corner = self.valence >= 3
        for c in self._marked:
            if not 0 <= c < n:
                raise LayoutError(f"corner {c} is outside 0..{n - 1}")
            if self.valence[c] == 2 and not self.is_boundary_node[c]:
                raise LayoutError(
                    f"node {c} is named a corner but has valence 2 away from the layout boundary"
                )
            self.is_corner[c] = True
        if not self.is_corner.any():
            raise LayoutError("layout has no corner (no node of valence >= 3)")

    def _check_tjunctions(self, tjunctions: dict[int, int]) -> None:
        n, P = self.num_nodes, len(self.polygons)
        tj: dict[int, int] = {}
        for node, patch in sorted((int(a), int(b)) for a, b in dict(tjunctions).items()):
            if not 0 <= node < n:
                raise LayoutError(f"T-junction node {node} is outside 0..{n - 1}")
            if not 0 <= patch < P:
                raise LayoutError(f"T-junction node {node} names patch {patch}, outside 0..{P - 1}")
            if self.valence[node] != 3:
                raise LayoutError(
                    f"T-junction node {node} has valence {self.valence[node]}; a T-junction is a "
                    "node of valence 3"
                )
            if node not in self.polygons[patch]:
                raise LayoutError(
                    f"T-junction node {node} is not on the boundary of its patch {patch}"
                )
            if self.is_boundary_node[node]:
                raise LayoutError(
                    f"T-junction node {node} lies on the layout boundary (a boundary node is a "
                    "corner of its patches)"
                )
            tj[node] = patch
        self.tjunctions = tj
        self.tjunction_patch = np.full(n, -1, dtype=np.int64)
        self.tjunction_patch[list(tj)] = list(tj.values())

    def _check_boundary(self) -> None:
        """Every node has no boundary edge or one in and one out; the boundary edges form loops."""
        n = self.num_nodes
        out = -np.ones(n, np.int64)
        into = np.zeros(n, np.int64)
        for a, b in self._boundary_edges:
            if out[a] >= 0:
                raise LayoutError(
                    f"node {a} is pinched: the layout boundary passes it twice (non-manifold)"
                )
            out[a] = b
            into[b] += 1
        self.is_boundary_node = out >= 0
        bad = np.flatnonzero(into != self.is_boundary_node)
        if len(bad):
            raise LayoutError(
                f"node {int(bad[0])} is pinched: the layout boundary passes it twice (non-manifold)"
            )
        loops: list[np.ndarray] = []
        seen = np.zeros(n, bool)
        for a, _ in self._boundary_edges:  # directed edges in insertion (polygon) order
            if seen[a]:
                continue
            cyc = [a]
            seen[a] = True
            while not seen[out[cyc[-1]]]:
                cyc.append(int(out[cyc[-1]]))
                seen[cyc[-1]] = True
            loops.append(np.array(cyc, dtype=np.int64))
        #: Layout boundary loops: node cycles walked with the patches on the left.
        self.boundary_loops = loops

    def _build_arcs(self) -> None:
        arcs: list[np.ndarray] = []
        edge_arc: dict[tuple[int, int], tuple[int, int]] = {}  # directed edge -> (arc, sign)
        for c in np.flatnonzero(self.is_corner):
            for w in sorted(self._neighbours[c]):
                if (c, w) in edge_arc:
                    continue
                chain = [int(c), w]
                while not self.is_corner[chain[-1]]:
                    a, b = self._neighbours[chain[-1]]
                    chain.append(a if a != chain[-2] else b)
                ai = len(arcs)
                arcs.append(np.array(chain, dtype=np.int64))
                for x, y in zip(chain, chain[1:]):
                    edge_arc[(x, y)] = (ai, 1)
                    edge_arc[(y, x)] = (ai, -1)
        if len(edge_arc) != len(self._directed) + len(self._boundary_edges):
            raise LayoutError("layout has a closed loop of valence-2 nodes without corners")
        self.arcs = arcs
        self._edge_arc = edge_arc
        seg = [np.stack([a[:-1], a[1:]], axis=1) for a in arcs]
        self.segments = np.concatenate(seg).astype(np.int64)
        self.segment_arc = np.concatenate([np.full(len(s), i) for i, s in enumerate(seg)]).astype(
            np.int64
        )
        starts = np.cumsum([0] + [len(s) for s in seg])
        self.arc_segments = [np.arange(starts[i], starts[i + 1]) for i in range(len(arcs))]
        self._segment_of_edge = {}
        for s, (x, y) in enumerate(self.segments):
            self._segment_of_edge[(int(x), int(y))] = s
            self._segment_of_edge[(int(y), int(x))] = s

    def _build_patches(self) -> None:
        patches, patch_sides, patch_corners = [], [], []
        for pi, poly in enumerate(self.polygons):
            # A node is a corner of this patch unless it is a T-junction on one of its sides.
            turns = [bool(self.is_corner[v]) and self.tjunction_patch[v] != pi for v in poly]
            k = next((i for i, t in enumerate(turns) if t), None)
            if k is None:
                raise LayoutError(f"patch {pi} has no corner")
            cyc, turns = poly[k:] + poly[:k], turns[k:] + turns[:k]
            arcs, sides, corners = [], [], []
            for i in range(len(cyc)):
                if self.is_corner[cyc[i]]:
                    arcs.append(self._edge_arc[(cyc[i], cyc[(i + 1) % len(cyc)])])
                    if turns[i]:
                        sides.append([])
                        corners.append(cyc[i])
                    sides[-1].append(arcs[-1])
            patches.append(arcs)
            patch_sides.append(sides)
            patch_corners.append(np.array(corners, dtype=np.int64))
        self.patches = patches
        self.patch_sides = patch_sides
        self.patch_corners = patch_corners

    def _build_rotation(self) -> None:
        # A patch entered at corner c through segment i and left through segment o lies between o
        # and i counter-clockwise, so i follows o in the counter-clockwise order around c.
        nxt: dict[int, dict[int, int]] = {int(c): {} for c in np.flatnonzero(self.is_corner)}
        for poly in self.polygons:
            m = len(poly)
            for j, c in enumerate(poly):
                if not self.is_corner[c]:
                    continue
                i_seg = self._segment_of_edge[(poly[j - 1], c)]
                o_seg = self._segment_of_edge[(c, poly[(j + 1) % m])]
                nxt[c][o_seg] = i_seg
        rotation = {}
        for c, succ in nxt.items():
            # a boundary corner's fan is open: it starts at the segment no patch enters through
            open_start = set(succ) - set(succ.values())
            start = min(open_start) if open_start else min(succ)
            order = [start]
            while order[-1] in succ and succ[order[-1]] != start:
                order.append(succ[order[-1]])
                if len(order) > len(succ):
                    break
            if len(order) != self.valence[c]:
                raise LayoutError(f"corner {c} is non-manifold: its patches form several fans")
            rotation[c] = np.array(order, dtype=np.int64)
        self.rotation = rotation

    # ------------------------------------------------------------------ queries
    @property
    def num_corners(self) -> int:
        return int(self.is_corner.sum())

    @property
    def num_samples(self) -> int:
        return self.num_nodes - self.num_corners

    @property
    def num_arcs(self) -> int:
        return len(self.arcs)

    @property
    def num_patches(self) -> int:
        return len(self.patches)

    @property
    def num_segments(self) -> int:
        return len(self.segments)

    @property
    def euler_characteristic(self) -> int:
        return self.num_corners - self.num_arcs + self.num_patches

    @property
    def num_boundary_loops(self) -> int:
        return len(self.boundary_loops)

    @property
    def genus(self) -> int:
        """Genus from ``chi = 2 - 2 g - b`` (``b`` boundary loops)."""
        return (2 - self.euler_characteristic - self.num_boundary_loops) // 2

    @cached_property
    def is_boundary_arc(self) -> np.ndarray:
        """(A,) bool: arcs made of boundary edges (a patch on one side only)."""
        b = self._boundary_set
        # an arc's edges are all boundary edges or none (a boundary node has two boundary edges)
        return np.array(
            [(int(a[0]), int(a[1])) in b or (int(a[1]), int(a[0])) in b for a in self.arcs],
            dtype=bool,
        )

    @cached_property
    def _boundary_set(self) -> set:
        return set(self._boundary_edges)

    @property
    def is_boundary_segment(self) -> np.ndarray:
        """(S,) bool: segments on boundary arcs."""
        return self.is_boundary_arc[self.segment_arc]

    @cached_property
    def boundary_forward(self) -> np.ndarray:
        """(S,) bool: boundary segments directed (in arc order) like their boundary loop, i.e.
        with their patch on the left; False for every other segment."""
        b = self._boundary_set
        return np.array([(int(x), int(y)) in b for x, y in self.segments], dtype=bool)

    @property
    def num_tjunctions(self) -> int:
        return len(self.tjunctions)

    @cached_property
    def patch_corner_counts(self) -> np.ndarray:
        """(P,) number of corners (= sides) of each patch: its arcs, less its T-junctions."""
        return np.array([len(p) for p in self.patch_sides], dtype=np.int64)

    @property
    def is_quad(self) -> np.ndarray:
        """(P,) bool: patches with exactly four corners (rectangles in the distortion energy)."""
        return self.patch_corner_counts == 4

    def with_tjunctions(self, tjunctions: dict[int, int]) -> Layout:
        """The same complex with these T-junctions (``{}``: none)."""
        return Layout(
            self.num_nodes,
            self.polygons,
            self.named_corners,
            self.allow_boundary,
            tjunctions=tjunctions,
        )

    def segment_sides(self) -> np.ndarray:
        """(S, 2) patch on the left and on the right of each segment (directed in arc order)."""
        sides = -np.ones((self.num_arcs, 2), dtype=np.int64)
        for p, cyc in enumerate(self.patches):
            for arc, sign in cyc:
                sides[arc, 0 if sign > 0 else 1] = p
        return sides[self.segment_arc]

    def summary(self) -> dict:
        """Counts shown by ``layoutopt check`` (``boundary_loops`` for open layouts only)."""
        out = {
            "corners": self.num_corners,
            "samples": self.num_samples,
            "arcs": self.num_arcs,
            "patches": self.num_patches,
            "quad_patches": int(self.is_quad.sum()),
            "tjunctions": self.num_tjunctions,
            "genus": self.genus,
        }
        if self.num_boundary_loops:
            out["boundary_loops"] = self.num_boundary_loops
        return out

    @property
    def named_corners(self) -> list[int]:
        """Corners of valence 2 (boundary corners named explicitly, see ``corners``)."""
        return [c for c in self._marked if self.valence[c] == 2]

    def to_dict(self) -> dict:
        """``num_nodes`` and ``polygons``; open layouts add ``boundary_loops`` and the valence-2
        ``corners``, layouts with T-junctions ``tjunctions`` (``[[node, patch], ...]``)."""
        out = {"num_nodes": self.num_nodes, "polygons": self.polygons}
        if self.num_boundary_loops:
            out["boundary_loops"] = self.num_boundary_loops
            out["corners"] = self.named_corners
        if self.tjunctions:
            out["tjunctions"] = [[v, p] for v, p in self.tjunctions.items()]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Layout:
        tj = data.get("tjunctions", [])
        if not isinstance(tj, list) or not all(isinstance(x, list) and len(x) == 2 for x in tj):
            raise LayoutError("layout tjunctions must be a list of [node, patch] pairs")
        nodes = [int(v) for v, _ in tj]
        if len(set(nodes)) != len(nodes):
            v = next(v for v in nodes if nodes.count(v) > 1)
            raise LayoutError(f"T-junction node {v} is listed twice")
        loops = int(data.get("boundary_loops", 0))
        layout = cls(
            int(data["num_nodes"]),
            data["polygons"],
            data.get("corners", ()),
            loops > 0,
            {int(v): int(p) for v, p in tj},
        )
        if layout.num_boundary_loops != loops:
            raise LayoutError(
                f"layout has {layout.num_boundary_loops} boundary loops, its file says {loops}"
            )
        return layout
