"""Feature curves of a triangle surface: creases found by dihedral angle, or a user's edge list.

A *crease* is an interior edge whose two faces' normals differ by more than a threshold angle.
The crease edges form a graph on the mesh vertices; :func:`chain_features` cuts it into
polylines between *feature corners* (vertices where the graph branches or ends, or where a
polyline turns sharply) and keeps corner-free cycles as closed loops. :func:`detect_features`
first drops the connected pieces of the crease graph that are short or only just above the
threshold (:func:`significant_creases`): the folds a scanned or remeshed smooth surface has
(``docs/measurements.md``, "Crease detection"). The result,
:class:`FeatureCurves`, is what later stages (layouts, embeddings and quads that follow creases,
issue 22) and the measures of :mod:`layoutopt.quads.features` take.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import LayoutoptError
from layoutopt.io import NUMPY_READ_ERRORS
from layoutopt.surface.mesh import TriMesh

#: Default crease threshold in degrees. CAD exporters and mesh tools put their "sharp edge" or
#: "auto smooth" angle in the 30-45 degree range (Blender's auto smooth 30, 3D printing slicers and
#: CAD viewers 40-45); 35 sits inside it with margin on both sides: a smooth surface remeshed to a
#: few thousand faces has dihedral angles of a few degrees (an icosphere of 1280 faces: under 6),
#: while machined parts' edges are 90 degrees and their chamfers 45.
FEATURE_ANGLE = 35.0

#: A crease vertex of valence 2 whose polyline turns by more than this (degrees) is a corner: a
#: box edge meeting another box edge on a flat face's rim, while a tessellated circle (a cylinder's
#: rim of 16 or more segments turns by at most 22.5 degrees per vertex) stays one curve.
TURN_ANGLE = 60.0

#: A connected piece of the crease graph shorter than this fraction of the bounding box diagonal
#: is a fold, not a feature. Measured (``docs/measurements.md``, "Crease detection"): the folds
#: sharp on average (60 degrees or more) of the bunny and spot remeshed to 2k-6k faces and of a
#: noisy icosphere are pieces of at most 0.24 diagonal, while a CAD part's creases join into long
#: networks (fandisk: one piece of 9.1 diagonals; a box 6.9, a cylinder rim 1.8).
MIN_FEATURE_LENGTH = 0.3

#: A piece whose length-weighted mean dihedral angle is below this (degrees) is a fold. Measured:
#: the long pieces of scan and remeshing folds and of noise average at most 59 degrees (the
#: pipeline's bunny 56 at 6k faces, 58 at 2k; spot 52; a noisy icosphere 49), machined edges
#: about 90 (fandisk 87: its chamfers pull the mean down); 70 leaves a margin on both sides.
MIN_FEATURE_MEAN_ANGLE = 70.0

#: A piece is noise, not a feature, when more than this share of its vertices are branch points
#: (crease valence above 2) or sharp turns (above :data:`TURN_ANGLE`) *and* the mesh edges beside
#: it bend by more than :data:`MAX_SURROUNDING_ANGLE` on average: noise near the mean edge length
#: folds a surface into one long network of sharp edges that branches or turns at most of its
#: vertices, on a surface rough everywhere, while a CAD part's creases separate flat or gently
#: tessellated faces. Measured (``docs/measurements.md``, "Crease detection"), share and
#: surroundings: noisy icospheres and bunnies at 0.5 to 2.5 times the mean edge length 0.54-0.92
#: and 15-17.5 degrees (their mean dihedral reaches 79, so the angle rule alone keeps them from
#: 1.5 times on); a box of one quad a side 1.0 and 0 degrees (every crease vertex a corner), an
#: L-prism of unit cubes 0.75 and 0, a 3 x 3 box 0.25, fandisk 0.03-0.14 and 0.6-2.7 degrees
#: (input, 6k, 1k faces), a 16-segment cylinder's rims 0 and 7.3 degrees.
MAX_CORNER_FRACTION = 0.4

#: See :data:`MAX_CORNER_FRACTION`: degrees, the length-weighted mean dihedral angle of the
#: non-crease edges at a piece's vertices above which its surface is rough.
MAX_SURROUNDING_ANGLE = 10.0


class FeatureError(LayoutoptError):
    """A user's feature edge list is unreadable or names edges that are not the mesh's."""


@dataclass(frozen=True)
class FeatureCurves:
    """Feature edges of a mesh and their chaining into polylines.

    Attributes
    ----------
    edges : (k, 2) int64
        The feature edges as vertex pairs, each sorted (``edges[:, 0] < edges[:, 1]``), in the
        order of :attr:`TriMesh.E`.
    chains : list of (p_i,) int64
        Each chain's vertices in order. An open chain runs between two corners (possibly the same
        one); a closed loop (``closed[i]``) repeats its first vertex at its end.
    closed : (c,) bool
        Whether each chain is a closed loop (first vertex equals last).
    corners : (r,) int64
        Feature corners, sorted: crease-graph valence other than 2, or a turn above the threshold.
    length : float
        Total length of the feature edges, in the mesh's units.
    angle : float or None
        The dihedral threshold in degrees they were detected above (:func:`detect_features`);
        ``None`` for given edges. A remesh of the surface detects its own at the same angle
        (:mod:`layoutopt.optimize.multires`).
    """

    edges: np.ndarray
    chains: list[np.ndarray]
    closed: np.ndarray
    corners: np.ndarray
    length: float
    angle: float | None = None

    @property
    def num_edges(self) -> int:
        return len(self.edges)

    def to_dict(self) -> dict:
        """The curves as JSON-ready lists (:meth:`from_dict` reads them back exactly)."""
        return {
            "edges": self.edges.tolist(),
            "chains": [c.tolist() for c in self.chains],
            "closed": self.closed.tolist(),
            "corners": self.corners.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict, mesh: TriMesh) -> FeatureCurves:
        """The curves of :meth:`to_dict`'s output on ``mesh``.

        Raises
        ------
        ValueError
            A vertex out of range, or two consecutive chain vertices that are not a feature
            edge.
        """
        edges = np.asarray(data["edges"], dtype=np.int64).reshape(-1, 2)
        chains = [np.asarray(c, dtype=np.int64) for c in data["chains"]]
        if edges.size and (edges.min() < 0 or edges.max() >= mesh.num_vertices):
            raise ValueError("a feature edge's vertex is out of range")
        known = {tuple(e) for e in np.sort(edges, axis=1).tolist()}
        steps = [np.sort(np.stack([c[:-1], c[1:]], axis=1), axis=1) for c in chains]
        if any(tuple(e) not in known for st in steps for e in st.tolist()):
            raise ValueError("a feature chain steps along an edge that is not a feature edge")
        lengths = [
            np.linalg.norm(mesh.V[st[:, 1]] - mesh.V[st[:, 0]], axis=1).sum() for st in steps
        ]
        return cls(
            edges=edges,
            chains=chains,
            closed=np.asarray(data["closed"], dtype=bool),
            corners=np.asarray(data["corners"], dtype=np.int64),
            length=float(sum(lengths)),
        )

    def summary(self) -> dict:
        """``feature_edges``, ``feature_chains``, ``feature_loops``, ``feature_corners`` (counts)
        and ``feature_length``: JSON-ready."""
        return {
            "feature_edges": self.num_edges,
            "feature_chains": len(self.chains),
            "feature_loops": int(self.closed.sum()),
            "feature_corners": len(self.corners),
            "feature_length": self.length,
        }


def dihedral_angles(mesh: TriMesh) -> np.ndarray:
    """(ne,) float64: angle in degrees between the normals of each edge's two faces.

    0 on a flat edge, 90 on a cube's edge; 0 on a boundary edge (a boundary is not a crease:
    :mod:`layoutopt.surface.boundary` treats it).
    """
    EF = mesh.EF
    interior = (EF >= 0).all(axis=1)
    N = mesh.face_normals
    n1, n2 = N[EF[interior, 0]], N[EF[interior, 1]]
    out = np.zeros(mesh.num_edges)
    out[interior] = vector_angles(n1, n2)
    return out


def vector_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) degrees between the rows of ``a`` and ``b`` (k, 3).

    ``atan2(|a x b|, a . b)``: accurate near 0 and 180, where ``acos`` of the normalized dot
    product is not, and 0 for a zero row (a degenerate triangle's normal).
    """
    return np.degrees(
        np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    )


def detect_features(
    mesh: TriMesh,
    angle: float = FEATURE_ANGLE,
    turn_angle: float = TURN_ANGLE,
    min_length: float = MIN_FEATURE_LENGTH,
    min_mean_angle: float = MIN_FEATURE_MEAN_ANGLE,
    max_corner_fraction: float = MAX_CORNER_FRACTION,
) -> FeatureCurves:
    """The creases of ``mesh``: interior edges of dihedral angle above ``angle`` degrees, less the
    folds (:func:`significant_creases`), chained; the corners are those of the kept edges.

    Examples
    --------
    >>> curves = detect_features(mesh)  # FEATURE_ANGLE, folds dropped
    >>> curves.length, len(curves.corners)
    >>> detect_features(mesh, min_length=0, min_mean_angle=0, max_corner_fraction=1)  # all
    """
    dihedral = dihedral_angles(mesh)
    crease = np.flatnonzero(dihedral > angle)
    keep = significant_creases(
        mesh, crease, dihedral[crease], min_length, min_mean_angle, max_corner_fraction, turn_angle
    )
    return replace(chain_features(mesh, mesh.E[crease[keep]], turn_angle), angle=angle)


def significant_creases(
    mesh: TriMesh,
    edges: np.ndarray,
    dihedral: np.ndarray,
    min_length: float = MIN_FEATURE_LENGTH,
    min_mean_angle: float = MIN_FEATURE_MEAN_ANGLE,
    max_corner_fraction: float = MAX_CORNER_FRACTION,
    turn_angle: float = TURN_ANGLE,
) -> np.ndarray:
    """Which crease edges belong to a feature rather than a fold or noise.

    The crease edges are cut into connected pieces (sharing vertices); a piece is kept when it is
    at least ``min_length`` bounding box diagonals long, its dihedral angles, weighted by edge
    length, average at least ``min_mean_angle`` degrees, and it is not noise: more than
    ``max_corner_fraction`` of its vertices corners (branch points, or turns above
    ``turn_angle``) on a rough surface (the non-crease edges at its vertices bending more than
    :data:`MAX_SURROUNDING_ANGLE` on average).

    Parameters
    ----------
    mesh : TriMesh
    edges : (k,) int
        Indices into :attr:`TriMesh.E` of the crease edges.
    dihedral : (k,) float
        Their dihedral angles in degrees.
    min_length, min_mean_angle : float
        :data:`MIN_FEATURE_LENGTH`, :data:`MIN_FEATURE_MEAN_ANGLE` by default; 0 keeps all.
    max_corner_fraction : float
        :data:`MAX_CORNER_FRACTION` by default; 1 keeps all.
    turn_angle : float
        Degrees of turn above which a valence-2 vertex is a corner.

    Returns
    -------
    (k,) bool
    """
    edges = np.asarray(edges, np.int64)
    if not len(edges):
        return np.zeros(0, bool)
    E = mesh.E[edges]
    n = mesh.num_vertices
    graph = coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    _, piece = np.unique(label[E[:, 0]], return_inverse=True)
    L = mesh.edge_lengths[edges]
    length = np.bincount(piece, L)
    mean_angle = np.bincount(piece, L * np.asarray(dihedral, np.float64)) / length
    diagonal = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
    pieces = np.unique(label[E[:, 0]])
    corners = _corner_share(mesh, E, label, turn_angle)[pieces]
    rough = _surrounding_angle(mesh, edges, label)[pieces] > MAX_SURROUNDING_ANGLE
    kept = (length >= min_length * diagonal) & (mean_angle >= min_mean_angle)
    kept &= ~((corners > max_corner_fraction) & rough)
    return kept[piece]


def _surrounding_angle(mesh: TriMesh, edges: np.ndarray, label: np.ndarray) -> np.ndarray:
    """Per connected-component label of the crease graph (crease ``edges``, indices into
    :attr:`TriMesh.E`): the length-weighted mean dihedral angle (degrees) of the other mesh
    edges with an end on one of its crease vertices; 0 where there is none."""
    E = mesh.E
    on = np.zeros(mesh.num_vertices, bool)
    on[E[edges].ravel()] = True
    beside = np.ones(len(E), bool)
    beside[edges] = False
    dihedral, length = dihedral_angles(mesh), mesh.edge_lengths
    first, second = np.flatnonzero(beside & on[E[:, 0]]), np.flatnonzero(beside & on[E[:, 1]])
    which = np.concatenate([first, second])
    ends = np.concatenate([E[first, 0], E[second, 1]])
    k = label.max() + 1
    total = np.bincount(label[ends], length[which], minlength=k)
    bent = np.bincount(label[ends], length[which] * dihedral[which], minlength=k)
    return bent / np.maximum(total, np.finfo(float).tiny)


def _corner_share(mesh: TriMesh, E: np.ndarray, label: np.ndarray, turn_angle: float) -> np.ndarray:
    """Per connected-component label of the graph of edges ``E`` (k, 2): the share of its
    vertices that are corners (valence other than 2, or a turn above ``turn_angle`` degrees)."""
    n = mesh.num_vertices
    valence = np.bincount(E.ravel(), minlength=n)
    # the two neighbours of each valence-2 vertex: edge ends sorted by vertex
    ends = np.concatenate([E, E[:, ::-1]])
    ends = ends[np.argsort(ends[:, 0], kind="stable")]
    pair = valence[ends[:, 0]] == 2
    v, nb = ends[pair, 0][::2], ends[pair, 1].reshape(-1, 2)
    P = mesh.V
    corner = valence > 2
    corner[v] = vector_angles(P[v] - P[nb[:, 0]], P[nb[:, 1]] - P[v]) > turn_angle
    used = valence > 0
    total = np.bincount(label[used], minlength=label.max() + 1)
    return np.bincount(label[used], corner[used], minlength=label.max() + 1) / np.maximum(total, 1)


def chain_features(
    mesh: TriMesh, edges: np.ndarray, turn_angle: float = TURN_ANGLE
) -> FeatureCurves:
    """Chain feature edges into polylines between corners.

    Parameters
    ----------
    mesh : TriMesh
    edges : (k, 2) array of int
        Edges of ``mesh`` (either orientation, no duplicates: :func:`read_feature_edges` checks).
    turn_angle : float
        Degrees of turn at a valence-2 vertex above which it is a corner.

    Returns
    -------
    FeatureCurves
    """
    E = np.sort(np.asarray(edges, dtype=np.int64).reshape(-1, 2), axis=1)
    E = E[np.lexsort((E[:, 1], E[:, 0]))]
    P = mesh.V
    neighbours: dict[int, list[int]] = {}
    for a, b in E.tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    corners = sorted(
        v
        for v, nb in neighbours.items()
        if len(nb) != 2 or _turn(P[nb[0]], P[v], P[nb[1]]) > turn_angle
    )
    used: set[tuple[int, int]] = set()
    chains: list[np.ndarray] = []
    closed: list[bool] = []
    corner_set = set(corners)

    def walk(start: int, nxt: int) -> list[int]:
        path = [start]
        prev, v = start, nxt
        while True:
            used.add((min(prev, v), max(prev, v)))
            path.append(v)
            if v in corner_set or v == start:
                return path
            a, b = neighbours[v]
            prev, v = v, (b if a == prev else a)

    for c in corners:
        for n in neighbours[c]:
            if (min(c, n), max(c, n)) not in used:
                path = walk(c, n)
                chains.append(np.array(path, np.int64))
                closed.append(path[0] == path[-1])
    # What is left are cycles through valence-2, gently turning vertices only: closed loops.
    for a, b in E.tolist():
        if (a, b) not in used:
            chains.append(np.array(walk(a, b), np.int64))
            closed.append(True)
    length = float(np.linalg.norm(P[E[:, 1]] - P[E[:, 0]], axis=1).sum()) if len(E) else 0.0
    return FeatureCurves(E, chains, np.array(closed, bool), np.array(corners, np.int64), length)


def _turn(a: np.ndarray, v: np.ndarray, b: np.ndarray) -> float:
    """Degrees a polyline ``a -> v -> b`` turns at ``v``: 0 when straight."""
    return float(vector_angles((v - a)[None], (b - v)[None])[0])


def read_feature_edges(
    path: str | Path, mesh: TriMesh, turn_angle: float = TURN_ANGLE
) -> FeatureCurves:
    """A user's feature edges: a text file of vertex index pairs, one per line (``#`` comments
    and blank lines allowed), or an ``.npy`` array of shape ``(k, 2)``; 0-based indices into
    ``mesh.V``: the mesh file's vertices in its order, unless the file has coincident or unused
    vertices, which :func:`~layoutopt.surface.mesh.load_mesh` welds and renumbers.

    Raises
    ------
    FeatureError
        Unreadable file, a line that is not two integers, an index out of range, a pair that is
        not an edge of the mesh, or a repeated edge; the message names the line (text) or the
        row (``.npy``).
    """
    path = Path(path)
    rows, where = _read_pairs(path)
    n = mesh.num_vertices
    known = {tuple(e) for e in mesh.E.tolist()}
    seen: set[tuple[int, int]] = set()
    for (a, b), w in zip(rows, where, strict=True):
        for i in (a, b):
            if not 0 <= i < n:
                raise FeatureError(
                    f"{path}: {w}: vertex {i} out of range (the mesh has {n} vertices)"
                )
        key = (min(a, b), max(a, b))
        if key not in known:
            raise FeatureError(f"{path}: {w}: {a} {b} is not an edge of the mesh")
        if key in seen:
            raise FeatureError(f"{path}: {w}: edge {a} {b} given twice")
        seen.add(key)
    return chain_features(mesh, np.array(rows, np.int64).reshape(-1, 2), turn_angle)


def _read_pairs(path: Path) -> tuple[list[tuple[int, int]], list[str]]:
    """The index pairs of a feature edge file and where each came from (``line N`` or ``row N``)."""
    if path.suffix.lower() == ".npy":
        try:
            A = np.load(path, allow_pickle=False)
        except NUMPY_READ_ERRORS as exc:
            raise FeatureError(
                f"{path}: not a readable .npy array ({type(exc).__name__})"
            ) from None
        if A.ndim != 2 or A.shape[1] != 2 or not np.issubdtype(A.dtype, np.integer):
            raise FeatureError(f"{path}: expected a (k, 2) integer array, got {A.dtype} {A.shape}")
        return [(int(a), int(b)) for a, b in A.tolist()], [f"row {i}" for i in range(len(A))]
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise FeatureError(f"{path}: cannot read the feature edge list ({exc})") from None
    rows, where = [], []
    for i, line in enumerate(text.splitlines(), start=1):
        fields = line.split("#", 1)[0].split()
        if not fields:
            continue
        try:
            a, b = (int(f) for f in fields)
        except ValueError:
            raise FeatureError(
                f"{path}: line {i}: expected two vertex indices, got {line.strip()!r}"
            ) from None
        rows.append((a, b))
        where.append(f"line {i}")
    return rows, where
