"""Compatible quad meshes: one layout embedded on several surfaces, quads with one set of chord
integers on all (paper, Sections 7.5 and 7.6 together).

The embeddings of a :class:`~layoutopt.correspond.common.CommonLayout` (or of a collection: one
reference and the others each embedded against it) are embeddings of one layout: the same
corners, arcs and patches in the same order (resampling renumbers only the samples inside the
arcs, :func:`~layoutopt.embedding.resample.resample`). Extraction numbers its vertices by that
structure alone (corners, then the points inside each arc, then each patch's grid,
:func:`~layoutopt.quads.extract.extract_quads`), so with the same chord integers every surface
gets the same quads ``Q``: vertex ``i`` of one quad mesh corresponds to vertex ``i`` of the
others. :func:`compatible_quads` extracts them and checks that, rather than assume it.

*Which integers.* One set, fitted to all surfaces at once: the arc lengths the fit sees
(:func:`mean_arc_lengths`) are the mean over the embeddings of each arc's embedded length, on
the unit-area surfaces. Integers fitted to the reference alone would give another surface
stretched cells wherever its patches differ in shape (the woman's hips against the man's);
with the mean, the cells are as square on average over the collection as one grid allows, and
the choice does not depend on which surface is called the reference. (The size options that
name integers outright, a quad mesh's grids, apply as given.)

*Against ground truth.* Where two surfaces share their connectivity (the same face list, as
SMPL's bodies), the true image of a point in face ``f`` at barycentrics ``b`` on one is the point
in face ``f`` at ``b`` on the other; :func:`truth_errors` measures each quad vertex of B against
the true image of the same vertex of A.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import LayoutError
from layoutopt.quads.extract import QuadExtraction, extract_quads
from layoutopt.quads.sizes import ChordSizes, chord_sizes, embedded_arc_lengths
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import locate


def mean_arc_lengths(embeddings: Sequence[Embedding]) -> np.ndarray:
    """(A,) mean embedded length of every arc over embeddings of one layout (each on its own
    unit-area surface), what :mod:`~layoutopt.quads.sizes` fits the chord integers to.

    Raises
    ------
    LayoutError
        The embeddings' layouts have different arc counts (not one layout).
    """
    lengths = [embedded_arc_lengths(e) for e in embeddings]
    if len({len(x) for x in lengths}) != 1:
        raise LayoutError(
            f"the embeddings have {sorted({len(x) for x in lengths})} arcs: not one layout"
        )
    return np.mean(lengths, axis=0)


def carry_sizes(sizes: ChordSizes, layout) -> ChordSizes:
    """The chord integers ``sizes`` for another embedding's ``layout`` of the same layout: the
    same integer on every arc (so the same grid on every patch, T-junctions included).

    Raises
    ------
    LayoutError
        ``layout`` has other arcs, chords or patches (not the same layout).
    """
    if layout.num_arcs != len(sizes.chord_of_arc) or layout.num_patches != len(sizes.patch_size):
        raise LayoutError(
            f"chord integers for {len(sizes.chord_of_arc)} arcs and {len(sizes.patch_size)} "
            f"patches, this layout has {layout.num_arcs} and {layout.num_patches}: not one layout"
        )
    carried = chord_sizes(layout, sizes.sizes, edge_length=sizes.edge_length, source=sizes.source)
    if not (
        np.array_equal(carried.arc_size, sizes.arc_size)
        and np.array_equal(carried.patch_size, sizes.patch_size)
    ):
        raise LayoutError("the chords of the two layouts differ: not one layout")
    return carried


def compatible_quads(embeddings: Sequence[Embedding], sizes: ChordSizes) -> list[QuadExtraction]:
    """Quad meshes of embeddings of one layout with the chord integers ``sizes`` on all.

    Parameters
    ----------
    embeddings : sequence of Embedding
        Valid embeddings of one quad layout (a pair's ``a`` and ``b``, a collection's members).
    sizes : ChordSizes
        Chord integers made for any of them (:func:`mean_arc_lengths` fits them to all).

    Returns
    -------
    list of QuadExtraction
        One per embedding, all with the same ``Q`` and ``quad_patch``.

    Raises
    ------
    LayoutError
        The embeddings are not of one layout, or (a bug, checked rather than assumed) two
        extractions differ in connectivity.
    EmbeddingError
        :func:`~layoutopt.quads.extract.extract_quads`'s.

    Examples
    --------
    >>> sizes = sizes_fitted_to_quad_count(pair.a.layout, mean_arc_lengths([pair.a, pair.b]), 3000)
    >>> qa, qb = compatible_quads([pair.a, pair.b], sizes)
    >>> qa.V[i], qb.V[i]  # corresponding points
    """
    out = [extract_quads(e, carry_sizes(sizes, e.layout)) for e in embeddings]
    first = out[0]
    for k, q in enumerate(out[1:], start=1):
        if not (
            np.array_equal(q.Q, first.Q)
            and np.array_equal(q.quad_patch, first.quad_patch)
            and q.num_vertices == first.num_vertices
        ):
            raise LayoutError(
                f"quad mesh {k} ({q.num_quads} quads, {q.num_vertices} vertices) has another "
                f"connectivity than quad mesh 0 ({first.num_quads}, {first.num_vertices})"
            )
    return out


def same_connectivity(mesh_a: TriMesh, mesh_b: TriMesh) -> bool:
    """Whether the two surfaces share vertex count and face list (vertex ``i`` of one is vertex
    ``i`` of the other: a known correspondence)."""
    return mesh_a.num_vertices == mesh_b.num_vertices and np.array_equal(mesh_a.F, mesh_b.F)


def truth_errors(quads_a: QuadExtraction, quads_b: QuadExtraction, mesh_a, mesh_b) -> np.ndarray:
    """Distance on B between each quad vertex of B and the true image of the same vertex of A,
    relative to the square root of B's area.

    The true image: the vertex of A located on ``mesh_a`` (its closest point: face and
    barycentrics; the quad vertices lie on the surface) and put at the same face and
    barycentrics on ``mesh_b``. The distance is Euclidean (a lower bound of the geodesic one,
    equal to it to first order at the errors seen here).

    Raises
    ------
    LayoutError
        The surfaces do not share their connectivity (no ground truth).
    """
    if not same_connectivity(mesh_a, mesh_b):
        raise LayoutError(
            f"{mesh_a.name} and {mesh_b.name} do not share their faces: no ground truth"
        )
    points, _ = locate(mesh_a, quads_a.V, eps=0.0)
    truth = np.einsum("kj,kjd->kd", points.bary, mesh_b.V[mesh_b.F[points.face]])
    return np.linalg.norm(quads_b.V - truth, axis=1) / np.sqrt(mesh_b.total_area)


def error_stats(err: np.ndarray) -> dict:
    """Mean, 95th percentile and max of errors (relative to the square root of the area)."""
    return {
        "mean": float(err.mean()),
        "p95": float(np.percentile(err, 95)),
        "max": float(err.max()),
        "count": len(err),
    }


def quad_checks(quads: QuadExtraction, mesh: TriMesh) -> dict:
    """What makes a quad mesh usable, measured: ``closed`` and ``manifold`` (extraction refuses
    anything else, :class:`~layoutopt.layout.quadmesh.QuadMesh`), ``inverted`` (Verdict's
    scaled Jacobian ``<= 0``, the count of :func:`~layoutopt.quads.quality.quality_summary`) and
    ``flipped`` (quads whose normal points against the surface's at their centre)."""
    from layoutopt.layout.quadmesh import QuadMesh
    from layoutopt.quads.quality import quad_quality

    qm = QuadMesh(quads.V, quads.Q, name="compatible quad mesh")  # refuses non-manifold
    # Closed and oriented, counted again here: every directed edge once, and its reverse once.
    he = np.stack([quads.Q, np.roll(quads.Q, -1, axis=1)], axis=2).reshape(-1, 2)
    n = int(len(quads.V))
    code = he[:, 0] * n + he[:, 1]
    unique = len(np.unique(code)) == len(code)
    paired = np.isin(he[:, 1] * n + he[:, 0], code).all()
    sj = quad_quality(quads.V, quads.Q).scaled_jacobian
    P = quads.V[quads.Q]
    n = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
    points, _ = locate(mesh, P.mean(axis=1), eps=0.0)
    flipped = int((np.einsum("kd,kd->k", n, mesh.face_normals[points.face]) <= 0).sum())
    return {
        "quads": qm.num_quads,
        "vertices": qm.num_vertices,
        "closed": bool(unique and paired),
        "manifold": True,
        "euler": qm.euler_characteristic,
        "inverted": int((sj <= 0).sum()),
        "flipped": flipped,
        "sj_min": float(sj.min()),
    }
