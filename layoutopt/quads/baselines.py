"""What optimized quad layouts are compared with (paper, Section 7.5, Figure 14).

* :func:`laplacian_smoothed`: the layout's corners relocated by tangential Laplacian smoothing
  over the corner graph, the post-processing Lyon et al. 2021 apply to their layouts, which the
  paper's optimization replaces;
* :func:`same_sizes`: the chord integers of one embedding carried over to another embedding of
  the same layout, so that every variant is meshed at the same resolution;
* :func:`quadriflow_at_count`: the quad mesher a user would otherwise run (QuadriFlow), at the
  quad count of another mesh.

The unoptimized baseline is the initial embedding itself, extracted as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.resample import resample
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.layout.layout import Layout
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.sizes import ChordSizes, side_arc_counts, sizes_from_side_counts
from layoutopt.surface.mesh import TriMesh

#: Smoothing rounds of :func:`laplacian_smoothed`.
LAPLACIAN_ROUNDS = 10
#: Fraction of the way to the neighbours' average a corner moves per round (damped Jacobi).
LAPLACIAN_STEP = 0.5
#: Halvings of a round's step that :func:`laplacian_smoothed` tries before it stops early.
MAX_HALVINGS = 6
#: Smoothing has converged when no corner moves more than this in a round (unit-area surface:
#: round-off); the remaining rounds would change nothing, so a large ``rounds`` ends there
#: instead of running for minutes.
CONVERGED_MOVE = 1e-12

#: Relative quad-count error :func:`quadriflow_at_count` accepts.
COUNT_TOLERANCE = 0.05


@dataclass
class Smoothing:
    """The result of :func:`laplacian_smoothed`.

    Attributes
    ----------
    embedding : Embedding
        The smoothed embedding (arcs without samples, one geodesic per arc, unless
        ``kept_samples``).
    rounds : int
        Rounds carried out (fewer than asked when a round found no valid step).
    step : list of float
        Step fraction used in each round (``LAPLACIAN_STEP`` halved on invalid embeddings).
    moved : list of float
        Largest corner move of each round (the mesh's units).
    stopped : str or None
        Why smoothing stopped early, else ``None``.
    kept_samples : bool
        The arcs keep their samples: as single geodesics they would cross
        (:func:`single_geodesic_arcs`).
    """

    embedding: Embedding
    rounds: int
    step: list[float] = field(default_factory=list)
    moved: list[float] = field(default_factory=list)
    stopped: str | None = None
    kept_samples: bool = False

    def report(self) -> dict:
        """JSON-ready counts of the run."""
        return {
            "rounds": self.rounds,
            "step": self.step,
            "max_corner_move": self.moved,
            "stopped": self.stopped,
            "kept_samples": self.kept_samples,
        }


def unsampled(emb: Embedding) -> Embedding:
    """The embedding with every arc as one geodesic in its homotopy class.

    Each arc's samples are dropped and its segments' sleeves joined into one, which the geodesic
    engine shortens: the arc becomes the geodesic between its corners that the sleeve allows.

    Raises
    ------
    LayoutError
        Two arcs join the same two corners (the layout needs a sample on one of them).
    """
    if emb.layout.num_samples == 0:
        return emb
    try:
        return resample(emb, spacing=np.inf, min_segments=1)
    except LayoutError as exc:
        raise LayoutError(
            f"cannot drop the arc samples: two arcs join the same corners ({exc})"
        ) from None


def single_geodesic_arcs(emb: Embedding) -> tuple[Embedding, bool]:
    """The valid embedding to smooth: :func:`unsampled` when its arcs do not cross (and no two
    join the same corners), else ``emb`` with its samples (then ``True``).

    Shortening an arc in its sleeve ignores the other arcs: when a start's arcs were re-routed
    around each other (the repair of an invalid projection, paper Appendix C), their single
    geodesics can cross, and the samples that keep them apart have to stay (they stay in place;
    only the corners move, :func:`laplacian_step`).
    """
    if emb.layout.num_samples == 0:
        return emb, False
    try:
        cur = unsampled(emb)
    except LayoutError:
        return emb, True
    return (cur, False) if build_overlay(cur).is_valid else (emb, True)


def corner_neighbours(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """The corner graph: for every arc both directions ``corner -> corner at its other end``.

    Returns
    -------
    source, target : (2 A,) int64
        Node ids; a corner appears once per arc at it (its valence).
    """
    ends = np.array([[a[0], a[-1]] for a in layout.arcs], dtype=np.int64)
    return np.concatenate([ends[:, 0], ends[:, 1]]), np.concatenate([ends[:, 1], ends[:, 0]])


def laplacian_step(emb: Embedding, step: float) -> np.ndarray:
    """(N, 2) tangent moves of one smoothing round: each corner ``step`` of the way to the mean
    of its arc-neighbour corners (3D), projected onto its face's plane; samples stay."""
    lay, mesh = emb.layout, emb.mesh
    src, dst = corner_neighbours(lay)
    X = emb.node_positions()
    mean = np.zeros_like(X)
    np.add.at(mean, src, X[dst])
    count = np.bincount(src, minlength=lay.num_nodes)
    c = np.flatnonzero(count)
    d3 = step * (mean[c] / count[c, None] - X[c])
    frames = mesh.face_frames[emb.nodes.face[c]]  # (k, 3, 3): rows x, y, n
    deltas = np.zeros((lay.num_nodes, 2))
    deltas[c] = np.einsum("kij,kj->ki", frames[:, :2], d3)
    return deltas


def laplacian_smoothed(
    emb: Embedding,
    rounds: int = LAPLACIAN_ROUNDS,
    step: float = LAPLACIAN_STEP,
    max_halvings: int = MAX_HALVINGS,
) -> Smoothing:
    """Tangential Laplacian smoothing of a layout's corners (the baseline of Section 7.5).

    Each round moves every corner ``step`` of the way towards the average of the corners at the
    other ends of its arcs (:func:`laplacian_step`), along a straightest geodesic in the
    direction of that target projected onto the surface (:meth:`Embedding.moved`), all corners at
    once. The arcs are single geodesics (:func:`unsampled`); the engine updates them within their
    homotopy class. A round whose embedding is invalid (crossing arcs, a changed cyclic order) is
    retried with half the step, up to ``max_halvings`` times; then smoothing stops with the
    last valid embedding. It stops early, too, once it has converged (no corner moved more
    than :data:`CONVERGED_MOVE` in a round).

    Parameters
    ----------
    emb : Embedding
        A valid embedding; arc samples are dropped first.
    rounds : int
        Smoothing rounds, ``>= 0``.
    step : float
        Fraction of the way to the neighbours' average per round, in ``(0, 1]``.
    max_halvings : int
        Step halvings per round before giving up.

    Returns
    -------
    Smoothing

    Raises
    ------
    EmbeddingError
        ``emb`` is invalid, or an option is out of range.

    Examples
    --------
    >>> sm = laplacian_smoothed(initial, rounds=10)
    >>> sm.embedding.save("laplacian.json"); sm.report()
    """
    if not (isinstance(rounds, (int, np.integer)) and rounds >= 0):
        raise EmbeddingError(f"smoothing rounds must be a non-negative integer, got {rounds}")
    if not 0 < step <= 1:
        raise EmbeddingError(f"smoothing step must be in (0, 1], got {step}")
    ov = build_overlay(emb)
    if not ov.is_valid:
        raise EmbeddingError(f"invalid embedding: {ov.reason}")
    cur, kept = single_geodesic_arcs(emb)
    out = Smoothing(cur, 0, kept_samples=kept)
    for _ in range(int(rounds)):
        s = float(step)
        for _ in range(max_halvings + 1):
            deltas = laplacian_step(cur, s)
            try:
                nxt = cur.moved(deltas)
                ov = build_overlay(nxt)
                ok, reason = ov.is_valid, ov.reason
            except EmbeddingError as exc:
                ok, reason = False, str(exc)
            if ok:
                break
            s /= 2
        else:
            out.stopped = f"round {out.rounds + 1}: no valid step down to {2 * s:.3g} ({reason})"
            break
        cur = nxt
        out.embedding, out.rounds = cur, out.rounds + 1
        out.step.append(s)
        out.moved.append(float(np.linalg.norm(deltas, axis=1).max()))
        if out.moved[-1] <= CONVERGED_MOVE:
            out.stopped = f"converged (no corner moved more than {CONVERGED_MOVE:g})"
            break
    return out


def same_sizes(sizes: ChordSizes, layout: Layout) -> ChordSizes:
    """The chord integers ``sizes`` (made for one embedding) for another embedding of the same
    layout: the same patches with the same ``n x m`` grids, and with T-junctions the same
    integers on the arcs of every side.

    Embeddings of one layout may number their nodes and arcs differently (resampling adds and
    removes samples), but keep its patches and each patch's first side
    (:func:`~layoutopt.embedding.resample.resample`); the integers are carried over patch by
    patch, arc by arc along each side (:func:`~layoutopt.quads.sizes.sizes_from_side_counts`).

    Parameters
    ----------
    sizes : ChordSizes
        Chord integers of the first embedding's layout.
    layout : Layout
        The other embedding's layout.

    Returns
    -------
    ChordSizes
        ``patch_size`` equal to ``sizes.patch_size``.

    Raises
    ------
    LayoutError
        The patch or chord counts differ, or the grids disagree along a chord of ``layout``
        (not the same layout).

    Examples
    --------
    >>> s1 = sizes_for_quad_count(optimized.layout, embedded_arc_lengths(optimized), 3500)
    >>> s0 = same_sizes(s1, initial.layout)
    """
    return sizes_from_side_counts(layout, side_arc_counts(sizes), sizes.edge_length, sizes.source)


def quadriflow_at_count(
    mesh: TriMesh,
    quads: int,
    tolerance: float = COUNT_TOLERANCE,
    max_runs: int = 12,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """A QuadriFlow quad mesh of ``mesh`` with ``quads`` quads within ``tolerance``.

    QuadriFlow's count drifts from its request (by about 20%, and by seed), so the request is
    corrected by the median ratio of the counts seen so far, with a new seed each run, until a
    run lands within ``tolerance``. Each run is one of
    :func:`~layoutopt.layout.init.quadriflow.quadriflow_cage` (closed, manifold, oriented like the
    surface, the surface's genus, no valence-2 vertex); a failed run is skipped.

    Parameters
    ----------
    mesh : TriMesh
    quads : int
        Target quad count.
    tolerance : float
        Accepted relative count error.
    max_runs : int
        QuadriFlow runs at most.
    seed : int
        Seed of the first run; run ``i`` uses ``seed + i``.

    Returns
    -------
    V : (n, 3) float64
        Vertices (near the surface, in ``mesh``'s coordinates).
    Q : (m, 4) int64
        Quads, oriented like the surface.
    info : dict
        ``target``, ``quads``, ``relative_error``, ``within_tolerance``, ``runs`` (one entry per
        run: ``seed``, ``request``, ``quads`` or ``error``).

    Raises
    ------
    LayoutError
        No run produced a usable quad mesh.

    Examples
    --------
    >>> Vq, Q, info = quadriflow_at_count(mesh, 3500)
    >>> info["relative_error"] <= 0.05
    """
    request, best, runs, gains = int(quads), None, [], []
    for run in range(max_runs):
        s = int(seed) + run
        try:
            Vc, polys = quadriflow_cage(mesh.V, mesh.F, request, seed=s, max_runs=1)
        except LayoutError as exc:
            runs.append({"seed": s, "request": request, "error": str(exc)})
            continue
        n = len(polys)
        runs.append({"seed": s, "request": request, "quads": n})
        err = abs(n - quads) / quads
        if best is None or err < best[0]:
            best = (err, Vc, np.asarray(polys, dtype=np.int64))
        if err <= tolerance:
            break
        gains.append(n / request)
        request = max(6, round(quads / float(np.median(gains))))
    if best is None:
        raise LayoutError(f"no QuadriFlow run gave a quad mesh ({runs[-1]['error']})")
    err, V, Q = best
    QuadMesh(V, Q, name="QuadriFlow mesh")
    info = {
        "target": int(quads),
        "quads": len(Q),
        "relative_error": float(err),
        "within_tolerance": bool(err <= tolerance),
        "runs": runs,
    }
    return V, Q, info
