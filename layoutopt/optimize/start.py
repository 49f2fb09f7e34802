"""The optimizer's start, begun on a smoothed copy of the surface when its map folds (issue 23).

On a very noisy surface a valid initial embedding can have a harmonic map that folds: the
cotangent weights of obtuse noise triangles are negative, and in a patch that the map shrinks
hard (a protrusion hanging from one patch) the oscillations they cause flip faces. Its energy is
then huge or not finite and the optimizer's steps are rejected. A smoothed copy of the surface
(:func:`~layoutopt.surface.smooth.taubin_smoothed`, same faces) does not fold, and since the
faces are the same an embedding means the same thing on both meshes (nodes as face and
barycentric coordinates, sleeves as face walks; only the geodesics inside the sleeves are
shortened again on the other geometry). So :func:`optimizer_start`, when the start folds:

1. projects the layout onto the smoothed copy (repaired there when it crosses,
   :func:`~layoutopt.start.initial.initial_embedding`) or, without a layout, carries the start
   there (its arcs re-routed there when they cross, :func:`~layoutopt.start.initial.repaired`;
   a repaired start carried as it is crosses: its arcs run close together);
2. optimizes it there for :data:`SMOOTHED_ITERATIONS` iterations (where the map does not fold
   and the steps are accepted);
3. carries the result back, directly or, when its arcs cross on the input mesh, through the
   blends :data:`BLENDS` of the two geometries (:data:`BLEND_ITERATIONS` iterations on each);
4. keeps it when it is valid on the input mesh with a finite energy below the given start's
   and below the lowest the probe reached from it (so it is used only where it helps).

Whether a start folds is not a static property: clean and mildly noisy starts have a few
flipped faces too (on the bunny: 3 on the clean surface, 10 to 176 at 1x) and optimize fine,
while the energy and the flipped counts of the failing starts overlap theirs. So a start with
flipped faces gets a probe: :data:`PROBE_ITERATIONS` iterations of the optimizer with the run's
configuration. The start *fails* when the probe does not lower its energy, or its last
:data:`PROBE_TAIL` iterations lower it by less than :data:`PROBE_STALL` while its map still
folds (measured on the bunny: the working starts' tails drop 19% to 53%, the failing ones' 0%
to 2.4%). Only then is the smoothed start made. A start without flipped faces and a finite
energy is returned as it is without a probe; one with flipped faces that passes the probe is
returned with the probe's optimizer (:attr:`OptimizerStart.optimizer`), whose iterations are
the run's first ones: the run is then the one it was without this module, to the bit (the
optimizer is deterministic).

In a coarse-to-fine run the optimizer starts on the coarsest level, so that is where the start is
checked (:func:`~layoutopt.optimize.multires.coarse_to_fine`): a probe there costs coarse
iterations, and a fold of the input mesh's start is of no concern to levels that never run on it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.energy.objective import Evaluation, Objective
from layoutopt.errors import EmbeddingError, LayoutoptError
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.cage import Cage
from layoutopt.start.initial import initial_embedding, repaired, thin_spacing
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.smooth import taubin_smoothed

#: Taubin rounds of the smoothed copy (measured on the bunny at 1.5x and 2x the mean edge length
#: of noise, ``docs/evaluation.md``, "Robustness to noise").
SMOOTHING_ROUNDS = 10

#: Iterations on the smoothed copy.
SMOOTHED_ITERATIONS = 30

#: Iterations of the probe of a start with flipped faces.
PROBE_ITERATIONS = 20

#: Iterations at the end of the probe whose relative drop of the energy must reach
#: :data:`PROBE_STALL` for the start to pass.
PROBE_TAIL = 10
PROBE_STALL = 0.05

#: Blend factors ``t`` (geometry ``(1 - t) smoothed + t input``) through which the embedding goes
#: back when its arcs cross on the input mesh directly.
BLENDS = (0.5, 0.75, 0.9)

#: Iterations on each blend.
BLEND_ITERATIONS = 5

#: What :func:`optimizer_start` calls as it goes: ``phase(name, line)``, the phase it enters
#: (``"start check"``, ``"probe"``, ``"smoothed start"``; for ``status.json``) and one line for
#: the user (issue 25: the start of a 300,000-face run takes minutes).
Phase = Callable[[str, str], None]


def _quiet(name: str, line: str) -> None:
    """The :data:`Phase` of a caller that does not follow the start."""


@dataclass
class OptimizerStart:
    """Outcome of :func:`optimizer_start`.

    Attributes
    ----------
    embedding : Embedding
        What the optimizer should start from, on the input mesh.
    folded : bool
        The given start fails (:func:`fails`).
    smoothed : bool
        :attr:`embedding` comes from the smoothed copy.
    energy_given : float
        The given start's energy (``inf`` when not finite).
    energy : float
        :attr:`embedding`'s energy.
    note : str
        One line for the user when the start folded (empty otherwise).
    evaluation : Evaluation or None
        :attr:`embedding`'s evaluation (without gradient; ``None`` for an invalid start).
    optimizer : Optimizer or None
        When the start passed its probe: the probe's optimizer, :data:`PROBE_ITERATIONS`
        iterations into the run from :attr:`embedding` with the given configuration; the caller
        continues it instead of starting a new one (``None``: no probe ran, or it failed).
    objective : Objective or None
        The input mesh's objective that judged the start (its alignment field solved once), for
        the run's optimizer (:meth:`begin`).
    """

    embedding: Embedding
    folded: bool = False
    smoothed: bool = False
    energy_given: float = float("inf")
    energy: float = float("inf")
    note: str = ""
    evaluation: Evaluation | None = None
    optimizer: Optimizer | None = None
    objective: Objective | None = None

    def begin(self, config: OptimizerConfig, level: int = 0) -> Optimizer:
        """The run's optimizer: the probe's when it passed, else a new one from
        :attr:`embedding` on :attr:`objective` (a new objective's field is a second solve of
        the same system: 10 s and 0.4 GB more at 300,000 faces)."""
        if self.optimizer is not None:
            return self.optimizer
        return Optimizer(self.embedding, config, objective=self.objective, level=level)


def fails(
    embedding: Embedding,
    evaluation: Evaluation,
    config: OptimizerConfig,
    objective: Objective | None = None,
    phase: Phase = _quiet,
) -> tuple[str, float, Optimizer | None]:
    """Why the optimizer cannot work from an evaluated valid start (empty: it can), the
    energy it reaches in the probe (``inf`` without one) and the probe's optimizer (``None``
    without one).

    Its energy is not finite; or it has flipped faces and the probe (module docstring) does not
    lower its energy or stalls. The probe runs with ``config`` as given (the optimizer's steps
    do not read ``config.levels``) and ``objective`` (``config.weights``' when omitted; the one
    ``evaluation`` came from, so that the field is not solved again), so a probe that passes is
    the run's first iterations. ``phase`` hears of the probe and its outcome.
    """
    if not evaluation.valid:
        why = "its energy is not finite" if evaluation.reason == "energy is not finite" else ""
        return why, np.inf, None
    flipped = int(evaluation.stats.get("flipped_faces", 0))
    if not flipped:
        return "", np.inf, None
    length = min(PROBE_ITERATIONS, config.iterations)
    phase("probe", f"start: probing {length} iterations (the map folds: {flipped} flipped faces)")
    began = time.perf_counter()
    probe = Optimizer(embedding, config, objective)
    # run() stops where the run would (its cap, its convergence test), so a probe that passes
    # is exactly the run's first iterations.
    probe.run(iterations=length)
    seconds = time.perf_counter() - began
    energies = [rec["energy"] for rec in probe.history]
    if not energies:  # a run of no iterations: nothing to judge
        return "", np.inf, probe
    n, e0, end = len(energies), evaluation.energy, min(energies)
    tail = energies[max(n - PROBE_TAIL - 1, 0)]
    # A run that stopped before the probe's length is judged on its descent alone, and so is
    # one whose map no longer folds: a run that converges fast (B of a pair, its corners held
    # near their anchors) stalls because it is near its optimum, not because it is stuck.
    unfolded = probe.history[-1]["flipped_faces"] == 0
    stalled = n >= PROBE_ITERATIONS and energies[-1] > (1 - PROBE_STALL) * tail
    drop = f"energy {e0:.4g}, {energies[-1]:.4g} after {n} iterations"
    if energies[-1] < e0 and (unfolded or not stalled):
        phase("probe", f"start: probe passed ({drop}; {seconds:.1f} s)")
        return "", end, probe
    phase("probe", f"start: probe failed ({drop}; {seconds:.1f} s)")
    return f"{flipped} flipped faces; {drop}", end, None


def optimizer_start(
    embedding: Embedding,
    config: OptimizerConfig | None = None,
    layout: Cage | Embedding | str | Path | None = None,
    objective: Objective | None = None,
    phase: Phase = _quiet,
) -> OptimizerStart:
    """``embedding``, or when its map folds, a start made on a smoothed copy (module docstring).

    Parameters
    ----------
    embedding : Embedding
        A valid initial embedding (the projection or its repair).
    config : OptimizerConfig, optional
        The run's configuration (weights, sample spacing); the defaults when omitted.
    layout : Cage, Embedding, str or Path, optional
        What ``embedding`` was made from (as :func:`~layoutopt.start.initial.initial_embedding`
        takes it). A cage or a file is projected onto the smoothed copy (and repaired there if
        that crosses); an embedding (the projection ``embedding`` was repaired from) is carried
        there when ``embedding`` itself crosses there. Without one, or when neither works,
        ``embedding``'s arcs are re-routed on the smoothed copy.
    objective : Objective, optional
        The run's objective on ``embedding``'s mesh (one with a corner hold, say); built from
        ``config.weights`` when omitted. The smoothed copy gets the plain weights' objective.
    phase : callable, optional
        Told each phase as it begins or ends (:data:`Phase`): the check, the probe (when the
        start has flipped faces), the start on the smoothed copy (when it fails).

    Returns
    -------
    OptimizerStart
        Unchanged (``smoothed`` false) when the start does not fold, when the smoothed start
        fails (its arcs cross on the input mesh, or its energy is not lower; :attr:`note` says
        so) or when ``embedding`` is invalid (the optimizer's own check reports it).
    """
    cfg = config or OptimizerConfig()
    phase("start check", "")
    began = time.perf_counter()
    objective = objective or Objective(embedding.mesh, cfg.weights)
    ev = objective.evaluate(embedding, grad=False)
    seconds = time.perf_counter() - began
    if ev.valid:
        flipped = int(ev.stats.get("flipped_faces", 0))
        state = f"energy {ev.energy:.4g}, {flipped or 'no'} flipped faces"
    else:
        state = ev.reason
    phase("start check", f"start: checked ({state}; {seconds:.1f} s)")
    given = OptimizerStart(embedding, energy_given=ev.energy if ev.valid else np.inf)
    given.energy = given.energy_given
    given.evaluation = ev if ev.valid else None
    given.objective = objective
    what, probed, given.optimizer = fails(embedding, ev, cfg, objective, phase)
    if not what:
        return given
    given.folded = True
    phase("smoothed start", f"start: making a start on a smoothed copy ({what})")
    try:
        moved = _smoothed(embedding, cfg, layout)
    except EmbeddingError as exc:
        given.note = f"the start fails ({what}); the start on a smoothed copy failed: {exc}"
        return given
    back = objective.evaluate(moved, grad=False)
    if not back.valid or back.energy >= min(given.energy_given, probed):
        got = back.reason if not back.valid else f"energy {back.energy:.4g}"
        given.note = f"the start fails ({what}); the start on a smoothed copy is no better ({got})"
        return given
    return OptimizerStart(
        moved,
        True,
        True,
        given.energy_given,
        back.energy,
        f"the start fails ({what}); started on a smoothed copy of the surface "
        f"({SMOOTHING_ROUNDS} Taubin rounds, {SMOOTHED_ITERATIONS} iterations): energy "
        f"{back.energy:.4g}",
        back,
        objective=objective,
    )


def _smoothed(embedding: Embedding, cfg: OptimizerConfig, layout) -> Embedding:
    """Steps 1-3 of the module docstring; :class:`EmbeddingError` when a carry crosses."""
    mesh = embedding.mesh
    smooth = taubin_smoothed(mesh, SMOOTHING_ROUNDS)
    start = None
    if layout is not None and not isinstance(layout, Embedding):
        try:  # the layout projected (or, if that crosses, repaired) on the smoothed copy
            made = initial_embedding(smooth, layout, cfg.sample_spacing, cfg.segments_per_arc)
            start = made.valid_embedding()
        except LayoutoptError:
            start = None
    for candidate in (embedding, layout if isinstance(layout, Embedding) else None):
        if start is None and candidate is not None:
            carried = _carried(candidate, smooth)
            if build_overlay(carried).is_valid:
                start = carried
    if start is None:
        carried = _carried(embedding, smooth)
        start = repaired(carried, thin_spacing(carried, cfg.sample_spacing, cfg.segments_per_arc))
    single = dataclasses.replace(cfg, levels=(), iterations=SMOOTHED_ITERATIONS)
    current = _optimized(start, single)
    back = _carried(current, mesh)
    overlay = build_overlay(back)
    if overlay.is_valid:
        return back
    blend = dataclasses.replace(single, iterations=BLEND_ITERATIONS)
    for t in BLENDS:
        between = TriMesh(
            (1 - t) * smooth.V + t * mesh.V,
            mesh.F,
            name=f"{mesh.name} blended {t:g}",
            transform=mesh.transform,
            split=mesh.split,
        )
        carried = _carried(current, between)
        step = build_overlay(carried)
        if not step.is_valid:
            raise EmbeddingError(f"at blend {t:g} of the smoothed copy: {step.reason}")
        current = _optimized(carried, blend)
    back = _carried(current, mesh)
    overlay = build_overlay(back)
    if not overlay.is_valid:
        raise EmbeddingError(f"back on the input mesh: {overlay.reason}")
    return back


def _carried(embedding: Embedding, mesh: TriMesh) -> Embedding:
    """``embedding`` on ``mesh``, which has its faces: the same nodes and sleeves."""
    return Embedding(mesh, embedding.layout, embedding.nodes, sleeves=embedding.sleeves)


def _optimized(embedding: Embedding, cfg: OptimizerConfig) -> Embedding:
    opt = Optimizer(embedding, cfg)
    opt.run()
    return opt.result.embedding
