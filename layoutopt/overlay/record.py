"""The overlay record: the common triangulation of the target surface and the embedded arcs, with
the provenance of every vertex, patch labels and the validity verdict (paper, Sections 4.2 and
4.3; :func:`layoutopt.overlay.overlay.build` makes it).

*Side faces.* A triangle whose three vertices lie on one arc lies on one side of its patch and
maps onto a segment of the rectangle's edge in the harmonic map (zero uv area; the distortion
energy leaves it out). The ear clipping clips such ears only when a polygon leaves no other ear
(never inserting Steiner points), and :func:`side_faces` / ``stats`` report the ones left: a
polygon that is such a triangle by itself, e.g. where a sample node lies next to a target edge
whose two ends are vertex passages of its arc.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from layoutopt.io import write_obj

#: Vertex kinds in :attr:`Overlay.vkind`.
MESH_VERTEX, CROSSING, NODE = 0, 1, 2


@dataclass
class Overlay:
    """The overlay mesh with provenance and patch labels (field conventions: ``docs/contracts.md``).

    Attributes
    ----------
    V : (nv, 3) float64
        Vertex positions.
    F : (nf, 3) int64
        Faces, counter-clockwise seen from outside like the target mesh, grouped by target face.
    vkind, vref : (nv,) int64
        Vertex provenance: ``0`` target vertex, ``1`` crossing (flat crossing index; snapped vertex
        passages are target vertices and have none), ``2`` node.
    face_of_target : (nf,) int64
        Target face containing each overlay face.
    face_edges : (nf, 3) int64
        Overlay edge id of local edge ``i`` (``F[f, i] -> F[f, (i + 1) % 3]``) of each face.
    arc_edges : (na, 2) int64
        Overlay edges along the arcs, directed like their segment, in segment order (one per face a
        segment runs through; none inside the fan of a snapped vertex passage).
    arc_edge_segment, arc_edge_id, arc_edge_face : (na,) int64
        Segment, overlay edge id and target face of each arc edge (a piece that runs along a
        target edge has that edge's piece id, below ``ne + K'``; ``-1`` where another arc crosses
        it there, in an invalid overlay).
    patch_of_face : (nf,) int64
        Layout patch of each face, ``-1`` where the embedding is invalid and no label applies.
    corner_mask : (nv,) bool
        Vertices that are layout corners.
    tjunction_patch : (nv,) int64
        For a T-junction node the patch on whose side it lies (``Layout.tjunction_patch``: not a
        corner of that patch), ``-1`` elsewhere.
    patch_euler, patch_loops : (P,) int64
        Euler characteristic and boundary loop count of each patch cut open along its arcs
        (``-1`` when the patch has no region).
    is_valid : bool
    reason : str
        Empty when valid, else one line naming the failure and where it is.
    conflict_segments : (k,) int64
        The segments named by a crossing or touching failure (empty otherwise), so an optimizer
        can hold back just the nodes involved.
    stats : dict
        Counts: vertices, faces, touched target faces, crossings (overlay vertices), tiny and
        flipped faces, the smallest area ratio to the target face; ``snapped_crossings``,
        ``vertex_passages``, ``passages_at_nodes`` (runs kept as crossings, see the module
        docstring), ``pieces_along_edges``; ``side_faces`` (faces with their three vertices on
        one arc, left where the ear clipping found no other ear; :func:`side_faces` lists them).
    """

    V: np.ndarray
    F: np.ndarray
    vkind: np.ndarray
    vref: np.ndarray
    face_of_target: np.ndarray
    face_edges: np.ndarray
    arc_edges: np.ndarray
    arc_edge_segment: np.ndarray
    arc_edge_id: np.ndarray
    arc_edge_face: np.ndarray
    patch_of_face: np.ndarray
    corner_mask: np.ndarray
    tjunction_patch: np.ndarray
    patch_euler: np.ndarray
    patch_loops: np.ndarray
    is_valid: bool
    reason: str
    stats: dict = field(default_factory=dict)
    conflict_segments: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def num_vertices(self) -> int:
        return len(self.V)

    @property
    def num_faces(self) -> int:
        return len(self.F)

    def save_obj(self, path: str | Path, transform=None) -> None:
        """Write the overlay as OBJ: one ``g patch_<id>`` group per patch, arc edges as ``l`` lines.

        Faces without a label go to ``g unlabeled``; the validity verdict is a leading comment.
        With a ``transform`` (a :class:`~layoutopt.surface.mesh.Similarity`, the mesh's
        ``transform``) the vertices are written in the coordinates it maps from (the mesh
        file's), like every other mesh file the tool writes.
        """
        verdict = "valid" if self.is_valid else f"invalid: {self.reason}"
        write_obj(
            path,
            self.V if transform is None else transform.invert(self.V),
            self.F,
            groups=self.patch_of_face,
            lines=self.arc_edges,
            comment=f"layoutopt overlay, {verdict}",
        )


def side_faces(ov: Overlay, layout) -> np.ndarray:
    """Overlay faces whose three vertices lie on one arc (corners count on each of their arcs).

    Such a face lies on one side of its patch and maps onto a segment of the rectangle's edge in
    the harmonic map (zero uv area, see :mod:`layoutopt.energy.distortion`). The triangulation
    avoids them where a polygon leaves a choice; ``stats["side_faces"]`` counts the ones left
    (this function finds them from the arcs alone, for checks and reports).
    """
    if not len(ov.arc_edges):
        return np.zeros(0, np.int64)
    na = len(layout.arcs)
    arc = np.asarray(layout.segment_arc, np.int64)[ov.arc_edge_segment]
    # sorted codes vertex * na + arc of every (vertex, arc it lies on)
    code = np.unique(np.concatenate([ov.arc_edges[:, 0] * na + arc, ov.arc_edges[:, 1] * na + arc]))
    on_arc = np.zeros(ov.num_vertices, bool)
    on_arc[code // na] = True
    cand = np.flatnonzero(on_arc[ov.F].all(axis=1))
    if not len(cand):
        return cand
    v0 = ov.F[cand, 0]
    lo = np.searchsorted(code, v0 * na)
    cnt = np.searchsorted(code, (v0 + 1) * na) - lo
    face = np.repeat(cand, cnt)
    a = code[np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())] % na

    def has(v):
        q = v * na + a
        pos = np.minimum(np.searchsorted(code, q), len(code) - 1)
        return code[pos] == q

    return np.unique(face[has(ov.F[face, 1]) & has(ov.F[face, 2])])
