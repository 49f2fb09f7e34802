"""Integer-grid quad extraction from an embedded quad layout (paper, Section 7.5, steps 2 to 4).

With one integer per chord (:mod:`layoutopt.quads.sizes`) patch ``p`` becomes an ``n x m`` grid.
Its quad-mesh vertices are

* the layout's corners, where the embedding puts them;
* on every arc with ``k`` quads along it, the ``k - 1`` points at arc lengths ``j L / k`` of the
  embedded arc (the overlay's polyline), computed once per arc so that the two patches of an arc
  share them and the mesh is welded exactly;
* inside the patch, the points ``(i, j)``, ``0 < i < n``, ``0 < j < m``, of the inverse of the
  patch's harmonic map onto ``[0, n] x [0, m]``.

The harmonic map is the energy's scaled to the patch's grid
(:func:`~layoutopt.energy.grid_maps.patch_grid_maps`); patches whose cotangent map flips
triangles use the uniform-weight map and are reported.

Locating the grid points needs no search structure: they are the integer points, so every
non-degenerate uv triangle lists the integer points in its bounding box (the integer lattice is
the spatial index) and keeps those with barycentrics ``>= -BARY_TOL``; a point on an edge
shared by several triangles takes the one it is deepest in. The barycentrics, clipped to the
triangle, interpolate the overlay triangle's 3D corners; overlay triangles lie in target faces, so
the point lies on the surface.

The result is checked with :class:`~layoutopt.layout.quadmesh.QuadMesh` (closed, manifold,
consistently oriented, pure quads), its Euler characteristic against the surface's, and every
vertex of valence other than 4 against the layout corner it must be.

*T-junctions* (paper, Appendix B). A side of a patch may run through T-junctions, the corners
of the patches across it; its grid points are those of its arcs one after the other (the chord
integers make opposite sides equal, :mod:`layoutopt.quads.sizes`), so a T-junction is a grid
vertex of the patch over its bar, on its side, and a corner of the two others: a regular vertex
of the quad mesh (valence 4). The harmonic map parametrizes such a side
(:func:`~layoutopt.energy.grid_maps.tjunction_knots`): piecewise by arc length, each arc of a side onto its own stretch of
``[0, n]``, so that a T-junction maps onto its grid index (the quads of the arcs before it) and
the cells next to it are not sheared when its place on the side and its index disagree.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding, mesh_fingerprint
from layoutopt.energy.grid_maps import (
    double_areas,
    patch_grid_maps,
    patch_turns,
    tjunction_knots,
)
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.files import StagedResult
from layoutopt.formats import polygon_mesh_format, write_polygon_mesh
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.record import NODE, Overlay
from layoutopt.quads.quality import MEASURES, quad_quality
from layoutopt.quads.sizes import ChordSizes, side_arc_counts
from layoutopt.surface.mesh import Similarity

FORMAT = "layoutopt-quads"
VERSION = 1
#: Sidecar key of :func:`layout_signature` (which layout the chord integers belong to).
LAYOUT_KEY = "layout_signature"

#: A grid point belongs to a uv triangle when its barycentrics are all at least ``-BARY_TOL``.
BARY_TOL = 1e-9

#: uv triangles with twice their area below this (grid units) hold no grid point of their own.
AREA_TOL = 1e-15


@dataclass
class QuadExtraction:
    """A quad mesh extracted from an embedded quad layout.

    Attributes
    ----------
    V : (n, 3) float64
        Vertices on the surface, in the coordinates of the embedding's mesh: the layout corners
        first (``vertex_node``), then the points inside the arcs, arc by arc, then the points
        inside the patches, patch by patch.
    Q : (m, 4) int64
        Quads, counter-clockwise seen from outside, patch by patch; the quads of patch ``p`` are
        its ``n x m`` grid in row-major order ``i m + j``: column ``i`` counted along side 0 from
        corner 0, row ``j`` from side 0 towards side 2, as in
        :attr:`~layoutopt.layout.init.base_complex.QuadLayout.patch_quads`.
    quad_patch : (m,) int64
        Layout patch of each quad.
    vertex_node : (c,) int64
        Layout corner node of each of the first ``c`` vertices.
    arc_vertices : list of (k_a + 1,) int64 arrays
        The vertices along each arc, from its first corner to its last.
    sizes : ChordSizes
        The chord integers and patch grids used.
    fallback_patches : (k,) int64
        Patches whose cotangent map flipped triangles and that used the uniform-weight map.
    transform : Similarity
        The embedding's mesh's normalization; :meth:`save` writes ``transform.invert(V)``.
    fingerprint : str
        :func:`~layoutopt.embedding.embedding.mesh_fingerprint` of the mesh.
    layout_signature : str
        :func:`layout_signature` of the embedding's layout.
    stats : dict
        ``quads``, ``vertices``, ``euler``, ``irregular_valence`` (``{valence: count}``),
        ``fallback_patches`` (count), ``flipped_uv_faces`` (flipped triangles of the cotangent
        maps), ``grid_points`` (located interior points), ``seconds`` (per step).
    """

    V: np.ndarray
    Q: np.ndarray
    quad_patch: np.ndarray
    vertex_node: np.ndarray
    arc_vertices: list[np.ndarray]
    sizes: ChordSizes
    fallback_patches: np.ndarray
    transform: Similarity
    fingerprint: str
    layout_signature: str
    stats: dict = field(default_factory=dict)

    @property
    def num_quads(self) -> int:
        return len(self.Q)

    @property
    def num_vertices(self) -> int:
        return len(self.V)

    def save(
        self,
        path: str | Path,
        extra: Mapping[str, Callable[[Path], object]] | None = None,
        owned: Sequence[str] = (),
    ) -> Path:
        """Write the quads in the mesh file's coordinates, the sidecar JSON, and the files of
        ``extra``, all in one commit.

        The suffix names the format (:func:`layoutopt.formats.write_polygon_mesh`): OBJ groups
        the quads by patch (``g patch_<id>``), PLY and VTK carry the patch id and the quad
        quality (:data:`~layoutopt.quads.quality.MEASURES`) per quad; the sidecar
        (:func:`sidecar_path`) holds the counts, the mesh's fingerprint, the layout's
        :func:`layout_signature`, the chord integers (:meth:`ChordSizes.report`), each quad's
        patch id and each written file's SHA-256. They are written together
        (:class:`~layoutopt.files.StagedResult`, the sidecar last): an interruption leaves the
        previous result or the new one.

        Parameters
        ----------
        path : str or Path
            Output ``.obj``, ``.ply``, ``.vtk`` or ``.vtu``.
        extra : mapping of str to callable, optional
            More files of the result beside ``path``: file name -> a function that writes the
            file at the path it is given (``quads --quantize``'s re-optimized embedding).
        owned : sequence of str
            File names beside ``path`` that an earlier result may have left and that go when
            this one does not write them (:class:`~layoutopt.files.StagedResult`).

        Returns
        -------
        Path
            The sidecar written.
        """
        path = Path(path)
        side = sidecar_path(path)
        extra = dict(extra or {})
        owned = (path.name, *owned, *extra)
        with StagedResult(path.parent, side.name, owned=owned) as result:
            for name, write in extra.items():
                write(result.path(name))
            self.write_mesh(result.path(path.name))
            return result.commit(self.sidecar())

    def write_mesh(self, path: str | Path) -> None:
        """Write the quads alone (no sidecar), in the mesh file's coordinates; the suffix names
        the format, as in :meth:`save`. For a caller that commits them with other files
        (``layoutopt correspond --quads``), with :meth:`sidecar` beside them."""
        path = Path(path)
        V = self.transform.invert(self.V)
        quality = None
        if polygon_mesh_format(path, "quad mesh") != ".obj":  # OBJ has no per-quad values
            q = quad_quality(V, self.Q)
            quality = {m: getattr(q, m) for m in MEASURES}
        write_polygon_mesh(
            path,
            V,
            self.Q,
            patch=self.quad_patch,
            cell_data=quality,
            comment=f"layoutopt quads: {self.num_quads} quads, {self.num_vertices} vertices",
        )

    def sidecar(self) -> dict:
        """The sidecar's content (:meth:`save`), without the files' hashes."""
        stats = {k: v for k, v in self.stats.items() if k != "seconds"}
        return {
            "format": FORMAT,
            "version": VERSION,
            "mesh_fingerprint": self.fingerprint,
            LAYOUT_KEY: self.layout_signature,
            **stats,
            "fallback_patch_ids": self.fallback_patches.tolist(),
            "chords": self.sizes.report(),
            "quad_patch": self.quad_patch.tolist(),
        }


def layout_signature(layout) -> str:
    """A hash of which patch lies across each side of every patch: the same for every embedding
    of one layout (resampling renumbers nodes and arcs but keeps the patches and their first
    sides), different for another layout with as many patches."""
    import hashlib
    import json

    owner = {(arc, sign): p for p, cyc in enumerate(layout.patches) for arc, sign in cyc}
    across = [
        [[owner.get((arc, -sign), -1) for arc, sign in side] for side in sides]
        for sides in layout.patch_sides
    ]
    return hashlib.sha256(json.dumps(across).encode()).hexdigest()[:16]


def sidecar_path(path: str | Path) -> Path:
    """The sidecar JSON of a quad-mesh OBJ: ``Q.obj`` -> ``Q.quads.json``."""
    return Path(path).with_suffix(".quads.json")


def extract_quads(
    emb: Embedding, sizes: ChordSizes, overlay: Overlay | None = None
) -> QuadExtraction:
    """Extract the integer-grid quad mesh of an embedded quad layout (see the module docstring).

    Parameters
    ----------
    emb : Embedding
        A valid embedding of a quad layout.
    sizes : ChordSizes
        Chord integers for ``emb.layout`` (:mod:`layoutopt.quads.sizes`).
    overlay : Overlay, optional
        ``build_overlay(emb)`` when the caller has it.

    Returns
    -------
    QuadExtraction

    Raises
    ------
    EmbeddingError
        The embedding is invalid, or a patch's uniform-weight map still flips triangles or
        leaves a grid point outside its uv triangles (numerical failure; one line naming the
        patch).
    LayoutError
        ``sizes`` belongs to another layout.

    Examples
    --------
    >>> from layoutopt.quads.sizes import embedded_arc_lengths, sizes_for_quad_count
    >>> sizes = sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), 4000)
    >>> quads = extract_quads(emb, sizes)
    >>> quads.save("bunny_quads.obj")
    """
    t0 = time.perf_counter()
    layout = emb.layout
    _check_sizes(layout, sizes)
    ov = build_overlay(emb) if overlay is None else overlay
    if not ov.is_valid:
        raise EmbeddingError(f"invalid embedding: {ov.reason}")
    t1 = time.perf_counter()
    system = PatchSystem.of_overlay(ov, layout.num_patches)
    turn = patch_turns(layout, system, ov)
    nm = sizes.patch_size
    knots = (
        tjunction_knots(layout, system, ov, side_arc_counts(sizes), turn)
        if layout.tjunctions
        else None
    )
    uv, flipped, fallback = patch_grid_maps(system, ov, nm, turn, knots)
    t2 = time.perf_counter()

    node_vertex = np.full(layout.num_nodes, -1, dtype=np.int64)
    is_node = ov.vkind == NODE
    node_vertex[ov.vref[is_node]] = np.flatnonzero(is_node)
    corners = np.flatnonzero(layout.is_corner)
    arc_points, arc_vertices = _arc_points(layout, system, ov, sizes, turn, corners, node_vertex)
    inner, inner_start = _interior_points(system, ov, uv, nm)
    V = np.concatenate([ov.V[node_vertex[corners]], arc_points, inner])
    Q, quad_patch = _quads(layout, nm, arc_vertices, len(corners) + len(arc_points) + inner_start)
    t3 = time.perf_counter()
    qm = _check(emb, Q, V, corners)
    stats = {
        "quads": qm.num_quads,
        "vertices": qm.num_vertices,
        "euler": qm.euler_characteristic,
        "irregular_valence": qm.valence_histogram(),
        "fallback_patches": len(fallback),
        "flipped_uv_faces": len(flipped),
        "grid_points": len(inner),
        "seconds": {
            "overlay": t1 - t0,
            "maps": t2 - t1,
            "points": t3 - t2,
            "check": time.perf_counter() - t3,
        },
    }
    return QuadExtraction(
        V=V,
        Q=Q,
        quad_patch=quad_patch,
        vertex_node=corners,
        arc_vertices=arc_vertices,
        sizes=sizes,
        fallback_patches=fallback,
        transform=emb.mesh.transform,
        fingerprint=mesh_fingerprint(emb.mesh),
        layout_signature=layout_signature(layout),
        stats=stats,
    )


def _check_sizes(layout, sizes: ChordSizes) -> None:
    """``sizes`` must be this layout's (:meth:`ChordSizes.is_for`)."""
    if not sizes.is_for(layout):
        raise LayoutError(
            f"chord sizes were made for another layout ({len(sizes.chord_of_arc)} arcs, "
            f"{len(sizes.patch_size)} patches; this one has {layout.num_arcs} and "
            f"{layout.num_patches})"
        )


# ---------------------------------------------------------------------- grid points
def _arc_points(
    layout,
    system: PatchSystem,
    ov: Overlay,
    sizes: ChordSizes,
    turn: np.ndarray,
    corners,
    node_vertex: np.ndarray,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The ``k - 1`` points inside every arc at arc lengths ``j L / k``, and each arc's vertex ids.

    The arc's polyline is the overlay side of the patch on its left (where it runs forward; a
    boundary arc's one patch otherwise), cut at the nodes on that side (T-junctions) when the
    side has several arcs.
    """
    A = layout.num_arcs
    chains: list[np.ndarray] = [None] * A
    sides = system.side_chains()
    for p, patch_sides in enumerate(layout.patch_sides):
        for k, side in enumerate(patch_sides):
            # an arc's polyline comes from the patch on its left, but a boundary arc has one
            # patch, on its right when the arc runs against its loop
            own = [(a, s) for a, s in side if s > 0 or layout.is_boundary_arc[a]]
            if not own:
                continue
            pairs = sides[p][(k - turn[p]) % 4]
            chain = np.concatenate([pairs[:1, 0], pairs[:, 1]])
            if len(side) == 1:
                chains[side[0][0]] = chain if side[0][1] > 0 else chain[::-1]
                continue
            # Overlay position of every node on the side: each lies on the chain once.
            where = {int(v): i for i, v in enumerate(chain) if ov.vkind[v] == NODE}
            for a, s in own:
                ends = (0, -1) if s > 0 else (-1, 0)  # the arc's ends in the side's direction
                i, j = (where[int(node_vertex[layout.arcs[a][e]])] for e in ends)
                chains[a] = chain[i : j + 1] if s > 0 else chain[i : j + 1][::-1]
    k = sizes.arc_size
    lens = np.array([len(c) for c in chains], dtype=np.int64)
    flat = np.concatenate(chains)
    arc = np.repeat(np.arange(A), lens)
    start = np.concatenate([[0], np.cumsum(lens)[:-1]])
    P = ov.V[flat]
    step = np.zeros(len(flat))
    step[1:] = np.linalg.norm(P[1:] - P[:-1], axis=1)
    step[start] = 0.0
    s = np.cumsum(step)
    s -= s[start][arc]
    total = s[start + lens - 1]
    # Arc a's points live in [2 a, 2 a + 1]: one sorted key over all arcs, one searchsorted.
    key = 2.0 * arc + s / total[arc]
    n_in = k - 1
    t_arc = np.repeat(np.arange(A), n_in)
    j = np.arange(n_in.sum()) - np.repeat(np.cumsum(n_in) - n_in, n_in) + 1
    target = 2.0 * t_arc + j / k[t_arc]
    i = np.searchsorted(key, target, side="right") - 1
    i = np.clip(i, start[t_arc], start[t_arc] + lens[t_arc] - 2)
    den = key[i + 1] - key[i]
    w = np.where(den > 0, (target - key[i]) / np.where(den > 0, den, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0)[:, None]
    points = (1.0 - w) * P[i] + w * P[i + 1]
    corner_id = np.full(layout.num_nodes, -1, dtype=np.int64)
    corner_id[corners] = np.arange(len(corners))
    first = len(corners) + np.concatenate([[0], np.cumsum(n_in)[:-1]])
    arc_vertices = [
        np.concatenate(
            [
                [corner_id[layout.arcs[a][0]]],
                first[a] + np.arange(n_in[a]),
                [corner_id[layout.arcs[a][-1]]],
            ]
        ).astype(np.int64)
        for a in range(A)
    ]
    return points, arc_vertices


def _interior_points(
    system: PatchSystem, ov: Overlay, uv: np.ndarray, nm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the grid points ``0 < i < n``, ``0 < j < m`` of every patch, patch by patch,
    point ``(i, j)`` of patch ``p`` at ``start[p] + (i - 1) (m - 1) + (j - 1)``.

    Returns
    -------
    points : (g, 3) float64
    start : (P,) int64
    """
    n_in, m_in = nm[:, 0] - 1, nm[:, 1] - 1
    count = n_in * m_in
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    g = int(count.sum())
    if g == 0:
        return np.zeros((0, 3)), start
    fp = system.face_patch
    T = uv[system.face_copies]  # (nf, 3, 2)
    a2 = double_areas(system, uv)
    lo, hi = T.min(axis=1), T.max(axis=1)
    i0 = np.maximum(1, np.ceil(lo[:, 0] - BARY_TOL)).astype(np.int64)
    i1 = np.minimum(n_in[fp], np.floor(hi[:, 0] + BARY_TOL)).astype(np.int64)
    j0 = np.maximum(1, np.ceil(lo[:, 1] - BARY_TOL)).astype(np.int64)
    j1 = np.minimum(m_in[fp], np.floor(hi[:, 1] + BARY_TOL)).astype(np.int64)
    wi, wj = np.maximum(0, i1 - i0 + 1), np.maximum(0, j1 - j0 + 1)
    cnt = np.where(a2 > AREA_TOL, wi * wj, 0)
    f = np.repeat(np.arange(len(T)), cnt)
    q = np.arange(len(f)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    i = i0[f] + q // wj[f]
    j = j0[f] + q % wj[f]
    A, B, C = T[f, 0], T[f, 1], T[f, 2]
    Px, Py = i - A[:, 0], j - A[:, 1]
    lb = (Px * (C[:, 1] - A[:, 1]) - Py * (C[:, 0] - A[:, 0])) / a2[f]
    lc = ((B[:, 0] - A[:, 0]) * Py - (B[:, 1] - A[:, 1]) * Px) / a2[f]
    bary = np.stack([1.0 - lb - lc, lb, lc], axis=1)
    depth = bary.min(axis=1)
    ok = depth >= -BARY_TOL
    f, i, j, bary, depth = f[ok], i[ok], j[ok], bary[ok], depth[ok]
    pid = start[fp[f]] + (i - 1) * m_in[fp[f]] + (j - 1)
    order = np.lexsort((-depth, pid))
    keep = order[np.r_[True, pid[order][1:] != pid[order][:-1]]]
    found = np.zeros(g, bool)
    found[pid[keep]] = True
    if not found.all():
        miss = np.flatnonzero(~found)
        p = int(np.searchsorted(start, miss[0], side="right") - 1)
        raise EmbeddingError(
            f"patch {p}: {int((np.searchsorted(start, miss, side='right') - 1 == p).sum())} grid "
            f"points lie in no uv triangle ({len(miss)} in all)"
        )
    w = np.clip(bary[keep], 0.0, None)
    w /= w.sum(axis=1, keepdims=True)
    points = np.empty((g, 3))
    points[pid[keep]] = np.einsum("gk,gkd->gd", w, ov.V[ov.F[f[keep]]])
    return points, start


# ---------------------------------------------------------------------- quads
def _quads(
    layout, nm: np.ndarray, arc_vertices: list[np.ndarray], inner_start: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The ``n x m`` quads of every patch from its grid of vertex ids.

    Grid vertex ``(i, j)`` of patch ``p``, ``0 <= i <= n``, ``0 <= j <= m``: side 0 is ``j = 0``
    from corner 0 (``i = 0``) to corner 1, side 1 is ``i = n`` upwards, side 2 is ``j = m`` from
    ``i = n`` back to ``i = 0``, side 3 is ``i = 0`` downwards; the inside is
    ``inner_start[p] + (i - 1) (m - 1) + (j - 1)``.
    """
    P = layout.num_patches
    n, m = nm[:, 0], nm[:, 1]
    size = (n + 1) * (m + 1)
    p = np.repeat(np.arange(P), size)
    q = np.arange(len(p)) - np.repeat(np.cumsum(size) - size, size)
    mp, np_ = m[p], n[p]
    i, j = q // (mp + 1), q % (mp + 1)
    G = inner_start[p] + (i - 1) * (mp - 1) + (j - 1)
    # The vertices along every side from its start corner: its arcs' vertices one after the
    # other (several arcs where the side runs through T-junctions).
    side_vertices = []
    for patch_sides in layout.patch_sides:
        for side in patch_sides:
            runs = [arc_vertices[a] if s > 0 else arc_vertices[a][::-1] for a, s in side]
            side_vertices.append(np.concatenate([runs[0]] + [r[1:] for r in runs[1:]]))
    lens = np.array([len(v) for v in side_vertices], dtype=np.int64).reshape(P, 4)
    start = np.concatenate([[0], np.cumsum(lens.ravel())[:-1]]).reshape(P, 4)
    flat = np.concatenate(side_vertices)
    # Position along each side (from its start corner).
    along = [i, j, np_ - i, mp - j]
    on_side = [j == 0, i == np_, j == mp, i == 0]
    for k in range(4):
        sel = on_side[k]
        G[sel] = flat[start[p[sel], k] + along[k][sel]]
    base = np.repeat(np.cumsum(size) - size, n * m)
    qp = np.repeat(np.arange(P), n * m)
    r = np.arange(len(qp)) - np.repeat(np.cumsum(n * m) - n * m, n * m)
    mq = m[qp]
    ci, cj = r // mq, r % mq
    v00 = base + ci * (mq + 1) + cj
    Q = np.stack([G[v00], G[v00 + mq + 1], G[v00 + mq + 2], G[v00 + 1]], axis=1)
    return Q.astype(np.int64), qp.astype(np.int64)


def _check(emb: Embedding, Q: np.ndarray, V: np.ndarray, corners: np.ndarray) -> QuadMesh:
    """Validate the quad mesh: manifold and oriented (:class:`QuadMesh`), the surface's Euler
    characteristic, irregular vertices exactly at layout corners of their valence (a T-junction:
    one quad in each of its two base patches, two in the patch over its bar, so valence 4)."""
    qm = QuadMesh(V, Q, name="extracted quad mesh")
    chi = 2 - 2 * emb.mesh.genus
    if qm.euler_characteristic != chi:
        raise LayoutError(
            f"extracted quad mesh has Euler characteristic {qm.euler_characteristic}, the "
            f"surface {chi}"
        )
    want = np.full(qm.num_vertices, 4, dtype=np.int64)
    lay = emb.layout
    want[: len(corners)] = lay.valence[corners] + (lay.tjunction_patch[corners] >= 0)
    if (qm.valence != want).any():
        v = int(np.flatnonzero(qm.valence != want)[0])
        raise LayoutError(
            f"extracted quad vertex {v} has valence {qm.valence[v]}, expected {want[v]}"
        )
    return qm
