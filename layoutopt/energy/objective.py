"""The objective of the optimization and its gradient w.r.t. every node's tangent displacement.

The chain (paper Sections 4-5; ``docs/architecture.md``): node tangent displacements ``d`` (N, 2) in each
node's face frame -> barycentrics -> node positions and crossing parameters ``t`` (line-line
intersections in the unfolded sleeves, see ``docs/contracts.md``) -> overlay vertex positions ->
energy terms. The combinatorics (sleeves, overlay) are fixed at ``d = 0``; the gradient is the
exact derivative of the energy for that combinatorics.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, field

import numpy as np
import torch

from layoutopt.embedding.embedding import Embedding
from layoutopt.energy.alignment import alignment_energy
from layoutopt.energy.corners import corner_energy
from layoutopt.energy.distortion import patch_distortion
from layoutopt.energy.grid_maps import GridDomains
from layoutopt.energy.hencky import patch_hencky
from layoutopt.energy.hold import CornerHold
from layoutopt.energy.patch_cache import PatchSystemCache
from layoutopt.errors import EmbeddingError
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.positions import overlay_positions
from layoutopt.surface.creases import creases_of
from layoutopt.surface.directions import Rosy4Field, edge_directions, rosy4_field
from layoutopt.surface.mesh import TriMesh


@dataclass
class ObjectiveWeights:
    """Weights of ``E = w_dist E_dist + w_align E_align + w_corner E_corner``.

    ``w_dist``, ``w_iso``, ``w_area``, ``w_align`` and ``min_side`` are the paper's (Section 7).
    ``w_corner`` and ``corner_tolerance`` set this implementation's corner regularizer
    (:mod:`layoutopt.energy.corners`): patch corner angles deviating from an even split by more
    than the tolerance (relative) are penalized, which keeps corners away from 0 and 180
    degrees, where quad extraction cannot place a convex corner quad, and leaves corners inside
    the band alone. A tolerance of 0 (a pull towards the even split everywhere) holds
    corners away from where the surface wants them, a large one leaves obtuse corners; the
    measurements behind the defaults are in ``docs/measurements.md``. ``w_corner = 0`` is the
    paper's energy.
    """

    w_dist: float = 1.0
    w_iso: float = 0.5
    w_area: float = 0.5
    w_align: float = 0.1
    w_corner: float = 30.0
    corner_tolerance: float = 0.1
    min_side: float = 0.02
    kind: str = "distortion"  # or "hencky" (Section 7.2 ablation)


@dataclass
class Evaluation:
    """One evaluation of an embedding."""

    valid: bool
    reason: str = ""
    energy: float = float("inf")
    terms: dict = field(default_factory=dict)
    grad: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=lambda: {"embed": 0.0, "eval": 0.0, "backprop": 0.0})
    overlay: object = None


class Objective:
    """Evaluates the weighted energy of embeddings of one mesh.

    Parameters
    ----------
    mesh : TriMesh
    weights : ObjectiveWeights
    field : Rosy4Field, optional
        Direction field for the alignment term; computed from curvature when ``w_align > 0``.
    domains : GridDomains, optional
        Fixed rectangles for the distortion term (the quantized stage of quad extraction); the
        free rectangles of Section 5.1 when omitted.
    hold : CornerHold, optional
        Corners held near anchor points (:mod:`layoutopt.energy.hold`: surface B of a pair held
        to the warped images of A's corners); no such term when omitted.

    Attributes
    ----------
    systems : PatchSystemCache
        The patch combinatorics of the last overlay evaluated, reused when the next overlay has
        the same (:class:`~layoutopt.energy.patch_cache.PatchSystemCache`).

    Examples
    --------
    >>> ev = Objective(emb.mesh).evaluate(emb)
    >>> ev.valid, ev.energy, ev.terms, ev.grad.shape  # grad: (num_nodes, 2) in face frames
    """

    def __init__(
        self,
        mesh: TriMesh,
        weights: ObjectiveWeights | None = None,
        field=None,
        domains: GridDomains | None = None,
        hold: CornerHold | None = None,
    ):
        self.mesh = mesh
        self.weights = weights or ObjectiveWeights()
        self._field = field
        self.domains = domains
        self.hold = hold
        self.systems = PatchSystemCache()

    @property
    def field(self):
        """The alignment term's 4-RoSy field (Section 5.2); on a mesh with crease constraints
        it runs along the creases (:func:`~layoutopt.surface.directions.edge_directions`), so
        arcs leaving a crease are pulled square to it."""
        if self._field is None:
            self._field = mesh_field(self.mesh)
        return self._field

    def evaluate(self, emb: Embedding, grad: bool = True) -> Evaluation:
        """Build the overlay, check validity, evaluate the energy and (optionally) its gradient."""
        w = self.weights
        # The field's one solve (at the first evaluation) comes before the overlay is built, so
        # that its factorization's working memory does not add to the overlay's (issue 25).
        field = self.field.z if w.w_align > 0 else None
        t0 = time.perf_counter()
        overlay = build_overlay(emb)
        t1 = time.perf_counter()
        seconds = {"embed": t1 - t0, "eval": 0.0, "backprop": 0.0}
        if not overlay.is_valid:
            return Evaluation(False, overlay.reason, seconds=seconds, overlay=overlay)
        d = torch.zeros((emb.layout.num_nodes, 2), dtype=torch.float64, requires_grad=grad)
        try:
            X = overlay_positions(emb, overlay, d)
            terms = {}
            total = torch.zeros((), dtype=torch.float64)
            stats: dict = {}
            n_patches = emb.layout.num_patches
            if w.w_dist > 0:
                system = self.systems.get(
                    overlay.F,
                    overlay.patch_of_face,
                    overlay.corner_mask,
                    len(X),
                    n_patches,
                    overlay.tjunction_patch,
                )
                if w.kind == "hencky":
                    e_dist, stats = patch_hencky(system, X)
                else:
                    fixed = knots = None
                    if self.domains is not None:
                        fixed = self.domains.dims(emb.layout, system, overlay)
                        knots = self.domains.knots(emb.layout, system, overlay)
                    e_dist, stats = patch_distortion(
                        system, X, w.w_iso, w.w_area, w.min_side, fixed, knots
                    )
                terms["dist"] = e_dist.item()
                total = total + w.w_dist * e_dist
            if w.w_align > 0:
                e_align = alignment_energy(
                    X,
                    overlay.arc_edges,
                    overlay.arc_edge_face,
                    self.mesh.face_frames,
                    field,
                )
                terms["align"] = e_align.item()
                total = total + w.w_align * e_align
            if w.w_corner > 0:
                e_corner, corner_stats = corner_energy(
                    X,
                    overlay.F,
                    overlay.patch_of_face,
                    overlay.corner_mask,
                    n_patches,
                    w.corner_tolerance,
                    overlay.tjunction_patch,
                )
                stats = {**stats, **corner_stats}
                terms["corner"] = e_corner.item()
                total = total + w.w_corner * e_corner
            hold_grad = None
            if self.hold is not None and self.hold.weight > 0:
                # closed form on the nodes (not the overlay): added after the backward pass
                e_hold, hold_grad = self.hold.energy(emb)
                terms["hold"] = e_hold
        except EmbeddingError as exc:
            return Evaluation(False, str(exc), seconds=seconds, overlay=overlay)
        t2 = time.perf_counter()
        seconds["eval"] = t2 - t1
        g = None
        if grad:
            total.backward()
            g = d.grad.numpy().copy()
            if hold_grad is not None:
                g += hold_grad
            seconds["backprop"] = time.perf_counter() - t2
        energy = total.item() + terms.get("hold", 0.0)
        if not np.isfinite(energy):
            return Evaluation(False, "energy is not finite", seconds=seconds, overlay=overlay)
        return Evaluation(True, "", energy, terms, g, stats, seconds, overlay)


#: The field of each live mesh, with the crease graph it was solved with (:func:`mesh_field`).
_FIELDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def mesh_field(mesh: TriMesh) -> Rosy4Field:
    """The alignment term's 4-RoSy field of ``mesh`` (:attr:`Objective.field`), solved once per
    mesh and crease graph (:func:`~layoutopt.surface.creases.attach_creases`).

    Every objective of a run on one mesh (the start's check, its probe, the optimizer, a
    resumed one) shares it: the solve is a sparse LU factorization whose working memory, about
    0.4 GB at 300,000 faces, would otherwise come back with each, and ``optimize`` solves it
    first, while the process holds the least (issue 25).

    Returns
    -------
    Rosy4Field
        ``z`` and ``magnitude`` of shape (num_faces,); along the creases when the mesh has
        them (:func:`~layoutopt.surface.directions.edge_directions`).
    """
    cg = creases_of(mesh)
    cached = _FIELDS.get(mesh)
    # only arrays and a weak reference are kept: an entry that referred to its mesh would keep
    # it alive for ever
    if cached is not None and (cg is None if cached[0] is None else cached[0]() is cg is not None):
        return Rosy4Field(mesh, *cached[1:])
    along = None if cg is None else edge_directions(mesh, np.flatnonzero(cg.is_crease))
    field = rosy4_field(mesh, constraints=along)
    _FIELDS[mesh] = (None if cg is None else weakref.ref(cg), field.z, field.magnitude)
    return field


def embedding_distortion(
    mesh: TriMesh, layout, embedding: Embedding, grad: bool = True
) -> tuple[float, np.ndarray | None]:
    """Distortion energy of an embedding and its gradient w.r.t. the nodes' tangent displacements.

    Parameters
    ----------
    mesh : TriMesh
        Must be ``embedding.mesh``.
    layout : Layout
        Must be ``embedding.layout``.
    embedding : Embedding
    grad : bool
        Also return the gradient.

    Returns
    -------
    value : float
    grad : (num_nodes, 2) array or None
        In each node's face frame (``mesh.face_frames[face, :2]``).

    Raises
    ------
    EmbeddingError
        The embedding is invalid (the reason is in the message), or the arguments do not belong
        together.

    Examples
    --------
    >>> value, grad = embedding_distortion(emb.mesh, emb.layout, emb)
    """
    if mesh is not embedding.mesh:
        raise EmbeddingError("the mesh is not the embedding's mesh")
    if layout is not embedding.layout:
        raise EmbeddingError("the layout is not the embedding's layout")
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(embedding, grad=grad)
    if not ev.valid:
        raise EmbeddingError(f"invalid embedding: {ev.reason}")
    return ev.energy, ev.grad
