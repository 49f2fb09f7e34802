"""Embedding state: a layout's nodes as surface points and each segment's sleeve (homotopy class).

The sleeve of a segment (its ordered faces) *is* its homotopy class (DESIGN section 4); the
piecewise-geodesic paths are derived from nodes + sleeves by the geodesic engine and cached.
The JSON form stores exactly that state, so a run can be checkpointed and resumed bitwise.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import atomic_write_json
from layoutopt.layout.layout import Layout, compact_cage, read_cage_obj
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints, locate

FORMAT = "layoutopt-embedding"
VERSION = 1


def mesh_fingerprint(mesh: TriMesh) -> str:
    """Hash of the face array: an embedding is tied to one mesh's combinatorics."""
    return hashlib.sha256(np.ascontiguousarray(mesh.F, dtype=np.int64).tobytes()).hexdigest()[:16]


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
    """

    def __init__(
        self, mesh: TriMesh, layout: Layout, nodes: SurfacePoints, sleeves=None, paths=None
    ):
        if (sleeves is None) == (paths is None):
            raise ValueError("give exactly one of sleeves and paths")
        self.mesh = mesh
        self.layout = layout
        self.nodes = nodes
        self._sleeves = sleeves
        self._paths = paths
        self._overlay = None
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

    # ------------------------------------------------------------------ derived
    @property
    def paths(self):
        """:class:`layoutopt.embedding.geodesic.PathSet` of all segments (computed once, then cached)."""
        if self._paths is None:
            from layoutopt.embedding.geodesic import shortest_paths

            seg = self.layout.segments
            self._paths = shortest_paths(
                self.mesh, self.nodes[seg[:, 0]], self.nodes[seg[:, 1]], self._sleeves
            )
        return self._paths

    @property
    def sleeves(self) -> list[np.ndarray]:
        """Per segment the faces of its (shortened) sleeve."""
        return self.paths.sleeves()

    @property
    def overlay(self):
        """:class:`layoutopt.overlay.Overlay` of the layout and the mesh (computed once, then cached)."""
        if self._overlay is None:
            from layoutopt.overlay.overlay import build

            p = self.paths
            self._overlay = build(
                self.mesh, self.layout, self.nodes, p.offsets, p.edges, p.t, vertex=p.vertex
            )
        return self._overlay

    def moved(self, deltas: np.ndarray) -> Embedding:
        """Embedding with every node moved by a tangent vector (see :meth:`moved_with_transport`)."""
        return self.moved_with_transport(deltas)[0]

    def moved_with_transport(
        self, deltas: np.ndarray, vectors: np.ndarray | None = None
    ) -> tuple[Embedding, np.ndarray | None]:
        """Move nodes along straightest geodesics; keep every segment's homotopy class.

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
        """
        from layoutopt.embedding.geodesic import update_paths
        from layoutopt.embedding.trace import trace_many

        deltas = np.asarray(deltas, dtype=np.float64)
        if deltas.shape != (self.layout.num_nodes, 2) or not np.isfinite(deltas).all():
            raise EmbeddingError(
                f"node moves must be finite with shape ({self.layout.num_nodes}, 2)"
            )
        walks = trace_many(self.mesh, self.nodes, deltas)
        if walks.hit_boundary.any():
            raise EmbeddingError(
                f"node {int(np.flatnonzero(walks.hit_boundary)[0])} ran into the surface boundary"
            )
        seg = self.layout.segments
        nodes = walks.end
        paths = update_paths(
            self.mesh, self.paths, nodes[seg[:, 0]], nodes[seg[:, 1]], walks, seg[:, 0], seg[:, 1]
        )
        carried = None if vectors is None else walks.transport(vectors)
        return Embedding(self.mesh, self.layout, nodes, paths=paths), carried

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
        return {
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

    def save(self, path: str | Path) -> None:
        """Write the state as JSON, atomically; floats round-trip exactly."""
        atomic_write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path, mesh: TriMesh) -> Embedding:
        """Read a state written by :meth:`save` for the same mesh."""
        path = Path(path)
        if not path.is_file():
            raise EmbeddingError(f"{path}: embedding file not found")
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise EmbeddingError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise EmbeddingError(f"{path}: not a {FORMAT} file")
        if data.get("version") != VERSION:
            raise EmbeddingError(f"{path}: unsupported version {data.get('version')!r}")
        try:
            m = data["mesh"]
            if (m["vertices"], m["faces"]) != (mesh.num_vertices, mesh.num_faces) or m[
                "fingerprint"
            ] != mesh_fingerprint(mesh):
                raise EmbeddingError("embedding was made for a different mesh")
            layout = Layout.from_dict(data["layout"])
            nodes = SurfacePoints(np.array(data["nodes"]["face"]), np.array(data["nodes"]["bary"]))
            emb = cls(mesh, layout, nodes, [np.asarray(x, dtype=np.int64) for x in data["sleeves"]])
            emb.paths  # noqa: B018  (validates the sleeves now, with this file's name on errors)
            return emb
        except (EmbeddingError, LayoutError) as exc:
            raise type(exc)(f"{path}: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise EmbeddingError(
                f"{path}: malformed embedding ({type(exc).__name__}: {exc})"
            ) from None


# ---------------------------------------------------------------------- from a cage
def embed_cage(
    mesh: TriMesh, Vc: np.ndarray, polys: list[list[int]], transform: bool = True
) -> tuple[Layout, Embedding]:
    """Build a layout and its initial embedding from a polygon cage near the surface.

    Each cage vertex goes to its closest surface point; each segment's sleeve follows the
    projection of the cage's straight edge. The cage's orientation is checked against the
    surface's normals and reversed when it disagrees (a reversed cage flips every cyclic order).

    Parameters
    ----------
    mesh : TriMesh
    Vc : (k, 3) array
        Cage vertices, in the mesh's *original* coordinates when ``transform`` is true (published
        layouts come that way) or in its current coordinates otherwise.
    polys : list of list of int
        Cage faces (patches).
    transform : bool
        Apply ``mesh.transform`` (the normalization) to the cage first.
    """
    from layoutopt.embedding.geodesic import sleeve_from_polyline

    if mesh.boundary_loops:
        raise LayoutError(
            f"{mesh.name}: surface has {mesh.boundary_loops} boundary loop(s); layouts on surfaces "
            "with boundary are not supported yet (closed surfaces only)"
        )
    Vc, polys = compact_cage(Vc, polys)
    X = mesh.transform.apply(Vc) if transform else np.asarray(Vc, dtype=np.float64)
    layout = Layout(len(X), polys)
    if layout.genus != mesh.genus:
        raise LayoutError(
            f"layout genus {layout.genus} differs from the surface's genus {mesh.genus}"
        )
    nodes, _ = locate(mesh, X, eps=NODE_MARGIN)
    if _cage_orientation(mesh, X, polys, nodes) < 0:
        layout = Layout(len(X), [p[::-1] for p in polys])
    P = nodes.positions(mesh)
    _check_distinct(P, mesh.mean_edge_length * 1e-6)
    sleeves = []
    for a, b in layout.segments:
        n = max(2, int(np.ceil(np.linalg.norm(X[b] - X[a]) / (0.25 * mesh.mean_edge_length))) + 1)
        w = np.linspace(0.0, 1.0, n)[:, None]
        line = (1 - w) * X[a] + w * X[b]
        line[0], line[-1] = P[a], P[b]
        # Pin the ends to the nodes' faces: a point pushed inside by a hair may locate across an edge.
        sleeves.append(
            sleeve_from_polyline(mesh, line, first_face=nodes.face[a], last_face=nodes.face[b])
        )
    return layout, Embedding(mesh, layout, nodes, sleeves)


def _cage_orientation(
    mesh: TriMesh, X: np.ndarray, polys: list[list[int]], nodes: SurfacePoints
) -> float:
    """Sum over patches of the cage normal (Newell) dotted with the surface normals at its vertices."""
    total = 0.0
    Ns = mesh.face_normals[nodes.face]
    for p in polys:
        Q = X[p]
        newell = np.cross(Q, np.roll(Q, -1, axis=0)).sum(0)
        total += float(newell @ Ns[p].sum(0))
    return total


def _check_distinct(P: np.ndarray, tol: float) -> None:
    from scipy.spatial import cKDTree

    pairs = cKDTree(P).query_pairs(tol, output_type="ndarray")
    if len(pairs):
        a, b = pairs[0]
        raise EmbeddingError(f"layout nodes {a} and {b} land on the same surface point")


def load_layout(path: str | Path, mesh: TriMesh) -> tuple[Layout, Embedding]:
    """Load a layout for ``mesh`` from a polygon-cage OBJ (original coordinates) or an embedding JSON."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        emb = Embedding.load(path, mesh)
        return emb.layout, emb
    Vc, polys = read_cage_obj(path)
    return embed_cage(mesh, Vc, polys)
