"""Polygon cages: the file-level form of a layout, and everything done to one before embedding.

A cage is ``(Vc, polys)``: ``Vc (k, 3)`` float64 positions and ``polys`` a list of polygons (lists
of vertex indices), each polygon one layout patch, counter-clockwise seen from outside (oriented
like the target surface). Vertices of valence >= 3 are corners; valence-2 vertices are samples on
the arc between two corners. Published layouts come this way, near (not on) their surface and in
the surface file's coordinates.

This module checks and counts cages (:func:`check_cage`), reads them (:func:`load_cage`), measures
how well they follow a surface (:func:`cage_deviation`) and projects them onto one
(:func:`project_cage`: nodes as surface points, orientation fixed, the straight cage edges as 3D
polylines from which the geodesic engine builds the initial sleeves).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import read_obj_polygons, write_obj
from layoutopt.layout.layout import Layout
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
    Vc, polys = read_obj_polygons(path, LayoutError, "layout")
    return compact_cage(Vc, polys)


def save_cage(path: str | Path, Vc: np.ndarray, polys: list[list[int]]) -> None:
    """Write a polygon cage as OBJ, atomically."""
    write_obj(path, Vc, polys)


def compact_cage(Vc: np.ndarray, polys: list[list[int]]) -> tuple[np.ndarray, list[list[int]]]:
    """Drop cage vertices used by no face (OBJ files often carry extra points); the others keep
    their order."""
    used = sorted({v for p in polys for v in p})
    if len(used) == len(Vc):
        return np.asarray(Vc, dtype=np.float64), polys
    remap = {v: i for i, v in enumerate(used)}
    return np.asarray(Vc, dtype=np.float64)[used], [[remap[v] for v in p] for p in polys]


def cage_arcs(polys: list[list[int]], num_vertices: int) -> list[np.ndarray]:
    """A cage's arcs: chains from corner to corner through valence-2 vertices (:class:`Layout`).

    Returns
    -------
    list of (l,) int64 arrays
        One chain per arc, corner ... corner.

    Raises
    ------
    LayoutError
        The cage is not a valid layout (see :class:`~layoutopt.layout.layout.Layout`).
    """
    return Layout(num_vertices, polys).arcs


def check_cage(
    Vc: np.ndarray, polys: list[list[int]], genus: int | None = None, name: str = "cage"
) -> dict[str, int]:
    """Check that a cage is a closed, oriented, connected cell complex; count its parts.

    The checks are :class:`~layoutopt.layout.layout.Layout`'s (closed, oriented, manifold at
    every corner, connected, no corner-free loop), plus the vertex array's shape and the genus.

    Parameters
    ----------
    Vc : (c, 3) array of float
        Cage vertices.
    polys : list of list of int
        Cage patches.
    genus : int, optional
        Required genus (the surface's).
    name : str
        Shown in error messages.

    Returns
    -------
    dict
        ``vertices``, ``edges``, ``faces``, ``euler`` (``V - E + F``), ``genus``, ``corners``,
        ``samples``, ``arcs``.

    Raises
    ------
    LayoutError
        Whatever :class:`Layout` rejects, or a genus other than ``genus``; prefixed by ``name``.
    """
    Vc = np.asarray(Vc)
    if Vc.ndim != 2 or Vc.shape[1] != 3:
        raise LayoutError(f"{name}: vertex array has shape {Vc.shape}, expected (k, 3)")
    try:
        layout = Layout(len(Vc), polys)
    except LayoutError as exc:
        raise LayoutError(f"{name}: {exc}") from None
    chi = layout.euler_characteristic
    if genus is not None and layout.genus != genus:
        raise LayoutError(
            f"{name}: cage has genus {layout.genus} (Euler characteristic {chi}), the surface {genus}"
        )
    return {
        "vertices": len(Vc),
        "edges": layout.num_segments,
        "faces": layout.num_patches,
        "euler": chi,
        "genus": layout.genus,
        "corners": layout.num_corners,
        "samples": layout.num_samples,
        "arcs": layout.num_arcs,
    }


def cage_deviation(V: np.ndarray, F: np.ndarray, Vc: np.ndarray, polys: list[list[int]]) -> float:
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
    polys : list of list of int
        Cage patches (fan-triangulated for the distance).

    Returns
    -------
    float
        ``max_v dist(v, cage) / |bbox diagonal of V|``.
    """
    import igl

    V = np.asarray(V, dtype=np.float64)
    T = np.array([[p[0], p[i], p[i + 1]] for p in polys for i in range(1, len(p) - 1)], np.int64)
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
    mesh: TriMesh, Vc: np.ndarray, polys: list[list[int]], transform: bool = True
) -> ProjectedCage:
    """Project a polygon cage onto a surface: nodes, orientation, edge polylines.

    Each cage vertex goes to its closest surface point. The cage's orientation is checked against
    the surface's normals and reversed when it disagrees (a reversed cage flips every cyclic
    order). The geodesic engine builds each segment's initial sleeve from its polyline.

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

    Raises
    ------
    LayoutError
        The cage is not a valid layout, its genus differs from the surface's, or the surface has
        a boundary.
    EmbeddingError
        Two nodes land on the same surface point.
    """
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
    if cage_orientation(mesh, X, polys, nodes) < 0:
        layout = Layout(len(X), [p[::-1] for p in polys])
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


def cage_orientation(
    mesh: TriMesh, X: np.ndarray, polys: list[list[int]], nodes: SurfacePoints
) -> float:
    """Sum over patches of the cage normal (Newell) dotted with the surface normals at its
    vertices: positive when the cage is oriented like the surface."""
    total = 0.0
    Ns = mesh.face_normals[nodes.face]
    for p in polys:
        Q = X[p]
        newell = np.cross(Q, np.roll(Q, -1, axis=0)).sum(0)
        total += float(newell @ Ns[p].sum(0))
    return total


def _check_distinct(P: np.ndarray, tol: float) -> None:
    pairs = cKDTree(P).query_pairs(tol, output_type="ndarray")
    if len(pairs):
        a, b = pairs[0]
        raise EmbeddingError(f"layout nodes {a} and {b} land on the same surface point")
