"""A valid embedding for given corner positions, when plain projection fails (paper Section 7.1
"Noise", Appendix C).

Projecting a cage corner by corner and joining the corners by geodesics can give crossing arcs
or a broken cyclic order (noisy surfaces, coarse cages, corners moved past each other). The paper
points to any embedding procedure that guarantees validity, e.g. Born et al. 2021 ("Layout
Embedding via Combinatorial Optimization"); this module follows their construction:

* **Routing mesh.** A refinable copy of the surface's triangulation, subdivided 1-to-4 at the
  edge midpoints, with every corner inserted as a vertex (inside its face:
  :func:`routable_corners`). Arcs are routed as vertex paths of it: two such paths can only
  meet at a vertex, so paths with disjoint inner vertices never cross. The
  mesh's own vertices are obstacles that no path passes through, so consecutive path edges lie
  in one face or in two faces across an edge (no path needs a fan of faces around a vertex).
* **One arc at a time**, by A* over the *free* vertices (neither a mesh vertex, a corner nor on
  an embedded path), from the sector of its first corner to the sector of its last one given by
  the layout's rotation: the arc leaves a corner between the already embedded arcs that the
  rotation puts before and after it. Edge costs are lengths, raised away from the arc's
  projected (invalid) path, so that the result stays close to what the cage meant, and next to
  other paths, so that arcs keep apart where there is room.
* **Refinement.** After each path, every edge that joins two blocked vertices without being a
  path edge is split at its midpoint. Then every sector of every corner has a free vertex, and
  the free vertices of each region of the surface minus the embedded paths are connected:
  whenever a path exists on the surface, the search finds one.
* **Order.** The arcs of a spanning tree of the layout graph first (shortest first), then the
  others: the complement of an embedded forest is connected, and each further arc joins two
  sectors on one boundary walk of the region it lies in.

Non-crossing arcs with the layout's cyclic order at every corner on a surface of the layout's
genus cut it into disks that are the layout's patches (an Euler characteristic count), so the
result is valid. On a surface of genus 0 the order above always succeeds; on higher genus an arc
can close a region the wrong way round a handle, and the search then reports the arc it cannot
route (one line).

A routed arc becomes a chain of nodes, one at each path vertex (pushed off mesh edges by less
than any other path comes near), with sleeves made of the faces its path edges lie in, so the
piecewise-geodesic embedding reproduces the paths (each segment is one straight piece in a
face). :class:`RoutedArcs` cuts embeddings with fewer nodes from the same paths; checking those
needs the overlay, one stage up (:func:`layoutopt.start.initial.thinned`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt._kernels.union_find import union
from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import EmbeddingError
from layoutopt.layout.layout import Layout
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import (
    NODE_MARGIN,
    SurfacePoints,
    barycentric,
    push_inside,
    triangle_barycentric,
)

#: Cost factor of routing-mesh edges away from an arc's projected path (1 + this): strong
#: enough that an arc follows its projection where the projection is free, weak enough that
#: it takes a short detour around a conflict rather than a long one along the projection.
OFF_GUIDE_PENALTY = 2.0

#: Cost factor of routing-mesh vertices next to another path or a corner (1 + this): arcs keep
#: a vertex apart where they can, instead of hugging each other through ever finer splits.
CROWD_PENALTY = 2.0

#: Barycentric distance below which two corners in one face are one point for the router.
SAME_POINT = 1e-9

#: Barycentric coordinate below which a corner is inserted on a routing-mesh edge, not inside
#: a triangle.
ON_EDGE_EPS = 1e-9


def repair_embedding(embedding: Embedding) -> Embedding:
    """A valid embedding of ``embedding``'s layout with the same corners (see the module
    docstring): :func:`route_arcs` with a sample node at every path vertex.

    Parameters
    ----------
    embedding : Embedding
        Any embedding, typically an invalid projection: its corners are kept where they are, its
        paths serve as guides.

    Returns
    -------
    Embedding
        Same corners (first, in their old order), a sample node at every vertex of each routed
        arc, sleeves that reproduce the routes; a new :class:`Layout` with the same patches.

    Raises
    ------
    EmbeddingError
        The surface has a boundary, or an arc cannot be routed (higher genus; the message names
        the arc).

    Examples
    --------
    >>> _, emb = embed_cage(noisy_mesh, Vc, polys, transform=True)
    >>> build_overlay(emb).is_valid
    False
    >>> build_overlay(repair_embedding(emb)).is_valid
    True
    """
    return route_arcs(embedding).embedding()


def route_arcs(embedding: Embedding) -> RoutedArcs:
    """Route every arc of ``embedding``'s layout between its corners (module docstring).

    Raises
    ------
    EmbeddingError
        As :func:`repair_embedding`.
    """
    mesh, lay = embedding.mesh, embedding.layout
    if mesh.boundary_loops:
        raise EmbeddingError("repair needs a closed surface; this one has boundary")
    corners = np.flatnonzero(lay.is_corner)
    router = _Router(mesh, routable_corners(embedding.nodes[corners]), corners)
    lengths = np.bincount(lay.segment_arc, weights=embedding.paths.lengths, minlength=lay.num_arcs)
    sleeves = embedding.sleeves
    tree, generators, cotree = arc_order(lay, lengths)
    for a in tree + generators + cotree:
        guide = np.unique(np.concatenate([sleeves[s] for s in lay.arc_segments[a]]))
        router.route(lay, a, guide, keep_connected=a in generators)
    return router.routed(lay)


def routable_corners(points: SurfacePoints) -> SurfacePoints:
    """``points`` with those on an edge or a vertex of their face moved into it by
    ``NODE_MARGIN`` (:func:`~layoutopt.surface.points.push_inside`), the others unchanged.

    A corner's routing vertex must lie inside its own face: on a mesh edge its paths could leave
    into the next face (a sleeve that does not start at the corner's face), on a mesh edge's
    midpoint or a mesh vertex it would coincide with a routing vertex (zero-length routing
    edges). The library places nodes at least ``NODE_MARGIN`` inside their faces
    (:data:`~layoutopt.surface.points.NODE_MARGIN`), so only corners from elsewhere (a loaded or
    transferred embedding) move, by at most that margin.

    Corners that coincide (a projection far off sends several nodes to the closest point of one
    mesh vertex, which the push then maps to one point) would become one routing vertex with a
    zero-length edge to the other, and the arcs leaving them would cross: every further corner
    on one point moves towards its face's centroid by another ``NODE_MARGIN`` of the way.

    Parameters
    ----------
    points : SurfacePoints
        ``(k,)`` corners.

    Returns
    -------
    SurfacePoints
        ``(k,)``: the same faces; barycentrics at least ``NODE_MARGIN`` where they were less,
        no two corners on one point.
    """
    bary = points.bary.copy()
    low = bary.min(axis=1) < NODE_MARGIN
    if low.any():
        bary[low] = push_inside(bary[low], NODE_MARGIN)
    key = np.column_stack([points.face, np.round(bary / SAME_POINT)])
    _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
    group = group.ravel()
    for g in np.flatnonzero(np.bincount(group) > 1):
        members = np.flatnonzero(group == g)
        b = bary[first[g]]
        # towards the centroid, or towards a corner of the face for a corner at its centroid
        target = np.full(3, 1 / 3) if np.abs(b - 1 / 3).max() > NODE_MARGIN else np.eye(3)[0]
        for j, i in enumerate(members[1:], start=1):
            bary[i] = (1 - j * NODE_MARGIN) * b + j * NODE_MARGIN * target
    return SurfacePoints(points.face.copy(), bary)


@dataclass
class RoutedArcs:
    """Arcs routed by :func:`route_arcs`, from which embeddings of any sample density are cut.

    Per arc ``a`` with ``k_a`` inner path vertices (the path runs corner, inner vertices,
    corner):

    Attributes
    ----------
    mesh : TriMesh
    layout : Layout
        The layout routed (its samples are not used).
    corners : SurfacePoints
        The corners, in the order of ``np.flatnonzero(layout.is_corner)``.
    faces, bary : list of (k_a,) int64 and (k_a, 3) float64 arrays
        Where each inner path vertex goes as a node (pushed inside its face, see
        :meth:`_Router._node_bary`).
    walks : list of (w_a,) int64 arrays
        The faces the path runs through, in order.
    cuts : list of (k_a + 2,) int64 arrays
        Index in ``walks[a]`` of the face of each path vertex (corners included): the sleeve of
        the piece between path vertices ``i < j`` is ``walks[a][cuts[i] : cuts[j] + 1]``.
    points : list of (k_a + 2, 3) float64 arrays
        The path vertices (corners included).
    arclength : list of (k_a + 2,) float64 arrays
        Length along the path at each path vertex.
    """

    mesh: TriMesh
    layout: Layout
    corners: SurfacePoints
    faces: list[np.ndarray]
    bary: list[np.ndarray]
    walks: list[np.ndarray]
    cuts: list[np.ndarray]
    points: list[np.ndarray]
    arclength: list[np.ndarray]

    def embedding(self, keep: Sequence[np.ndarray] | None = None) -> Embedding:
        """The embedding with a node at the kept inner path vertices.

        Parameters
        ----------
        keep : list of (k_a,) bool arrays, optional
            Inner path vertices that become sample nodes, at least one per arc; all by default
            (the embedding then reproduces the paths exactly).

        Returns
        -------
        Embedding
            Corners first (in the old order), then the samples arc by arc; the T-junctions kept.
        """
        return self.embedding_with_pieces(keep)[0]

    def embedding_with_pieces(
        self, keep: Sequence[np.ndarray] | None = None
    ) -> tuple[Embedding, np.ndarray]:
        """:meth:`embedding`, and per segment of it ``(arc, i, j)``: the routed arc and the path
        vertices ``i < j`` (0 and ``k_a + 1`` are the corners) the segment joins, ``(S, 3)``."""
        lay = self.layout
        corner_ids = np.flatnonzero(lay.is_corner)
        new_id = {int(c): i for i, c in enumerate(corner_ids)}
        faces, barys = [self.corners.face], [self.corners.bary]
        piece_of = {}
        count = len(corner_ids)
        chains = []
        for a in range(lay.num_arcs):
            k = len(self.faces[a])
            mask = np.ones(k, bool) if keep is None else np.asarray(keep[a], bool)
            if mask.shape != (k,) or not mask.any():
                raise EmbeddingError(f"repair: arc {a} needs a mask of {k} entries, one kept")
            inner = np.flatnonzero(mask)
            faces.append(self.faces[a][inner])
            barys.append(self.bary[a][inner])
            chain = lay.arcs[a]
            ids = [new_id[int(chain[0])], *range(count, count + len(inner)), new_id[int(chain[-1])]]
            count += len(inner)
            chains.append(ids)
            pos = np.concatenate([[0], inner + 1, [k + 1]])
            cut = self.cuts[a][pos]
            for x, y, i, j, ci, cj in zip(ids, ids[1:], pos, pos[1:], cut, cut[1:]):
                sl = self.walks[a][ci : cj + 1]
                piece_of[(x, y)] = (sl, (a, i, j))
                piece_of[(y, x)] = (sl[::-1], (a, i, j))
        nodes = SurfacePoints(np.concatenate(faces), np.concatenate(barys))
        polygons = []
        for cycle in lay.patches:
            poly: list[int] = []
            for arc, sign in cycle:
                poly += (chains[arc] if sign > 0 else chains[arc][::-1])[:-1]
            polygons.append(poly)
        layout = Layout(
            count, polygons, tjunctions={new_id[v]: p for v, p in lay.tjunctions.items()}
        )
        pieces = [piece_of[(int(a), int(b))] for a, b in layout.segments]
        emb = Embedding(self.mesh, layout, nodes, [sl for sl, _ in pieces])
        return emb, np.array([p for _, p in pieces], np.int64).reshape(-1, 3)


def arc_order(layout: Layout, lengths: np.ndarray) -> tuple[list[int], list[int], list[int]]:
    """The arcs split for routing (a tree-cotree decomposition), each part shortest first.

    Returns
    -------
    tree : list of int
        A spanning tree of the corner graph (Kruskal on ``lengths``).
    generators : list of int
        The ``2 g`` arcs that are neither in ``tree`` nor in ``cotree``: with ``tree`` they cut
        the surface into one disk, so each must leave the region it is routed in connected.
    cotree : list of int
        Arcs whose patch-to-patch duals form a spanning tree of the patches: each splits a disk.
    """
    sides = layout.segment_sides()[[s[0] for s in layout.arc_segments]]
    order = np.argsort(lengths, kind="stable")
    corners = np.arange(int(layout.num_nodes))
    patches = np.arange(layout.num_patches)
    tree, rest = [], []
    for a in order:
        chain = layout.arcs[a]
        (tree if union(corners, int(chain[0]), int(chain[-1])) else rest).append(int(a))
    generators, cotree = [], []
    for a in rest:
        (cotree if union(patches, *(int(x) for x in sides[a])) else generators).append(a)
    return tree, generators, cotree


def _dilate(mesh: TriMesh, VF: sp.csr_matrix, faces: np.ndarray) -> np.ndarray:
    """(m,) bool: the faces sharing a vertex with ``faces`` (ids or an (m,) bool mask);
    ``VF`` is :func:`_vertex_faces`."""
    hit = np.zeros(mesh.num_vertices, bool)
    hit[mesh.F[faces].ravel()] = True
    return np.asarray(VF.T @ hit, dtype=bool)


def _vertex_faces(mesh: TriMesh) -> sp.csr_matrix:
    m = mesh.num_faces
    rows = mesh.F.ravel()
    cols = np.repeat(np.arange(m), 3)
    return sp.csr_matrix((np.ones(3 * m, np.int8), (rows, cols)), shape=(mesh.num_vertices, m))


class _Router:
    """The routing mesh (a refinement of ``mesh`` whose triangles each lie in one face of it),
    the embedded paths and the sectors at the corners.

    Vertices ``0 .. n-1`` are the mesh's, ``n + e`` the midpoint of edge ``e``; later ones are
    corners and split points. ``tris`` are counter-clockwise like the mesh's faces;
    ``tri_face`` is the mesh face containing each.
    """

    def __init__(self, mesh: TriMesh, corner_points: SurfacePoints, corner_ids: np.ndarray):
        self.mesh = mesh
        self.VF = _vertex_faces(mesh)
        # The 1-to-4 midpoint subdivision of the mesh: vertex n + e is the midpoint of edge e.
        n, F, FE = mesh.num_vertices, mesh.F, mesh.FE + mesh.num_vertices
        mid = 0.5 * (mesh.V[mesh.E[:, 0]] + mesh.V[mesh.E[:, 1]])
        self.X: list[tuple[float, float, float]] = [
            tuple(x) for x in np.concatenate([mesh.V, mid]).tolist()
        ]
        # corner triangles at F[:, 0], F[:, 1], F[:, 2], then the middle one (counter-clockwise)
        T = np.stack(
            [
                np.stack([F[:, 0], FE[:, 0], FE[:, 2]], 1),
                np.stack([FE[:, 0], F[:, 1], FE[:, 1]], 1),
                np.stack([FE[:, 2], FE[:, 1], F[:, 2]], 1),
                FE,
            ],
            axis=1,
        ).reshape(-1, 3)
        self.tris: list[list[int]] = T.tolist()
        self.tri_face: list[int] = np.repeat(np.arange(mesh.num_faces), 4).tolist()
        self.face_tris: list[list[int]] = [[4 * f + i for i in range(4)] for f in range(len(F))]
        nv = len(self.X)
        self.vtris: list[set[int]] = [set() for _ in range(nv)]
        self.edge_tris: dict[tuple[int, int], list[int]] = {}
        for t, (a, b, c) in enumerate(self.tris):
            for v in (a, b, c):
                self.vtris[v].add(t)
            for e in ((a, b), (b, c), (c, a)):
                self.edge_tris.setdefault(_key(*e), []).append(t)
        self.nbrs: list[set[int]] = [set() for _ in range(nv)]
        for a, b in self.edge_tris:
            self.nbrs[a].add(b)
            self.nbrs[b].add(a)
        # Mesh vertices are obstacles: paths run through points on edges and inside faces only,
        # so consecutive path edges lie in the same face or in two faces across an edge.
        self.blocked: list[bool] = [True] * n + [False] * len(mid)
        #: corners and path vertices (blocked, unlike mesh vertices, by the layout)
        self.taken: list[bool] = [False] * nv
        self.path_edges: set[tuple[int, int]] = set()
        #: per corner vertex: {segment id: the path vertex next to the corner}
        self.leaving: dict[int, dict[int, int]] = {}
        #: layout node id -> routing vertex, for the corners
        self.vertex_of: dict[int, int] = {}
        #: routed arcs: arc id -> vertex path, corner to corner
        self.paths: dict[int, list[int]] = {}
        self.corner_points = corner_points
        self.corner_ids = corner_ids
        P = corner_points.positions(mesh)
        for node, f, x in zip(corner_ids.tolist(), corner_points.face.tolist(), P):
            v = self._insert(f, x)
            self.vertex_of[node] = v
            self.blocked[v] = self.taken[v] = True
            self.leaving[v] = {}
        for v in list(self.leaving):
            self._separate(v)

    # ------------------------------------------------------------------ mesh edits
    def _new_vertex(self, x) -> int:
        self.X.append(tuple(float(c) for c in x))
        self.vtris.append(set())
        self.nbrs.append(set())
        self.blocked.append(False)
        self.taken.append(False)
        return len(self.X) - 1

    def _new_tri(self, verts: list[int], face: int) -> int:
        self.tris.append(verts)
        self.tri_face.append(face)
        self.face_tris[face].append(len(self.tris) - 1)
        for v in verts:
            self.vtris[v].add(len(self.tris) - 1)
        return len(self.tris) - 1

    def _link(self, a: int, b: int, tris: list[int]) -> None:
        self.edge_tris[_key(a, b)] = tris
        self.nbrs[a].add(b)
        self.nbrs[b].add(a)

    def _replace(self, e: tuple[int, int], old: int, new: int) -> None:
        lst = self.edge_tris[_key(*e)]
        lst[lst.index(old)] = new

    def _insert(self, face: int, x: np.ndarray) -> int:
        """A vertex at ``x`` (a point of mesh face ``face``) in the routing triangle holding it."""
        best, bary = -1, None
        for t in self.face_tris[face]:
            T = np.array([self.X[v] for v in self.tris[t]])
            b = triangle_barycentric(T[None], np.asarray(x)[None])[0]
            if bary is None or b.min() > bary.min():
                best, bary = t, b
        a, b, c = self.tris[best]
        if bary.min() < ON_EDGE_EPS:
            i = int(np.argmin(bary))  # the point lies on the edge opposite corner i
            p, q = (a, b, c)[(i + 1) % 3], (a, b, c)[(i + 2) % 3]
            return self._split(p, q, x)
        m = self._new_vertex(x)
        t = best
        self.tris[t] = [a, b, m]
        self.vtris[c].discard(t)
        self.vtris[m].add(t)
        t1 = self._new_tri([b, c, m], face)
        t2 = self._new_tri([c, a, m], face)
        self._replace((b, c), t, t1)
        self._replace((c, a), t, t2)
        self._link(a, m, [t, t2])
        self._link(b, m, [t, t1])
        self._link(c, m, [t1, t2])
        return m

    def _split(self, a: int, b: int, x=None) -> int:
        """Split edge ``a``-``b`` at ``x`` (its midpoint by default); return the new vertex."""
        if x is None:
            x = tuple((p + q) / 2 for p, q in zip(self.X[a], self.X[b]))
        m = self._new_vertex(x)
        tris = self.edge_tris.pop(_key(a, b))
        self.nbrs[a].discard(b)
        self.nbrs[b].discard(a)
        self._link(a, m, [])
        self._link(b, m, [])
        for t in tris:
            verts = self.tris[t]
            i = next(j for j in range(3) if {verts[j], verts[(j + 1) % 3]} == {a, b})
            p, q, o = verts[i], verts[(i + 1) % 3], verts[(i + 2) % 3]
            self.tris[t] = [p, m, o]
            self.vtris[q].discard(t)
            self.vtris[m].add(t)
            t1 = self._new_tri([m, q, o], self.tri_face[t])
            self._replace((q, o), t, t1)
            self.edge_tris[_key(p, m)].append(t)
            self.edge_tris[_key(m, q)].append(t1)
            self._link(m, o, [t, t1])
        return m

    def _separate(self, v: int) -> None:
        """Split every edge from blocked vertex ``v`` to another blocked vertex that is not a
        path edge (the refinement rule of the module docstring)."""
        for w in list(self.nbrs[v]):
            if self.blocked[w] and _key(v, w) not in self.path_edges:
                self._split(v, w)

    # ------------------------------------------------------------------ routing
    def ring(self, c: int) -> list[int]:
        """Neighbours of ``c`` counter-clockwise seen from outside."""
        succ = {}
        for t in self.vtris[c]:
            verts = self.tris[t]
            i = verts.index(c)
            succ[verts[(i + 1) % 3]] = verts[(i + 2) % 3]
        start = next(iter(succ))
        out = [start]
        while succ[out[-1]] != start:
            out.append(succ[out[-1]])
        return out

    def sector(self, lay: Layout, node: int, seg: int) -> list[int]:
        """Free neighbours of corner ``node`` through which segment ``seg`` may leave it: between
        the embedded segments the rotation puts before and after it."""
        c = self.vertex_of[node]
        rot = [int(s) for s in lay.rotation[node]]
        done = self.leaving[c]
        ring = self.ring(c)
        if done:
            i = rot.index(seg)
            nxt = next(
                rot[(i + k) % len(rot)]
                for k in range(1, len(rot))
                if rot[(i + k) % len(rot)] in done
            )
            prv = next(
                rot[(i - k) % len(rot)]
                for k in range(1, len(rot))
                if rot[(i - k) % len(rot)] in done
            )
            lo, hi = ring.index(done[prv]), ring.index(done[nxt])
            span = (hi - lo) % len(ring) or len(ring)
            ring = [ring[(lo + k) % len(ring)] for k in range(1, span)]
        return [w for w in ring if not self.blocked[w]]

    def route(self, lay: Layout, arc: int, guide: np.ndarray, keep_connected: bool = False):
        """Route ``arc`` (A*, see the module docstring), block its vertices and refine.

        Parameters
        ----------
        guide : (g,) int array
            Mesh faces of the arc's projected path; routes are cheaper there.
        keep_connected : bool
            The arc must not cut its region in two (a generator on a surface of higher genus,
            :func:`arc_order`): a route that does is undone and the search repeated inside
            ever wider strips of faces around the guide, whose routes follow its homotopy class.
        """
        chain = lay.arcs[arc]
        ends = (int(chain[0]), int(chain[-1]))
        strips = [None] + ([1, 2, 4, 8] if keep_connected else [])
        faces = np.zeros(self.mesh.num_faces, bool)
        faces[guide] = True
        near = _dilate(self.mesh, self.VF, faces)
        for width in strips:
            allowed = None
            if width is not None:
                allowed = faces
                for _ in range(width):
                    allowed = _dilate(self.mesh, self.VF, allowed)
            path = self._search_arc(lay, arc, near, allowed)
            if path is None:
                continue
            self._commit(lay, arc, path)
            if not keep_connected or self._free_components() == 1:
                return
            self._undo(lay, arc, path)
        raise EmbeddingError(
            f"repair: arc {arc} (corners {ends[0]} and {ends[1]}) cannot be routed without "
            "crossing the arcs routed before it"
            + (" or cutting its region in two" if keep_connected else "")
        )

    def _search_arc(self, lay: Layout, arc: int, near: np.ndarray, allowed):
        chain = lay.arcs[arc]
        segs = lay.arc_segments[arc]
        u, v = self.vertex_of[int(chain[0])], self.vertex_of[int(chain[-1])]
        start = self.sector(lay, int(chain[0]), int(segs[0]))
        if u == v:
            # A loop: fix where it leaves so that its return sector sees that end too.
            start = start[:1]
            self.leaving[u][int(segs[0])] = start[0]
            self.blocked[start[0]] = True
        end = set(self.sector(lay, int(chain[-1]), int(segs[-1])))
        if u == v:
            self.blocked[start[0]] = False
            del self.leaving[u][int(segs[0])]
        return self._search(u, v, start, end, near, allowed)

    def _commit(self, lay: Layout, arc: int, path: list[int]) -> None:
        segs = lay.arc_segments[arc]
        self.paths[arc] = path
        for w in path[1:-1]:
            self.blocked[w] = self.taken[w] = True
        for p, q in zip(path, path[1:]):
            self.path_edges.add(_key(p, q))
        self.leaving[path[0]][int(segs[0])] = path[1]
        self.leaving[path[-1]][int(segs[-1])] = path[-2]
        for w in path[1:-1]:
            self._separate(w)

    def _undo(self, lay: Layout, arc: int, path: list[int]) -> None:
        """Take back :meth:`_commit` (the refinement it caused stays: it only adds vertices)."""
        segs = lay.arc_segments[arc]
        del self.paths[arc]
        for w in path[1:-1]:
            self.blocked[w] = self.taken[w] = False
        for p, q in zip(path, path[1:]):
            self.path_edges.discard(_key(p, q))
        del self.leaving[path[0]][int(segs[0])]
        del self.leaving[path[-1]][int(segs[-1])]

    def _free_components(self) -> int:
        """Connected components of the free vertices (the regions, by the refinement rule)."""
        free = ~np.array(self.blocked)
        E = np.array(list(self.edge_tris), np.int64)
        E = E[free[E[:, 0]] & free[E[:, 1]]]
        n = len(free)
        A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
        _, label = connected_components(A, directed=False)
        return len(np.unique(label[free]))

    def _search(self, u: int, v: int, start: list[int], end: set[int], guide, allowed=None):
        """A* from ``u`` through ``start`` and free vertices to ``end`` and ``v``; with
        ``allowed`` (per mesh face) only through vertices of allowed faces."""
        X, blocked, nbrs = self.X, self.blocked, self.nbrs
        if allowed is not None:
            tf, vtris = self.tri_face, self.vtris
            ok = [w for w in start if any(allowed[tf[t]] for t in vtris[w])]
            start = ok
        xv = X[v]
        goal = -1
        dist: dict[int, float] = {}
        prev: dict[int, int] = {}
        heap = []
        for w in start:
            g = math.dist(X[u], X[w]) * self._factor(w, guide)
            if g < dist.get(w, math.inf):
                dist[w], prev[w] = g, u
                heapq.heappush(heap, (g + math.dist(X[w], xv), g, w))
        done = set()
        best_goal = math.inf
        while heap:
            _, g, x = heapq.heappop(heap)
            if x == goal:
                break
            if x in done:
                continue
            done.add(x)
            if x in end:
                gg = g + math.dist(X[x], xv)
                if gg < best_goal:
                    best_goal, prev[goal] = gg, x
                    heapq.heappush(heap, (gg, gg, goal))
            for y in nbrs[x]:
                if blocked[y] or y in done:
                    continue
                if allowed is not None and not any(allowed[tf[t]] for t in vtris[y]):
                    continue
                gy = g + math.dist(X[x], X[y]) * self._factor(y, guide)
                if gy < dist.get(y, math.inf):
                    dist[y], prev[y] = gy, x
                    heapq.heappush(heap, (gy + math.dist(X[y], xv), gy, y))
        else:
            return None
        path = [v]
        x = prev[goal]
        while x != u:
            path.append(x)
            x = prev[x]
        path.append(u)
        return path[::-1]

    def _factor(self, w: int, guide: np.ndarray) -> float:
        """Cost factor of entering vertex ``w``: 1 on the arc's guide faces, more away from
        them and next to other paths."""
        tf = self.tri_face
        inside = any(guide[tf[t]] for t in self.vtris[w])
        crowded = any(self.taken[y] for y in self.nbrs[w])
        return (1.0 if inside else 1.0 + OFF_GUIDE_PENALTY) * (1.0 + CROWD_PENALTY * crowded)

    # ------------------------------------------------------------------ output
    def routed(self, lay: Layout) -> RoutedArcs:
        """The routed paths as :class:`RoutedArcs`: nodes pushed inside, face walks, cuts."""
        mesh = self.mesh
        faces, barys, walks, cuts, points, arclength = [], [], [], [], [], []
        for a in range(lay.num_arcs):
            path = self.paths[a]
            # the mesh face each path edge lies in; inner vertex i sits in the face of edge i - 1
            g = [self.tri_face[self.edge_tris[_key(p, q)][0]] for p, q in zip(path, path[1:])]
            walk, cut = [g[0]], [0]
            for i in range(1, len(path) - 1):
                cut.append(len(walk) - 1)
                walk += _faces_between(mesh, g[i - 1], g[i])
            cut.append(len(walk) - 1)
            f = np.array(g[:-1], np.int64)
            faces.append(f)
            barys.append(self._node_bary(path, f))
            walks.append(np.array(walk, np.int64))
            cuts.append(np.array(cut, np.int64))
            X = np.array([self.X[w] for w in path])
            points.append(X)
            arclength.append(
                np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
            )
        return RoutedArcs(
            mesh, lay, self.corner_points, faces, barys, walks, cuts, points, arclength
        )

    def _node_bary(self, path: list[int], f: np.ndarray) -> np.ndarray:
        """Barycentrics in faces ``f`` of the inner vertices of ``path``, pushed inside.

        A vertex on a mesh edge moves into its face by at most a quarter of its clearance
        (:meth:`_clearance`), which no other path comes closer than; ``NODE_MARGIN`` where that
        is less.
        """
        mesh = self.mesh
        inner = path[1:-1]
        X = np.array([self.X[w] for w in inner])
        bary = np.clip(barycentric(mesh, f, X), 0.0, 1.0)
        C = mesh.V[mesh.F[f]]
        reach = np.linalg.norm(C - C.mean(axis=1, keepdims=True), axis=2).max(axis=1)
        clear = np.array([self._clearance(*path[i - 1 : i + 2]) for i in range(1, len(path) - 1)])
        # push_inside moves a point by at most 3 eps times its distance to the face's centroid
        eps = np.minimum(NODE_MARGIN, 0.25 * clear / (3 * reach))
        out = np.empty_like(bary)
        for e in np.unique(eps):
            i = eps == e
            out[i] = push_inside(bary[i], float(e))
        return out

    def _clearance(self, p: int, w: int, q: int) -> float:
        """How far path vertex ``w`` (between ``p`` and ``q``) may move without its path edges
        meeting anything of another path: the distance from ``w`` to the far sides of its
        triangles, and from the far corners of the triangles on ``p``-``w`` and ``w``-``q`` to
        those edges."""
        X = self.X
        best = math.inf
        for t in self.vtris[w]:
            verts = self.tris[t]
            i = verts.index(w)
            best = min(best, _point_segment(X[w], X[verts[(i + 1) % 3]], X[verts[(i + 2) % 3]]))
        for e in (_key(p, w), _key(w, q)):
            for t in self.edge_tris[e]:
                o = next(v for v in self.tris[t] if v not in e)
                best = min(best, _point_line(X[o], X[e[0]], X[e[1]]))
        return best


def _faces_between(mesh: TriMesh, f: int, g: int) -> list[int]:
    """Faces after ``f`` up to ``g``, which contain one path vertex: none when they are the same,
    else ``[g]`` (the vertex lies on their shared edge: paths never pass mesh vertices)."""
    if f == g:
        return []
    if g not in mesh.FF[f]:
        raise EmbeddingError(
            f"repair: faces {f} and {g} of consecutive path edges are not adjacent"
        )
    return [g]


def _point_segment(x, a, b) -> float:
    """Distance from point ``x`` to segment ``a``-``b`` (3-tuples); to ``a`` when the segment
    has length zero."""
    x, a, b = np.asarray(x), np.asarray(a), np.asarray(b)
    d = b - a
    dd = np.dot(d, d)
    s = np.clip(np.dot(x - a, d) / dd, 0.0, 1.0) if dd > 0 else 0.0
    return float(np.linalg.norm(a + s * d - x))


def _point_line(x, a, b) -> float:
    """Distance from point ``x`` to the line through ``a`` and ``b``; to ``a`` when they
    coincide."""
    x, a, b = np.asarray(x), np.asarray(a), np.asarray(b)
    d = b - a
    n = np.linalg.norm(d)
    return float(np.linalg.norm(np.cross(x - a, d)) / n) if n > 0 else float(np.linalg.norm(x - a))


def _key(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)
