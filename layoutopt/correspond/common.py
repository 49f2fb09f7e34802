"""One layout embedded on two surfaces (paper Section 7.6).

The layout and its initial embedding come from surface A (any source: a cage, QuadriFlow, an
automatic layout). Surface B gets its embeddings from A's:

1. B is brought into A's frame (:func:`~layoutopt.correspond.align.align_surfaces`: principal
   axes and ICP, or landmarks);
2. A is warped onto B by a smooth non-rigid ICP (:func:`~layoutopt.correspond.warp.fit_warp`):
   the similarity alone leaves B's stretch, bend or bulges in the closest points;
3. A's nodes, warped into B's frame, go to their closest points on B, and every segment's sleeve
   follows A's path warped the same way (the construction of
   :func:`~layoutopt.embedding.transfer.transfer`, for a surface that is near but not equal);
4. where that projection is not a valid embedding (arcs that cross after shortening on B, a
   broken cyclic order), the repair of :func:`~layoutopt.start.initial.initial_embedding` routes
   the arcs anew between the projected corners (Appendix C).

A is optimized first, for its own distortion (Section 5), and B starts from the projection of
A's *optimized* embedding, then is optimized for its own: the correspondence is fixed only at the
level of the layout (the same patch on both surfaces), and each surface gets the patch shapes that
suit it. B's corners are held near the warped images of A's optimized corners
(:mod:`layoutopt.energy.hold`, weight :data:`HOLD`): without the hold nothing in B's objective
knows the correspondence, and on a non-isometric pair B's corners drift away from it the longer
both run. Optimizing both from the projection of A's initial embedding instead lets each run
drift to its own nearby minimum: on the SMPL man/woman pair (160 patches, 150 iterations each)
that doubled the mean geodesic distance of the map's images to the true ones (0.0156 for the
initial map -> 0.030, relative to the square root of the area), where this order lowered it to
0.011 (``docs/evaluation.md``).
The projection of A's initial embedding is kept too (:attr:`CommonLayout.initial_b`): the map
between the two starts is the "initial" map.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from layoutopt.correspond.align import Alignment, align_surfaces
from layoutopt.correspond.warp import fit_warp
from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.geodesic import sleeves_from_polylines
from layoutopt.embedding.transfer import segment_polylines
from layoutopt.energy.hold import CornerHold
from layoutopt.energy.objective import Objective
from layoutopt.errors import EmbeddingError, MeshError
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.optimize.start import optimizer_start
from layoutopt.start.initial import initial_embedding
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import NODE_MARGIN, locate

#: Default weight of the hold of B's corners (:func:`common_layout`); measured on the generated
#: family of deformed pairs (``docs/evaluation.md``, "Non-isometric pairs").
HOLD = 10.0


@dataclass
class CommonLayout:
    """Two embeddings of one layout, before and after optimization.

    Attributes
    ----------
    initial_a, initial_b : Embedding
        A's valid start and its projection onto B (repaired where needed).
    a, b : Embedding
        A optimized, and B optimized from the projection of ``a`` (the starts when no
        iteration ran).
    alignment : Alignment
        B's frame to A's.
    notes : list of str
        One line per step worth telling the user (the projection's validity, the repair).
    history_a, history_b : list of dict
        The optimizers' histories.
    """

    initial_a: Embedding
    initial_b: Embedding
    a: Embedding
    b: Embedding
    alignment: Alignment
    notes: list[str] = field(default_factory=list)
    history_a: list[dict] = field(default_factory=list)
    history_b: list[dict] = field(default_factory=list)


def check_pair(mesh_a: TriMesh, mesh_b: TriMesh) -> None:
    """Raise :class:`MeshError` unless the two surfaces can carry one layout: the same genus,
    both closed."""
    for m in (mesh_a, mesh_b):
        if m.boundary_loops:
            raise MeshError(
                f"{m.name}: correspondence needs closed surfaces, this one has boundary"
            )
    if mesh_a.genus != mesh_b.genus:
        raise MeshError(
            f"{mesh_a.name} has genus {mesh_a.genus} and {mesh_b.name} genus {mesh_b.genus}: one "
            "layout cannot be embedded on both"
        )


def project_embedding(
    emb_a: Embedding, mesh_b: TriMesh, to_b: Callable[[np.ndarray], np.ndarray]
) -> Embedding:
    """A's embedding moved onto B: nodes at their closest points, sleeves along A's paths.

    Parameters
    ----------
    emb_a : Embedding
    mesh_b : TriMesh
    to_b : callable
        ``(k, 3)`` points of A's frame to B's: :meth:`Alignment.invert
        <layoutopt.correspond.align.Alignment.invert>` or :meth:`Warp.apply
        <layoutopt.correspond.warp.Warp.apply>`.

    Returns
    -------
    Embedding
        Not checked for validity (:func:`initial_embedding` does that).
    """
    nodes, _ = locate(mesh_b, to_b(emb_a.node_positions()), eps=NODE_MARGIN)
    seg = emb_a.layout.segments
    lines = [to_b(P) for P in segment_polylines(emb_a)]
    sleeves = sleeves_from_polylines(
        mesh_b,
        lines,
        first_faces=nodes.face[seg[:, 0]].tolist(),
        last_faces=nodes.face[seg[:, 1]].tolist(),
    )
    return Embedding(mesh_b, emb_a.layout, nodes, sleeves)


def common_layout(
    emb_a: Embedding,
    mesh_b: TriMesh,
    landmarks: np.ndarray | None = None,
    config_a: OptimizerConfig | None = None,
    config_b: OptimizerConfig | None = None,
    alignment: Alignment | None = None,
    rigid: bool = False,
    hold: float = HOLD,
) -> CommonLayout:
    """Embed ``emb_a``'s layout on ``mesh_b`` too and optimize both (see the module docstring).

    Parameters
    ----------
    emb_a : Embedding
        A valid embedding on surface A (an invalid one is repaired like B's).
    mesh_b : TriMesh
        Surface B, normalized.
    landmarks : (k, 2) int array, optional
        Vertex pairs ``(A, B)`` for the alignment.
    config_a, config_b : OptimizerConfig, optional
        Each surface's optimization (iterations, ``weights.w_align``, ...); the defaults when
        omitted. ``iterations=0`` keeps the starts.
    alignment : Alignment, optional
        B's frame to A's when the caller has it (``landmarks`` is then ignored).
    rigid : bool
        Project through the alignment alone, without the non-rigid warp.
    hold : float
        Weight of the hold of B's corners at the warped images of A's optimized corners
        (:mod:`layoutopt.energy.hold`); 0 optimizes B for its own distortion alone.

    Returns
    -------
    CommonLayout

    Raises
    ------
    MeshError
        The surfaces differ in genus or have boundary.
    EmbeddingError
        Neither the projection onto B nor its repair is valid (one line with both reasons).
        When B's optimization cannot start from the projection of A's result (energy not
        finite), it starts from the projection of A's initial embedding; when neither works, B
        keeps the first projection. :attr:`CommonLayout.notes` says which.

    Examples
    --------
    >>> _, emb_a = embed_cage(man, *quadriflow_cage(man.V, man.F, 150), transform=False)
    >>> pair = common_layout(emb_a, woman, config_a=OptimizerConfig(iterations=100))
    >>> pair.a, pair.b  # the optimized embeddings of one layout
    """
    mesh_a = emb_a.mesh
    check_pair(mesh_a, mesh_b)
    cfg_a, cfg_b = config_a or OptimizerConfig(), config_b or OptimizerConfig()
    notes = []
    start_a = initial_embedding(mesh_a, emb_a, cfg_a.sample_spacing, cfg_a.segments_per_arc)
    notes.append(f"{mesh_a.name}: {start_a.note()}")
    emb_a = start_a.valid_embedding()
    al = alignment if alignment is not None else align_surfaces(mesh_a, mesh_b, landmarks)
    notes.append(
        f"{mesh_b.name} aligned to {mesh_a.name} ({al.method}): scale {al.scale:.4g}, residual "
        f"{al.error:.4g} of the surface size"
    )
    to_b = al.invert
    if not rigid:
        warp = fit_warp(mesh_a, mesh_b, al)
        to_b = warp.apply
        notes.append(
            f"{mesh_a.name} warped onto {mesh_b.name}: residual {warp.error:.4g} of the surface size"
        )
    initial_b = _projected(emb_a, mesh_b, to_b, cfg_b, notes)
    out_a, hist_a = _optimized(emb_a, cfg_a, notes)
    start_b = initial_b
    if out_a is not emb_a:
        try:
            start_b = _projected(out_a, mesh_b, to_b, cfg_b, notes)
        except EmbeddingError as exc:
            notes.append(f"{exc}; B starts from the projection of A's initial embedding")
    anchors = None
    if hold > 0:
        corners = np.flatnonzero(out_a.layout.is_corner)
        points, _ = locate(mesh_b, to_b(out_a.nodes[corners].positions(mesh_a)))
        anchors = CornerHold(points.positions(mesh_b), hold)
    out_b, hist_b = start_b, []
    # The projection of A's result first; when B cannot be optimized from there (a repaired
    # projection can be a valid overlay whose energy is not finite: a patch whose cotangent map
    # collapses a triangle), the projection of A's initial embedding, which the hold then pulls
    # towards the images of A's result.
    for start in (start_b, initial_b) if start_b is not initial_b else (start_b,):
        try:
            out_b, hist_b = _optimized(start, cfg_b, notes, anchors)
            break
        except EmbeddingError as exc:
            which = "A's result" if start is start_b else "A's initial embedding"
            notes.append(f"{mesh_b.name}: not optimized from the projection of {which} ({exc})")
    else:
        # the map of a start (uniform weights where the cotangent one flips) is still the
        # layout's correspondence
        notes.append(f"{mesh_b.name}: B is the projection of A's result")
    return CommonLayout(emb_a, initial_b, out_a, out_b, al, notes, hist_a, hist_b)


def common_collection(
    emb_a: Embedding,
    meshes_b: list[TriMesh],
    config_a: OptimizerConfig | None = None,
    config_b: OptimizerConfig | None = None,
    keep_orientation: bool = False,
    hold: float = HOLD,
) -> list[CommonLayout]:
    """:func:`common_layout` of ``emb_a``'s layout with every surface of ``meshes_b``: A (the
    reference) optimized once, in the first pair, and every B optimized from the projection of
    that result, as in a pair.

    Parameters
    ----------
    emb_a : Embedding
        The layout on the reference surface.
    meshes_b : list of TriMesh
        The other surfaces (at least one).
    config_a, config_b : OptimizerConfig, optional
    keep_orientation : bool
        Align each B by ICP from the identity (``correspond --keep-orientation``) rather than by
        the best principal-axes rotation.
    hold : float
        Weight of the hold of each B's corners (:func:`common_layout`).

    Returns
    -------
    list of CommonLayout
        One per B; every one's ``a`` is the first's (the reference optimized once).
    """
    from dataclasses import replace

    cfg_a = config_a or OptimizerConfig()
    out = []
    for k, mesh_b in enumerate(meshes_b):
        al = align_surfaces(emb_a.mesh, mesh_b, rotation=np.eye(3)) if keep_orientation else None
        if k == 0:
            out.append(common_layout(emb_a, mesh_b, None, cfg_a, config_b, al, hold=hold))
            continue
        ref = out[0].a
        pair = common_layout(
            ref, mesh_b, None, replace(cfg_a, iterations=0), config_b, al, hold=hold
        )
        # The reference is the first pair's result whatever the validity check did to it here.
        pair.a, pair.notes = ref, pair.notes[1:]
        out.append(pair)
    return out


def _projected(
    emb_a: Embedding,
    mesh_b: TriMesh,
    to_b: Callable[[np.ndarray], np.ndarray],
    cfg: OptimizerConfig,
    notes: list[str],
) -> Embedding:
    """:func:`project_embedding`, repaired when invalid; one note on what happened."""
    try:
        projected = project_embedding(emb_a, mesh_b, to_b)
        projected.paths  # noqa: B018  (shorten now: a failure here is the projection's)
    except EmbeddingError as exc:
        raise EmbeddingError(f"{mesh_b.name}: the projection of the layout fails: {exc}") from None
    start = initial_embedding(mesh_b, projected, cfg.sample_spacing, cfg.segments_per_arc)
    notes.append(f"{mesh_b.name}: {start.note()}")
    return start.valid_embedding()


def _optimized(
    emb: Embedding, cfg: OptimizerConfig, notes: list[str], hold: CornerHold | None = None
) -> tuple[Embedding, list[dict]]:
    """``emb`` optimized, begun as ``optimize`` begins (:func:`optimizer_start`: a start whose
    map folds too hard, such as a repaired projection on B, is begun on a smoothed copy), its
    corners held at ``hold``'s anchors when given."""
    if cfg.iterations <= 0:
        return emb, []
    objective = None if hold is None else Objective(emb.mesh, cfg.weights, hold=hold)
    begun = optimizer_start(emb, cfg, objective=objective)
    if begun.note:
        notes.append(f"{emb.mesh.name}: {begun.note}")
    opt = begun.begin(cfg)
    history = opt.run()
    return opt.result.embedding, history
