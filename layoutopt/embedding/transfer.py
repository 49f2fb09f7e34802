"""Transfer of an embedding to another triangulation of the same surface (paper Section 7.3).

The representation does not depend on the mesh resolution: nodes are points on the surface and
each segment's homotopy class is the strip of faces it crosses. Moving to another triangulation
of the same surface (same normalized frame, e.g. two isotropic remeshes of one source) therefore
takes two steps:

* every node goes to its closest point on the other mesh;
* every segment's new sleeve follows the old path's 3D polyline located on the other mesh
  (:func:`~layoutopt.embedding.geodesic.sleeves_from_polylines`), and the geodesic engine shortens
  it there. A fresh shortest path would be wrong: between the same two points it may run around
  a handle the other way (another homotopy class), which the polyline never does.

Whether the result is a valid embedding is the overlay's verdict, one stage up
(:func:`layoutopt.start.transfer.transfer_valid` checks it and names the conflicting arcs):
two arcs closer than the other mesh resolves may cross after shortening there.
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.geodesic import sleeves_from_polylines
from layoutopt.errors import MeshError
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import NODE_MARGIN, locate

#: Largest relative difference of the two meshes' total areas (isotropic remeshes of one source
#: differ by well under 1%; a mesh normalized and one not, by orders of magnitude).
AREA_TOLERANCE = 0.1

#: Largest distance between the meshes' area centroids, and between a node and its closest point
#: on the other mesh, relative to the square root of the area (the size of the surface).
DISTANCE_TOLERANCE = 0.05


def transfer(embedding: Embedding, other_mesh: TriMesh) -> Embedding:
    """The embedding moved onto another triangulation of its surface, homotopy classes kept.

    Parameters
    ----------
    embedding : Embedding
    other_mesh : TriMesh
        Another triangulation of the same surface in the same frame (e.g. both normalized from
        one source, or one remeshed from the other with its transform kept).

    Returns
    -------
    Embedding
        The same layout on ``other_mesh``: nodes at the closest points (at least
        ``NODE_MARGIN`` inside their faces), segments shortened in the sleeves that follow the
        old paths. Not checked for validity here (see the module docstring).

    Raises
    ------
    MeshError
        The meshes are obviously not one surface in one frame (areas, centroids or node
        distances), or the other mesh has a boundary.
    EmbeddingError
        A new sleeve cannot be shortened (a polyline far from the other surface).

    Examples
    --------
    >>> fine = TriMesh(*isotropic_remesh(coarse.V, coarse.F, target_faces=12000),
    ...                transform=coarse.transform)
    >>> moved = transfer(emb, fine)
    >>> build_overlay(moved).is_valid
    """
    mesh = embedding.mesh
    check_same_frame(mesh, other_mesh)
    nodes, dist = locate(other_mesh, embedding.node_positions(), eps=NODE_MARGIN)
    size = np.sqrt(other_mesh.total_area)
    if dist.max() > DISTANCE_TOLERANCE * size:
        n = int(np.argmax(dist))
        raise MeshError(
            f"{mesh.name} and {other_mesh.name} are not one surface in one frame: node {n} is "
            f"{dist[n]:.3g} from {other_mesh.name} (surface size {size:.3g})"
        )
    seg = embedding.layout.segments
    sleeves = sleeves_from_polylines(
        other_mesh, segment_polylines(embedding), first_faces=nodes.face[seg[:, 0]].tolist(),
        last_faces=nodes.face[seg[:, 1]].tolist(),
    )  # fmt: skip
    moved = Embedding(other_mesh, embedding.layout, nodes, sleeves)
    moved.paths  # noqa: B018  (shorten now: sleeve errors belong to the transfer)
    return moved


def segment_polylines(embedding: Embedding) -> list[np.ndarray]:
    """Per segment the (k_s + 2, 3) polyline of its path: first node, crossings, second node."""
    paths = embedding.paths
    P = embedding.node_positions()
    seg = embedding.layout.segments
    C = paths.crossing_points()
    off = paths.offsets
    return [
        np.concatenate([P[a][None], C[off[s] : off[s + 1]], P[b][None]])
        for s, (a, b) in enumerate(seg)
    ]


def check_same_frame(a: TriMesh, b: TriMesh) -> None:
    """Raise :class:`MeshError` when two meshes are obviously not one surface in one frame.

    Compared: total areas (within :data:`AREA_TOLERANCE`) and area centroids (within
    :data:`DISTANCE_TOLERANCE` of the surface size); the message gives both meshes' transforms,
    the usual cause being one mesh normalized and the other not, or two different sources.
    """
    if b.boundary_loops:
        raise MeshError(f"{b.name}: transfer needs a closed surface, this one has boundary")
    area_a, area_b = a.total_area, b.total_area
    ca, cb = _area_centroid(a), _area_centroid(b)
    size = np.sqrt(min(area_a, area_b))
    why = ""
    if abs(area_b / area_a - 1.0) > AREA_TOLERANCE:
        why = f"areas {area_a:.4g} and {area_b:.4g}"
    elif np.linalg.norm(ca - cb) > DISTANCE_TOLERANCE * size:
        why = f"area centroids {np.linalg.norm(ca - cb):.3g} apart (surface size {size:.3g})"
    if why:
        raise MeshError(
            f"{a.name} and {b.name} are not one surface in one frame: {why} (transform scales "
            f"{a.transform.scale:.4g} and {b.transform.scale:.4g}; normalize both from one source)"
        )


def _area_centroid(mesh: TriMesh) -> np.ndarray:
    P = mesh.V[mesh.F].mean(axis=1)
    return (mesh.face_areas[:, None] * P).sum(axis=0) / mesh.total_area
