"""Polygon cages: the file-level form of a layout, and everything done to one before embedding.

A cage is ``(Vc, polygons)``: ``Vc (k, 3)`` float64 positions and ``polygons`` a list of
polygons (lists of vertex indices), each polygon one layout patch, counter-clockwise seen from
outside (oriented like the target surface). Vertices of valence >= 3 are corners; valence-2
vertices are samples on the arc between two corners. Published layouts come this way, near (not
on) their surface and in the surface file's coordinates.

This module checks and counts cages (:func:`check_cage`), reads them (:func:`load_cage`), measures
how well they follow a surface (:func:`cage_deviation`) and projects them onto one
(:func:`project_cage`: nodes as surface points, orientation fixed, the straight cage edges as 3D
polylines from which the geodesic engine builds the initial sleeves).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import read_obj_polygons, write_obj
from layoutopt.layout.layout import Layout
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints, locate

#: Polyline samples per mean edge length along a projected cage edge: dense enough that
#: consecutive samples land in the same or adjacent faces almost always (gaps are joined by the
#: geodesic engine's dual walks).
SAMPLES_PER_EDGE_LENGTH = 4


def load_cage(path: str | Path) -> tuple[np.ndarray, list[list[int]]]:
    """Read a polygon-cage OBJ (faces = patches) and drop vertices no face uses.

    Raises
    ------
    LayoutError
        Missing or malformed file (``file:line: reason``).
    """
    Vc, polygons = read_obj_polygons(path, LayoutError, "layout")
    return compact_cage(Vc, polygons)


def save_cage(path: str | Path, Vc: np.ndarray, polygons: list[list[int]]) -> None:
    """Write a polygon cage as OBJ, atomically."""
    write_obj(path, Vc, polygons)


def compact_cage(Vc: np.ndarray, polygons: list[list[int]]) -> tuple[np.ndarray, list[list[int]]]:
    """Drop cage vertices used by no face (OBJ files often carry extra points); the others keep
    their order."""
    used = sorted({v for p in polygons for v in p})
    if len(used) == len(Vc):
        return np.asarray(Vc, dtype=np.float64), polygons
    remap = {v: i for i, v in enumerate(used)}
    return np.asarray(Vc, dtype=np.float64)[used], [[remap[v] for v in p] for p in polygons]


def cage_arcs(polygons: list[list[int]], num_vertices: int) -> list[np.ndarray]:
    """A cage's arcs: chains from corner to corner through valence-2 vertices (:class:`Layout`).

    Returns
    -------
    list of (l,) int64 arrays
        One chain per arc, corner ... corner.

    Raises
    ------
    LayoutError
        The cage is not a valid layout, closed or open (:func:`open_layout`).
    """
    return open_layout(num_vertices, polygons).arcs


def check_cage(
    Vc: np.ndarray,
    polygons: list[list[int]],
    genus: int | None = None,
    name: str = "cage",
    boundary_loops: int | None = None,
) -> dict[str, int]:
    """Check that a cage is a closed (or open, see ``boundary_loops``), oriented, connected cell
    complex; count its parts.

    The checks are :class:`~layoutopt.layout.layout.Layout`'s (closed, oriented, manifold at
    every corner, connected, no corner-free loop), plus the vertex array's shape and the genus.

    Parameters
    ----------
    Vc : (c, 3) array of float
        Cage vertices.
    polygons : list of list of int
        Cage patches.
    genus : int, optional
        Required genus (the surface's).
    name : str
        Shown in error messages.
    boundary_loops : int, optional
        Required number of boundary loops (the surface's); a positive count accepts an open cage
        (:func:`open_layout`).

    Returns
    -------
    dict
        ``vertices``, ``edges``, ``faces``, ``euler`` (``V - E + F``), ``genus``, ``corners``,
        ``samples``, ``arcs`` (and ``boundary_loops`` for an open cage).

    Raises
    ------
    LayoutError
        Whatever :class:`Layout` rejects, or a genus or boundary loop count other than the
        required ones; prefixed by ``name``.
    """
    Vc = np.asarray(Vc)
    if Vc.ndim != 2 or Vc.shape[1] != 3:
        raise LayoutError(f"{name}: vertex array has shape {Vc.shape}, expected (k, 3)")
    try:
        layout = open_layout(len(Vc), polygons) if boundary_loops else Layout(len(Vc), polygons)
    except LayoutError as exc:
        raise LayoutError(f"{name}: {exc}") from None
    chi = layout.euler_characteristic
    if boundary_loops is not None and layout.num_boundary_loops != boundary_loops:
        raise LayoutError(
            f"{name}: cage has {layout.num_boundary_loops} boundary loop(s), the surface "
            f"{boundary_loops}"
        )
    if genus is not None and layout.genus != genus:
        raise LayoutError(
            f"{name}: cage has genus {layout.genus} (Euler characteristic {chi}), the surface {genus}"
        )
    extra = {"boundary_loops": layout.num_boundary_loops} if layout.num_boundary_loops else {}
    return {
        "vertices": len(Vc),
        "edges": layout.num_segments,
        "faces": layout.num_patches,
        "euler": chi,
        "genus": layout.genus,
        "corners": layout.num_corners,
        "samples": layout.num_samples,
        "arcs": layout.num_arcs,
        **extra,
    }


def open_layout(num_vertices: int, polygons: list[list[int]], corners=None) -> Layout:
    """The layout of a cage that may be open (for a surface with boundary).

    A cage polygon is a patch with its corners among its vertices; on the cage's boundary a
    vertex of valence 2 is the corner of its one patch (the corner of a grid on a disk, of a quad
    cage of an open surface), not a sample. ``corners`` overrides that: the valence-2 boundary
    vertices that are corners, the others being samples of boundary arcs (an embedding's JSON
    keeps them so).
    """
    if corners is None:
        directed = {(a, b) for p in polygons for a, b in zip(p, [*p[1:], *p[:1]])}
        valence: dict[int, int] = {}
        for a, b in {(min(e), max(e)) for e in directed}:
            valence[a] = valence.get(a, 0) + 1
            valence[b] = valence.get(b, 0) + 1
        rim = {a for a, b in directed if (b, a) not in directed}
        corners = sorted(v for v in rim if valence[v] == 2)
    return Layout(num_vertices, polygons, corners, allow_boundary=True)


def cage_deviation(
    V: np.ndarray, F: np.ndarray, Vc: np.ndarray, polygons: list[list[int]]
) -> float:
    """Largest distance from a surface vertex to the cage, relative to the surface's diagonal.

    A large value means a surface feature that no patch corner reaches, e.g. an ear that a
    coarse QuadriFlow mesh bridges at its base: the feature then lies inside one patch.

    Parameters
    ----------
    V : (n, 3) array of float
        Surface vertices.
    F : (m, 3) array of int
        Surface triangles.
    Vc : (c, 3) array of float
        Cage vertices.
    polygons : list of list of int
        Cage patches (fan-triangulated for the distance).

    Returns
    -------
    float
        ``max_v dist(v, cage) / |bbox diagonal of V|``.
    """
    import igl

    V = np.asarray(V, dtype=np.float64)
    T = np.array([[p[0], p[i], p[i + 1]] for p in polygons for i in range(1, len(p) - 1)], np.int64)
    d2, _, _ = igl.point_mesh_squared_distance(V, np.asarray(Vc, dtype=np.float64), T)
    return float(np.sqrt(d2.max()) / np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


@dataclass
class ProjectedCage:
    """A cage projected onto a surface (:func:`project_cage`).

    Attributes
    ----------
    layout : Layout
        The cage's layout, oriented like the surface.
    nodes : SurfacePoints
        Closest surface point of every cage vertex, at least ``NODE_MARGIN`` inside its face.
    polylines : list of (p, 3) arrays
        Per layout segment (``layout.segments`` order), the straight cage edge sampled densely
        in the surface's coordinates, from the first node's surface point to the second's.
    """

    layout: Layout
    nodes: SurfacePoints
    polylines: list[np.ndarray]


def project_cage(
    mesh: TriMesh,
    Vc: np.ndarray,
    polygons: list[list[int]],
    transform: bool,
    corners: list[int] | None = None,
) -> ProjectedCage:
    """Project a polygon cage onto a surface: nodes, orientation, edge polylines.

    Each cage vertex goes to its closest surface point. The cage's orientation is checked against
    the surface's normals and reversed when it disagrees (a reversed cage flips every cyclic
    order). The geodesic engine builds each segment's initial sleeve from its polyline.

    On a surface with boundary the cage must be open, with as many boundary loops as the surface
    (paper, Appendix B). Each cage boundary loop follows the surface boundary loop closest to it
    on average, one cage loop per surface loop; its vertices snap to their closest points on that
    loop (at least ``NODE_MARGIN`` from its vertices, along its edges) and must go around it once,
    in order. A cage loop further than :data:`BOUNDARY_SNAP_TOLERANCE` times its mean edge length
    from its surface loop is rejected.

    Parameters
    ----------
    mesh : TriMesh
    Vc : (k, 3) array
        Cage vertices, in the mesh's *original* coordinates when ``transform`` is true (published
        layouts come that way) or in its current coordinates otherwise.
    polygons : list of list of int
        Cage faces (patches).
    transform : bool
        Apply ``mesh.transform`` (the normalization) to the cage first. No default: applied to
        a cage already in the mesh's coordinates it normalizes twice and the arcs cross.
    corners : list of int, optional
        Valence-2 boundary vertices that are patch corners (open cages); by default all of them
        (:func:`open_layout`).

    Raises
    ------
    LayoutError
        The cage is not a valid layout, its genus or boundary loop count differs from the
        surface's, or a cage boundary loop does not fit a surface boundary loop.
    EmbeddingError
        Two nodes land on the same surface point.
    """
    if corners is not None:
        rank = {v: i for i, v in enumerate(sorted({v for p in polygons for v in p}))}
        corners = [rank[c] for c in corners if c in rank]
    Vc, polygons = compact_cage(Vc, polygons)
    X = mesh.transform.apply(Vc) if transform else np.asarray(Vc, dtype=np.float64)
    if mesh.boundary_loops:
        layout = open_layout(len(X), polygons, corners)
        if layout.num_boundary_loops != mesh.boundary_loops:
            raise LayoutError(
                f"{mesh.name}: surface has {mesh.boundary_loops} boundary loop(s), the layout "
                f"{layout.num_boundary_loops}"
            )
    else:
        layout = Layout(len(X), polygons)
    if layout.genus != mesh.genus:
        raise LayoutError(
            f"layout genus {layout.genus} differs from the surface's genus {mesh.genus}"
        )
    nodes, _ = locate(mesh, X, eps=NODE_MARGIN)
    if cage_orientation(mesh, X, polygons, nodes) < 0:
        reversed_polys = [p[::-1] for p in polygons]
        if layout.num_boundary_loops:
            layout = Layout(len(X), reversed_polys, layout.named_corners, allow_boundary=True)
        else:
            layout = Layout(len(X), reversed_polys)
    if layout.num_boundary_loops:
        nodes = _snap_boundary_loops(mesh, X, layout, nodes)
    P = nodes.positions(mesh)
    _check_distinct(P, mesh.mean_edge_length * 1e-6)
    spacing = mesh.mean_edge_length / SAMPLES_PER_EDGE_LENGTH
    polylines = []
    for a, b in layout.segments:
        n = max(2, int(np.ceil(np.linalg.norm(X[b] - X[a]) / spacing)) + 1)
        w = np.linspace(0.0, 1.0, n)[:, None]
        line = (1 - w) * X[a] + w * X[b]
        line[0], line[-1] = P[a], P[b]
        polylines.append(line)
    return ProjectedCage(layout, nodes, polylines)


#: Largest distance of a cage boundary loop from the surface boundary loop it snaps to, relative
#: to the loop's mean cage edge length (:func:`project_cage`).
BOUNDARY_SNAP_TOLERANCE = 1.0


def _snap_boundary_loops(
    mesh: TriMesh, X: np.ndarray, layout: Layout, nodes: SurfacePoints
) -> SurfacePoints:
    """Nodes with every cage boundary loop snapped onto its surface boundary loop (see
    :func:`project_cage`)."""
    bd = boundary_of(mesh)
    nodes = nodes.copy()
    owner = -np.ones(bd.num_loops, np.int64)
    for i, loop in enumerate(layout.boundary_loops):
        mean = [bd.closest(X[loop], np.full(len(loop), j))[2].mean() for j in range(bd.num_loops)]
        j = int(np.argmin(mean))
        if owner[j] >= 0:
            raise LayoutError(
                f"cage boundary loops {owner[j]} and {i} both follow surface boundary loop {j}"
            )
        owner[j] = i
        h, s, dist = bd.closest(X[loop], np.full(len(loop), j))
        edge = float(np.linalg.norm(X[np.roll(loop, -1)] - X[loop], axis=1).mean())
        if dist.max() > BOUNDARY_SNAP_TOLERANCE * edge:
            raise LayoutError(
                f"cage boundary loop {i} passes {dist.max():.3g} from surface boundary loop {j}, "
                f"more than {BOUNDARY_SNAP_TOLERANCE} times its mean edge length {edge:.3g}"
            )
        q = bd.arclength(h, s)
        winding = int(
            round(float(np.mod(np.roll(q, -1) - q, bd.perimeter[j]).sum()) / bd.perimeter[j])
        )
        if winding != 1:
            raise LayoutError(
                f"cage boundary loop {i} goes {winding} times around surface boundary loop {j}: "
                "its vertices are out of order along it"
            )
        snapped = bd.points(h, np.clip(s, NODE_MARGIN, 1.0 - NODE_MARGIN))
        nodes.face[loop] = snapped.face
        nodes.bary[loop] = snapped.bary
    return nodes


def cage_orientation(
    mesh: TriMesh, X: np.ndarray, polygons: list[list[int]], nodes: SurfacePoints
) -> float:
    """Sum over patches of the cage normal (Newell) dotted with the surface normals at its
    vertices: positive when the cage is oriented like the surface."""
    total = 0.0
    Ns = mesh.face_normals[nodes.face]
    for p in polygons:
        Q = X[p]
        newell = np.cross(Q, np.roll(Q, -1, axis=0)).sum(0)
        total += float(newell @ Ns[p].sum(0))
    return total


def _check_distinct(P: np.ndarray, tol: float) -> None:
    from scipy.spatial import cKDTree  # here: scipy.spatial costs every command a second to import

    pairs = cKDTree(P).query_pairs(tol, output_type="ndarray")
    if len(pairs):
        a, b = pairs[0]
        raise EmbeddingError(f"layout nodes {a} and {b} land on the same surface point")
