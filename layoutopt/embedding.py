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

from .errors import EmbeddingError, LayoutError
from .io_utils import atomic_write_json
from .layout import Layout, compact_cage, read_cage_obj
from .mesh import TriMesh
from .surface_point import SurfacePoints, locate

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
    sleeves : list of (k_s,) int arrays
        Per segment (``layout.segments`` order) the faces from its first node's face to its
        second node's face, consecutive faces adjacent.
    """

    def __init__(self, mesh: TriMesh, layout: Layout, nodes: SurfacePoints, sleeves: list):
        self.mesh = mesh
        self.layout = layout
        self.nodes = nodes
        self.sleeves = [np.asarray(s, dtype=np.int64) for s in sleeves]
        self._paths = None
        self._overlay = None
        self._check()

    def _check(self) -> None:
        mesh, lay, nodes = self.mesh, self.layout, self.nodes
        if len(nodes) != lay.num_nodes:
            raise EmbeddingError(
                f"embedding has {len(nodes)} node points for {lay.num_nodes} nodes"
            )
        if len(self.sleeves) != lay.num_segments:
            raise EmbeddingError(
                f"embedding has {len(self.sleeves)} sleeves for {lay.num_segments} segments"
            )
        if nodes.face.min() < 0 or nodes.face.max() >= mesh.num_faces:
            raise EmbeddingError("a node's face index is outside the mesh")
        if not np.isfinite(nodes.bary).all():
            raise EmbeddingError(
                f"node {int(np.flatnonzero(~np.isfinite(nodes.bary).all(1))[0])} has a non-finite coordinate"
            )
        if (nodes.bary < 0).any() or np.abs(nodes.bary.sum(1) - 1).max() > 1e-9:
            raise EmbeddingError("node barycentric coordinates must be >= 0 and sum to 1")
        FF = mesh.FF
        for s, (sleeve, (a, b)) in enumerate(zip(self.sleeves, lay.segments)):
            if len(sleeve) == 0 or sleeve[0] != nodes.face[a] or sleeve[-1] != nodes.face[b]:
                raise EmbeddingError(
                    f"sleeve of segment {s} does not start and end at its nodes' faces"
                )
            if sleeve.min() < 0 or sleeve.max() >= mesh.num_faces:
                raise EmbeddingError(f"sleeve of segment {s} has a face index outside the mesh")
            if len(sleeve) > 1 and not (FF[sleeve[:-1]] == sleeve[1:, None]).any(axis=1).all():
                raise EmbeddingError(
                    f"sleeve of segment {s} has two consecutive faces that are not adjacent"
                )

    # ------------------------------------------------------------------ derived
    @property
    def paths(self):
        """:class:`layoutopt.geodesic.PathSet` of all segments (computed once, then cached)."""
        if self._paths is None:
            from .geodesic import shortest_paths

            seg = self.layout.segments
            self._paths = shortest_paths(
                self.mesh, self.nodes[seg[:, 0]], self.nodes[seg[:, 1]], self.sleeves
            )
        return self._paths

    @property
    def overlay(self):
        """:class:`layoutopt.overlay.Overlay` of the layout and the mesh (computed once, then cached)."""
        if self._overlay is None:
            from .overlay import build

            p = self.paths
            self._overlay = build(self.mesh, self.layout, self.nodes, p.offsets, p.edges, p.t)
        return self._overlay

    def node_positions(self) -> np.ndarray:
        """(N, 3) node positions."""
        return self.nodes.positions(self.mesh)

    def arc_polylines(self) -> list[np.ndarray]:
        """Per arc the (k, 3) polyline through its nodes and path crossings."""
        out = []
        paths = self.paths
        for segs in self.layout.arc_segments:
            pts = [paths.path(int(s)).points3d() for s in segs]
            out.append(np.concatenate([pts[0]] + [p[1:] for p in pts[1:]]))
        return out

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
        m = data["mesh"]
        if (m["vertices"], m["faces"]) != (mesh.num_vertices, mesh.num_faces) or m[
            "fingerprint"
        ] != mesh_fingerprint(mesh):
            raise EmbeddingError(f"{path}: embedding was made for a different mesh")
        try:
            layout = Layout.from_dict(data["layout"])
            nodes = SurfacePoints(np.array(data["nodes"]["face"]), np.array(data["nodes"]["bary"]))
            return cls(mesh, layout, nodes, data["sleeves"])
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
    from .geodesic import sleeve_from_polyline

    Vc, polys = compact_cage(Vc, polys)
    X = mesh.transform.apply(Vc) if transform else np.asarray(Vc, dtype=np.float64)
    layout = Layout(len(X), polys)
    if layout.genus != mesh.genus:
        raise LayoutError(
            f"layout genus {layout.genus} differs from the surface's genus {mesh.genus}"
        )
    nodes, _ = locate(mesh, X)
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
        sleeves.append(sleeve_from_polyline(mesh, line))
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
