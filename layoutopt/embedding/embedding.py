"""Embedding state: a layout's nodes as surface points and each segment's sleeve (homotopy class).

The sleeve of a segment (its ordered faces) *is* its homotopy class (paper Section 3.1; see
``docs/architecture.md``); the piecewise-geodesic paths are derived from nodes + sleeves by the
geodesic engine and cached.
The JSON form stores exactly that state, so a run can be checkpointed and resumed bitwise.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from layoutopt.embedding.boundary import (
    boundary_locations,
    boundary_paths,
    boundary_tangents,
    take_sleeves,
    walk_boundary_nodes,
)
from layoutopt.embedding.creases import (
    crease_paths,
    feature_arcs,
    normalized_sleeves,
    segment_ends,
    sides_to_fix,
    walk_crease_nodes,
)
from layoutopt.embedding.geodesic import GeodesicSolver, PathSet, sleeves_from_polylines
from layoutopt.embedding.trace import trace_many
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.files import atomic_write_json
from layoutopt.io import CAGE_FORMAT, read_cage_json, read_json
from layoutopt.layout.cage import load_cage, project_cage
from layoutopt.layout.layout import Layout
from layoutopt.layout.tjunctions import compact_tjunctions, mark_tjunctions
from layoutopt.surface.creases import attach_creases, creases_of
from layoutopt.surface.features import FeatureCurves
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints

FORMAT = "layoutopt-embedding"
VERSION = 1


def mesh_fingerprint(mesh: TriMesh) -> str:
    """Hash of the face array: an embedding is tied to one mesh's combinatorics."""
    return face_fingerprint(mesh.F)


def face_fingerprint(F: np.ndarray) -> str:
    """Hash of an ``(m, 3)`` face array (what :func:`mesh_fingerprint` gives its mesh)."""
    return hashlib.sha256(np.ascontiguousarray(F, dtype=np.int64).tobytes()).hexdigest()[:16]


class Embedding:
    """Nodes of a :class:`Layout` on a :class:`TriMesh`, with one sleeve per layout segment.

    Parameters
    ----------
    mesh : TriMesh
    layout : Layout
    nodes : SurfacePoints
        ``layout.num_nodes`` points.
    sleeves : list of (k_s,) int arrays, or CSR ``(faces, offsets)``, optional
        Per segment (``layout.segments`` order) a face walk from its first node's face to its
        second node's face (consecutive faces adjacent); the geodesic engine shortens it.
    paths : PathSet, optional
        Already shortened paths of the segments (instead of ``sleeves``).
    solver : GeodesicSolver, optional
        The geodesic engine of ``mesh``; built when omitted, and shared with every embedding
        derived from this one.

    Examples
    --------
    >>> layout, emb = embed_cage(mesh, Vc, polys, transform=True)
    >>> moved = emb.moved(0.01 * np.ones((layout.num_nodes, 2)))
    >>> moved.paths.lengths.sum()
    """

    def __init__(
        self,
        mesh: TriMesh,
        layout: Layout,
        nodes: SurfacePoints,
        sleeves=None,
        paths: PathSet | None = None,
        solver: GeodesicSolver | None = None,
    ):
        if (sleeves is None) == (paths is None):
            raise EmbeddingError("an embedding takes exactly one of sleeves and paths")
        self.mesh = mesh
        self.layout = layout
        self.nodes = nodes
        self.solver = solver if solver is not None else GeodesicSolver(mesh)
        self._sleeves = sleeves
        self._paths = paths
        self._check_nodes()

    def _check_nodes(self) -> None:
        mesh, lay, nodes = self.mesh, self.layout, self.nodes
        if len(nodes) != lay.num_nodes:
            raise EmbeddingError(
                f"embedding has {len(nodes)} node points for {lay.num_nodes} nodes"
            )
        if nodes.face.min() < 0 or nodes.face.max() >= mesh.num_faces:
            raise EmbeddingError("a node's face index is outside the mesh")
        finite = np.isfinite(nodes.bary).all(axis=1)
        if not finite.all():
            raise EmbeddingError(
                f"node {int(np.flatnonzero(~finite)[0])} has a non-finite coordinate"
            )
        if (nodes.bary < 0).any() or np.abs(nodes.bary.sum(1) - 1).max() > 1e-9:
            raise EmbeddingError("node barycentric coordinates must be >= 0 and sum to 1")
        if mesh.boundary_loops or lay.num_boundary_loops:
            if lay.num_boundary_loops != mesh.boundary_loops:
                raise LayoutError(
                    f"layout has {lay.num_boundary_loops} boundary loop(s), the surface "
                    f"{mesh.boundary_loops}"
                )
            boundary_locations(mesh, nodes, self.boundary_nodes)

    @property
    def boundary_nodes(self) -> np.ndarray:
        """Ids of the nodes on the layout's boundary loops (boundary points, on boundary edges)."""
        return np.flatnonzero(self.layout.is_boundary_node)

    def boundary_tangents(self) -> np.ndarray:
        """(N, 2) unit direction of the surface boundary at each boundary node, forward along its
        loop in the node's face frame; zero rows for the other nodes. A boundary node moves only
        along it (:meth:`moved_with_transport`)."""
        T = np.zeros((self.layout.num_nodes, 2))
        ids = self.boundary_nodes
        if len(ids):
            T[ids] = boundary_tangents(self.mesh, self.nodes, ids)
        return T

    # ------------------------------------------------------------------ derived
    @property
    def paths(self) -> PathSet:
        """:class:`~layoutopt.embedding.geodesic.PathSet` of all segments (computed once)."""
        if self._paths is None:
            lay = self.layout
            special = self._special_segments()
            if not special.any():
                self._paths = self._geodesics(np.arange(lay.num_segments), self._sleeves)
            else:
                # geodesics inside their sleeves; boundary arcs along the boundary and crease
                # segments along their feature curve (their stored sleeves are derived data and
                # are not needed)
                inner = np.flatnonzero(~special)
                sl = take_sleeves(self._sleeves, lay.num_segments, inner)
                self._paths = self._merged(
                    self._geodesics(inner, sl) if len(inner) else None, self.nodes
                )
        return self._paths

    # ------------------------------------------------------------------ feature curves
    def _crease_state(self):
        """``(graph, ids, edges, pinned)``: the mesh's crease graph
        (:func:`~layoutopt.surface.creases.creases_of`), the crease nodes and their edges, and
        the nodes pinned at feature corners; ``None`` without a crease graph."""
        if not hasattr(self, "_creases"):
            cg = creases_of(self.mesh)
            if cg is None:
                self._creases = None
            else:
                e, _ = cg.locate(self.nodes)
                ids = np.flatnonzero(e >= 0)
                pinned = np.flatnonzero(cg.pinned(self.nodes) & (e < 0))
                self._creases = (cg, ids, e[ids], pinned)
        return self._creases

    def _feature_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(arcs (A,), segments (S,), curve (A,))``: the feature arcs and their crease segments
        (bool) and each feature arc's curve (:func:`~layoutopt.embedding.creases.feature_arcs`;
        none without a crease graph)."""
        if not hasattr(self, "_features"):
            cs = self._crease_state()
            lay = self.layout
            if cs is None or not len(cs[1]):
                self._features = (
                    np.zeros(lay.num_arcs, bool),
                    np.zeros(lay.num_segments, bool),
                    np.full(lay.num_arcs, -1, np.int64),
                )
            else:
                self._features = feature_arcs(cs[0], lay, self.nodes)
        return self._features

    @property
    def feature_arcs(self) -> np.ndarray:
        """(A,) bool: arcs whose nodes all lie on one feature curve (``docs/contracts.md``)."""
        return self._feature_state()[0]

    @property
    def feature_curves(self) -> np.ndarray:
        """(A,) int64: the feature curve of each feature arc, ``-1`` for the other arcs."""
        return self._feature_state()[2]

    @property
    def crease_segments(self) -> np.ndarray:
        """(S,) bool: segments of feature arcs between two crease nodes; their path is the
        curve's polyline between the nodes."""
        return self._feature_state()[1]

    def _special_segments(self) -> np.ndarray:
        """(S,) bool: segments whose path is not a geodesic (boundary and crease segments)."""
        lay = self.layout
        special = self.crease_segments
        if lay.num_boundary_loops:
            special = special | lay.is_boundary_segment
        return special

    @property
    def creases_attached(self) -> bool:
        """The mesh has a crease graph (features on and creases found)."""
        return self._crease_state() is not None

    @property
    def crease_nodes(self) -> np.ndarray:
        """Ids of the nodes on feature curves (crease points, ``docs/contracts.md``)."""
        cs = self._crease_state()
        return np.zeros(0, np.int64) if cs is None else cs[1]

    @property
    def pinned_nodes(self) -> np.ndarray:
        """Ids of the nodes pinned at feature corners (they do not move)."""
        cs = self._crease_state()
        return np.zeros(0, np.int64) if cs is None else cs[3]

    def _node_edges(self) -> np.ndarray:
        """(N,) crease edge of each node, ``-1`` off the creases."""
        out = np.full(self.layout.num_nodes, -1, np.int64)
        cs = self._crease_state()
        if cs is not None:
            out[cs[1]] = cs[2]
        return out

    def constraint_tangents(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(T, on, pinned)``: (N, 2) unit direction of the curve a node is constrained to (the
        surface boundary, :meth:`boundary_tangents`, or its crease edge ``E[e, 0] -> E[e, 1]``)
        in its face's frame, zero rows elsewhere; (N,) bool the constrained nodes; (N,) bool the
        pinned ones. A constrained node moves only along ``T``, a pinned one not at all."""
        N = self.layout.num_nodes
        T = self.boundary_tangents()
        on = np.asarray(self.layout.is_boundary_node, bool).copy()
        pinned = np.zeros(N, bool)
        cs = self._crease_state()
        if cs is not None:
            cg, ids, edges, pin = cs
            if len(ids):
                T[ids] = cg.tangents(edges, self.nodes.face[ids])
                on[ids] = True
            pinned[pin] = True
        return T, on, pinned

    def _geodesics(self, ids: np.ndarray, sleeves, a=None, b=None) -> PathSet:
        """Shortest paths of the segments ``ids`` in ``sleeves`` (theirs, in that order), from
        ``a`` to ``b`` (their nodes by default); at crease nodes each path leaves through the face
        on its side of the node's edge (:mod:`layoutopt.embedding.creases`)."""
        seg = self.layout.segments[ids]
        a = self.nodes[seg[:, 0]] if a is None else a
        b = self.nodes[seg[:, 1]] if b is None else b
        cs = self._crease_state()
        if cs is None or not len(cs[1]):
            return self.solver.shortest_paths(a, b, sleeves)
        cg = cs[0]
        ne = self._node_edges()
        ea, eb = ne[seg[:, 0]], ne[seg[:, 1]]
        sl, a, b = normalized_sleeves(cg, sleeves, a, b, ea, eb)
        return self._fixed_sides(self.solver.shortest_paths(a, b, sl), ea, eb)

    def _fixed_sides(self, paths: PathSet, ea: np.ndarray, eb: np.ndarray) -> PathSet:
        """``paths`` with the segments that cross their crease node's own edge next to the node
        run again from the other side (:func:`~layoutopt.embedding.creases.sides_to_fix`)."""
        cs = self._crease_state()
        if cs is None:
            return paths
        for _ in range(2):
            fix = sides_to_fix(paths, ea, eb)
            if not len(fix):
                break
            sub = paths.select(fix)
            sl, a, b = normalized_sleeves(cs[0], sub.sleeves(), sub.a, sub.b, ea[fix], eb[fix])
            new = self.solver.shortest_paths(a, b, sl)
            keep = np.setdiff1d(np.arange(len(paths)), fix)
            both = PathSet.concatenate([paths.select(keep), new])
            perm = np.empty(len(paths), np.int64)
            perm[keep] = np.arange(len(keep))
            perm[fix] = len(keep) + np.arange(len(fix))
            paths = both.select(perm)
        return paths

    def _merged(self, inner: PathSet | None, nodes: SurfacePoints) -> PathSet:
        """All paths from those of the inner segments (the geodesics, in segment order), the
        boundary paths and the crease paths between ``nodes``."""
        lay = self.layout
        S = lay.num_segments
        kind = np.zeros(S, np.int64)  # 0 geodesic, 1 boundary, 2 crease
        if lay.num_boundary_loops:
            kind[lay.is_boundary_segment] = 1
        kind[self.crease_segments] = 2
        parts = [] if inner is None else [inner]
        order = [np.flatnonzero(kind == 0)] if inner is not None else []
        b = np.flatnonzero(kind == 1)
        seg = lay.segments
        if len(b):
            s = seg[b]
            parts.append(
                boundary_paths(self.solver, nodes[s[:, 0]], nodes[s[:, 1]], lay.boundary_forward[b])
            )
            order.append(b)
        c = np.flatnonzero(kind == 2)
        if len(c):
            s = seg[c]
            cg = self._crease_state()[0]
            parts.append(crease_paths(self.solver, cg, nodes[s[:, 0]], nodes[s[:, 1]]))
            order.append(c)
        both = parts[0] if len(parts) == 1 else PathSet.concatenate(parts)
        perm = np.empty(S, np.int64)
        perm[np.concatenate(order)] = np.arange(S)
        return both.select(perm)

    @property
    def sleeves(self) -> list[np.ndarray]:
        """Per segment the faces of its (shortened) sleeve."""
        return self.paths.sleeves()

    def moved(self, deltas: np.ndarray) -> Embedding:
        """Embedding with every node moved by a tangent vector (see :meth:`moved_with_transport`)."""
        return self.moved_with_transport(deltas)[0]

    def moved_with_transport(
        self, deltas: np.ndarray, vectors: np.ndarray | None = None
    ) -> tuple[Embedding, np.ndarray | None]:
        """Move nodes along straightest geodesics; keep every segment's homotopy class.

        A boundary node moves along the surface boundary instead (paper, Appendix B): by the
        component of its displacement along its boundary edge, walked over successive boundary
        edges (:meth:`boundary_tangents`; the other component is ignored), and its vectors turn
        with the boundary's direction.

        Parameters
        ----------
        deltas : (N, 2) array
            Displacement of each node in its face's frame.
        vectors : (N, 2) array, optional
            Tangent vectors at the old nodes (e.g. the optimizer's first moments), returned
            parallel-transported to the new nodes' frames along the same walks.

        Returns
        -------
        Embedding, (N, 2) array or None

        Raises
        ------
        EmbeddingError
            Malformed moves, or a node off the boundary whose straightest geodesic runs into it.
        """
        deltas = np.asarray(deltas, dtype=np.float64)
        if deltas.shape != (self.layout.num_nodes, 2) or not np.isfinite(deltas).all():
            raise EmbeddingError(
                f"node moves must be finite with shape ({self.layout.num_nodes}, 2)"
            )
        bnodes = self.boundary_nodes
        cs = self._crease_state()
        held = bnodes
        if cs is not None:
            held = np.concatenate([bnodes, cs[1], cs[3]])
        if len(held):
            inner_deltas = deltas.copy()
            inner_deltas[held] = 0.0
            walks = trace_many(self.mesh, self.nodes, inner_deltas)
        else:
            walks = trace_many(self.mesh, self.nodes, deltas)
        if walks.hit_boundary.any():
            raise EmbeddingError(
                f"node {int(np.flatnonzero(walks.hit_boundary)[0])} ran into the surface boundary"
            )
        if len(bnodes):
            walks = walk_boundary_nodes(self.mesh, walks, self.nodes, bnodes, deltas)
        seg = self.layout.segments
        new_edges = np.zeros(0, np.int64)
        if cs is not None and len(cs[1]):
            walks, new_edges, _ = walk_crease_nodes(cs[0], walks, self.nodes, cs[1], cs[2], deltas)
        nodes = walks.end
        a, b, W, wa, wb = segment_ends(
            None if cs is None else cs[0],
            self.nodes,
            nodes,
            seg,
            self.paths,
            walks,
            np.zeros(0, np.int64) if cs is None else cs[1],
            np.zeros(0, np.int64) if cs is None else cs[2],
            new_edges,
        )
        ne_new = np.full(self.layout.num_nodes, -1, np.int64)
        if len(new_edges):
            ne_new[cs[1]] = new_edges
        special = self._special_segments()
        if not special.any():
            paths = self.solver.update_paths(self.paths, a, b, W, wa, wb)
            if len(new_edges):
                paths = self._fixed_sides(paths, ne_new[seg[:, 0]], ne_new[seg[:, 1]])
        else:
            inner = np.flatnonzero(~special)
            si = seg[inner]
            inner_paths = None
            if len(inner):
                inner_paths = self.solver.update_paths(
                    self.paths.select(inner), a[inner], b[inner], W, wa[inner], wb[inner]
                )
                if len(new_edges):
                    inner_paths = self._fixed_sides(inner_paths, ne_new[si[:, 0]], ne_new[si[:, 1]])
            paths = self._merged(inner_paths, nodes)
        carried = None if vectors is None else walks.transport(vectors)
        return Embedding(self.mesh, self.layout, nodes, paths=paths, solver=self.solver), carried

    def node_positions(self) -> np.ndarray:
        """(N, 3) node positions."""
        return self.nodes.positions(self.mesh)

    def arc_geometry(self, arc: int) -> tuple[np.ndarray, np.ndarray]:
        """Polyline (p+1, 3) of an arc through its nodes and path crossings, and the face (p,)
        each of its p straight pieces lies in."""
        pts, faces = [], []
        for j, s in enumerate(self.layout.arc_segments[arc]):
            path = self.paths.path(int(s))
            P = path.points3d()
            pts.append(P if j == 0 else P[1:])
            faces.append(path.faces)
        return np.concatenate(pts), np.concatenate(faces)

    def arc_polylines(self) -> list[np.ndarray]:
        """Per arc the (k, 3) polyline through its nodes and path crossings."""
        return [self.arc_geometry(a)[0] for a in range(self.layout.num_arcs)]

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        data = {
            "format": FORMAT,
            "version": VERSION,
            "mesh": {
                "vertices": self.mesh.num_vertices,
                "faces": self.mesh.num_faces,
                "fingerprint": mesh_fingerprint(self.mesh),
            },
            "layout": self.layout.to_dict(),
            "nodes": {"face": self.nodes.face.tolist(), "bary": self.nodes.bary.tolist()},
            "sleeves": [s.tolist() for s in self.sleeves],
        }
        graph = creases_of(self.mesh)
        if graph is not None:
            # The curves its crease nodes and arcs lie on (docs/contracts.md): without them a
            # reader sees a node on an inner edge and an arc leaving it on the far side, which
            # only a crease point may have; with them any command reads the file back.
            data["creases"] = graph.curves.to_dict()
        return data

    def save(self, path: str | Path) -> None:
        """Write the state as JSON, atomically; floats round-trip exactly."""
        atomic_write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path, mesh: TriMesh) -> Embedding:
        """Read a state written by :meth:`save` for the same mesh."""
        return cls.from_dict(read_json(path, "embedding", EmbeddingError), mesh, str(path))

    @classmethod
    def from_dict(cls, data, mesh: TriMesh, name: str = "embedding") -> Embedding:
        """The embedding of :meth:`to_dict`'s output for the same mesh; ``name`` (a file, say)
        leads every error message."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise EmbeddingError(f"{name}: not a {FORMAT} file")
        if data.get("version") != VERSION:
            raise EmbeddingError(f"{name}: unsupported version {data.get('version')!r}")
        try:
            m = data["mesh"]
            if (m["vertices"], m["faces"]) != (mesh.num_vertices, mesh.num_faces) or m[
                "fingerprint"
            ] != mesh_fingerprint(mesh):
                raise EmbeddingError("embedding was made for a different mesh")
            if "creases" in data:  # the constraint curves it was made on (to_dict)
                attach_creases(mesh, FeatureCurves.from_dict(data["creases"], mesh))
            layout = Layout.from_dict(data["layout"])
            nodes = SurfacePoints(np.array(data["nodes"]["face"]), np.array(data["nodes"]["bary"]))
            emb = cls(mesh, layout, nodes, [np.asarray(x, dtype=np.int64) for x in data["sleeves"]])
            emb.paths  # noqa: B018  (validates the sleeves now, with this file's name on errors)
            return emb
        except (EmbeddingError, LayoutError) as exc:
            raise type(exc)(f"{name}: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise EmbeddingError(
                f"{name}: malformed embedding ({type(exc).__name__}: {exc})"
            ) from None


# ---------------------------------------------------------------------- from a cage
def embed_cage(
    mesh: TriMesh,
    Vc: np.ndarray,
    polygons: list[list[int]],
    transform: bool,
    corners: list[int] | None = None,
    tjunctions: dict[int, int] | None = None,
) -> tuple[Layout, Embedding]:
    """Build a layout and its initial embedding from a polygon cage near the surface.

    The cage is projected (:func:`~layoutopt.layout.cage.project_cage`: nodes at the closest
    surface points, orientation fixed); each segment's sleeve follows the projection of the
    cage's straight edge (:func:`~layoutopt.embedding.geodesic.sleeves_from_polylines`).

    Parameters are those of :func:`~layoutopt.layout.cage.project_cage`: ``transform`` (no
    default: a cage's frame is not guessed) says whether ``Vc`` is in the mesh file's
    coordinates, as published cages come (``True``: the mesh's normalization is applied to it),
    or already in the mesh's (``False``: e.g. a layout made on this mesh; a
    :class:`~layoutopt.start.cage.Cage` knows its frame and needs no flag); on a
    surface with boundary the cage's boundary loops snap to the surface's. ``tjunctions``
    (``{cage vertex: bar patch}``, :mod:`layoutopt.layout.tjunctions`) makes the layout's
    T-junctions.

    Examples
    --------
    >>> from layoutopt.layout.init import cube_cage
    >>> layout, emb = embed_cage(mesh, *cube_cage(k=1, fit_to=mesh.V), transform=False)
    """
    cage = project_cage(mesh, Vc, polygons, transform, corners)
    # Projection keeps the compacted node ids and the patch order (it may reverse every polygon).
    layout = cage.layout
    if tjunctions:
        layout = layout.with_tjunctions(compact_tjunctions(polygons, tjunctions))
    nodes = cage.nodes
    seg = layout.segments
    # Pin the ends to the nodes' faces: a point pushed inside by a hair may locate across an edge.
    sleeves = sleeves_from_polylines(
        mesh,
        cage.polylines,
        first_faces=nodes.face[seg[:, 0]].tolist(),
        last_faces=nodes.face[seg[:, 1]].tolist(),
    )
    return layout, Embedding(mesh, layout, nodes, sleeves)


def load_layout(
    path: str | Path, mesh: TriMesh, tjunctions: list[int] | str | None = None
) -> tuple[Layout, Embedding]:
    """Load a layout for ``mesh`` from a polygon-cage OBJ or cage JSON (original coordinates) or
    an embedding JSON.

    Parameters
    ----------
    path : str or Path
        ``.obj``: a polygon cage; ``.json``: a cage JSON (:func:`layoutopt.io.write_cage_json`,
        with its T-junctions) or an embedding JSON (:meth:`Embedding.save`).
    mesh : TriMesh
    tjunctions : list of int or "auto", optional
        For an OBJ cage: the T-junctions to mark by the geometric rule of
        :func:`~layoutopt.layout.tjunctions.mark_tjunctions` (a JSON file lists its own).

    Examples
    --------
    >>> mesh = load_mesh("bunny.obj")
    >>> layout, emb = load_layout("bunny_cage.obj", mesh)
    """
    path = Path(path)
    if path.suffix.lower() == ".json":
        if tjunctions is not None:
            raise LayoutError(
                f"{path}: T-junctions are marked on OBJ cages; a JSON layout lists its own"
            )
        data = read_json(path, "embedding", EmbeddingError)
        if isinstance(data, dict) and data.get("format") == CAGE_FORMAT:
            Vc, polys, tj = read_cage_json(path, data)
            try:
                return embed_cage(mesh, Vc, polys, transform=True, tjunctions=tj)
            except LayoutError as exc:
                raise LayoutError(f"{path}: {exc}") from None
        emb = Embedding.from_dict(data, mesh, str(path))
        return emb.layout, emb
    Vc, polys = load_cage(path)
    tj = None if tjunctions is None else mark_tjunctions(Vc, polys, tjunctions)
    return embed_cage(mesh, Vc, polys, transform=True, tjunctions=tj)
