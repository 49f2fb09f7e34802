"""Embedding optimization on the surface (paper Section 6).

Surface VectorAdam per variable: the first moment lives in the tangent plane of the node's face
and is parallel-transported with the node when it crosses faces; the second moment is a scalar
(the squared length of the gradient), which makes the update rotation-equivariant (VectorAdam,
Ling et al. 2022). The step size warms up geometrically after every (re)start. Arcs are resampled
first at iteration 5, then after intervals of 20, 35, 50, ... (the interval grows by 15 after
each resampling, paper Section 7: iterations 5, 25, 60, 110, ...), which resets the optimizer
state. Between resamplings, samples that come too close to a neighbour or double back are
collapsed. An update that makes the embedding invalid, or raises the energy by more than
``max_energy_increase``, is undone and retried with half the step (backtracking, which the paper
leaves to future work), so no accepted iterate is ever invalid; when the failure names the nodes
behind it (two arcs that cross, the patch of one face that makes most of an energy jump) those
are held in place for the retry instead. Momentum lets accepted steps
climb (by up to that bound each), and near convergence they can drift upwards for dozens of
iterations (measured: spot with an automatic layout, 1.373 -> 1.425 over its last 30), so the
optimizer keeps two iterates: :attr:`~Optimizer.result`, the lowest-energy accepted one (what a
run returns and the command line writes), and :attr:`~Optimizer.last`, the one the next step
starts from.

Three choices of this implementation make the defaults converge on coarse and fine layouts alike
(the paper's per-node steps with a fixed spacing of 0.03 stall on a cube layout, whose arcs get a
dozen samples each; :mod:`layoutopt.optimize.arc_basis` says why):

* the spacing of the samples scales with the layout
  (:func:`~layoutopt.embedding.resample.layout_spacing`, three segments on the median arc; the
  paper's "target edge length dependent on the input surface");
* the variables are the corners' displacements and the samples' offsets from the blend of their
  arc's corner displacements (:mod:`layoutopt.optimize.arc_basis`), so a moving corner takes its
  arcs along instead of kinking them;
* a sample's own offset moves at most ``sample_step_ratio`` times its segments' length per
  iteration, the ratio of step to spacing of the reference implementation (1.5e-3 at 0.2), so that
  its Adam jitter stays small against the spacing instead of making the arc wavy.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.resample import collapse_samples, layout_spacing, resample
from layoutopt.embedding.trace import trace_many
from layoutopt.energy.objective import Evaluation, Objective, ObjectiveWeights
from layoutopt.errors import CheckpointError, EmbeddingError, LayoutoptError
from layoutopt.files import atomic_write_text, json_text
from layoutopt.optimize.arc_basis import ArcBasis
from layoutopt.optimize.checkpoint import (
    CHECKPOINT,
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    RESUMABLE,
    first_difference,
    json_data,
    read_checkpoint,
    restart_hint,
    shrunk_cap,
)


@dataclass
class OptimizerConfig:
    """Parameters of :class:`Optimizer`: the one place where the method's defaults are set (the
    command line and the pipeline pass only what the user gives).

    Defaults follow the paper (Section 7, "Evaluation Setup"): Adam with ``beta1 = beta2 = 0.9``,
    ``eps = 1e-8``, a step growing from ``step_start`` to ``step_max = 1.5e-3``, resampling first at
    iteration 5 with an interval growing by 15, ``w_align = 0.1``. The sample spacing depends on
    the layout, as the paper asks (``sample_spacing = None``: the median arc gets
    ``segments_per_arc`` segments, about 0.03 for the paper's layouts of 100 to 200 patches); the
    arc basis, the samples' step cap, collapse and backtracking thresholds are this
    implementation's (module docstring).

    Multi-resolution (Section 7.3, :func:`layoutopt.optimize.multires.coarse_to_fine`):
    ``levels`` are the face counts of coarser remeshes, coarse to fine, each optimized for
    ``iterations`` (stopping after ``coarse_patience`` iterations without improvement: a coarse
    level only needs to come near its optimum) before the embedding moves to the next and
    finally to the input mesh, which gets ``refine_iterations``; empty ``levels`` is a
    single-resolution run.

    Attributes
    ----------
    sample_spacing : float or None
        Target distance between the nodes of an arc at each resampling (unit-area surface);
        ``None`` recomputes it from the current arc lengths at each resampling.
    segments_per_arc : int
        Segments of the median arc when ``sample_spacing`` is ``None``.
    arc_basis : bool
        Optimize corner displacements and sample offsets (:class:`ArcBasis`) instead of every
        node's own displacement.
    sample_step_ratio : float
        Largest move of a sample's own variable per iteration, relative to the mean length of its
        two segments (0 for no cap).
    """

    iterations: int = 200
    step_max: float = 1.5e-3
    step_start: float = 5e-4
    step_growth: float = 1.15
    beta1: float = 0.9
    beta2: float = 0.9
    eps: float = 1e-8
    resample_first: int = 5
    resample_growth: int = 15
    sample_spacing: float | None = None
    segments_per_arc: int = 3
    arc_basis: bool = True
    sample_step_ratio: float = 0.0075
    collapse_length: float = 0.01
    spike_angle: float = 30.0
    max_energy_increase: float = 0.25
    max_backtracks: int = 8
    tolerance: float = 1e-7
    patience: int = 30
    checkpoint_every: int = 10
    weights: ObjectiveWeights = field(default_factory=ObjectiveWeights)
    levels: tuple[int, ...] = ()
    refine_iterations: int = 60
    coarse_patience: int = 10


@dataclass(frozen=True)
class Iterate:
    """One accepted iterate of a run: the embedding, its evaluation and its iteration (-1: the
    start, before the first step)."""

    embedding: Embedding
    evaluation: Evaluation
    iteration: int


@dataclass
class AdamState:
    """Per-node moments: ``m`` (N, 2) in each node's face frame, ``v`` (N,) scalar."""

    m: np.ndarray
    v: np.ndarray
    t: int = 0

    @classmethod
    def zeros(cls, n: int) -> AdamState:
        return cls(np.zeros((n, 2)), np.zeros(n), 0)

    def direction(self, grad: np.ndarray, cfg: OptimizerConfig) -> np.ndarray:
        """Advance the moments with ``grad`` (N, 2) and return the descent direction (N, 2)."""
        self.t += 1
        self.m = cfg.beta1 * self.m + (1 - cfg.beta1) * grad
        self.v = cfg.beta2 * self.v + (1 - cfg.beta2) * np.einsum("ij,ij->i", grad, grad)
        m_hat = self.m / (1 - cfg.beta1**self.t)
        v_hat = self.v / (1 - cfg.beta2**self.t)
        return -m_hat / (np.sqrt(v_hat)[:, None] + cfg.eps)


@dataclass
class Schedule:
    """Step size and resampling bookkeeping; part of a checkpoint."""

    iteration: int = 0
    step: float = 0.0
    next_resample: int = 0
    interval: int = 0
    best_energy: float = float("inf")
    stall: int = 0
    spacing: float = 0.0


class Optimizer:
    """Runs the optimization loop; holds the run's two iterates (:attr:`result`, :attr:`last`) and
    the history.

    Parameters
    ----------
    embedding : Embedding
        A *valid* initial embedding (checked; an invalid one raises :class:`EmbeddingError`).
    config : OptimizerConfig
    objective : Objective, optional
        Built from ``config.weights`` when omitted.
    level : int
        Resolution level, recorded in every history record (0, the coarsest, unless
        :func:`~layoutopt.optimize.multires.coarse_to_fine` says otherwise).
    """

    def __init__(
        self,
        embedding: Embedding,
        config: OptimizerConfig | None = None,
        objective: Objective | None = None,
        level: int = 0,
    ):
        self.config = config or OptimizerConfig()
        self.level = level
        self.objective = objective or Objective(embedding.mesh, self.config.weights)
        start = self.objective.evaluate(embedding)
        if not start.valid:
            raise EmbeddingError(f"initial embedding is invalid: {start.reason}")
        #: The last accepted iterate, which the next step starts from.
        self.last = Iterate(embedding, start, -1)
        #: The run's result: the accepted iterate of lowest energy, which is :attr:`last` unless
        #: the steps climbed at the end (see the module docstring). This is what
        #: :func:`~layoutopt.optimize.run.optimize_run` writes as ``optimized.json``.
        self.result = self.last
        self.adam = AdamState.zeros(embedding.layout.num_nodes)
        cfg = self.config
        self.schedule = Schedule(0, cfg.step_start, cfg.resample_first, cfg.resample_first)
        self.history: list[dict] = []
        #: What the caller records about the run in every checkpoint (inputs, threads, ...).
        self.run_info: dict = {}
        #: Iteration of the last checkpoint written or resumed from (``None``: none yet).
        self.checkpointed: int | None = None

    # ------------------------------------------------------------------ one iteration
    def step(self) -> dict:
        """One iteration: maybe resample, then an Adam update with backtracking.

        Returns the iteration's history record (also appended to :attr:`history`): ``energy``,
        ``terms``, ``step``, ``accepted``, ``retries``, ``rejections`` (the reason each rejected
        candidate was invalid), ``held_nodes``, ``resampled``, ``spacing`` (of the last
        resampling, 0 before the first), ``nodes``, ``flipped_faces``, ``level``
        (:attr:`level`), ``stall`` (iterations without improvement) and ``seconds`` (``embed`` /
        ``eval`` / ``backprop``, the paper's Table 1 split, and ``total``, the whole iteration).
        """
        cfg, sch = self.config, self.schedule
        t_start = time.perf_counter()
        t_embed = 0.0
        t0 = time.perf_counter()
        resampled = sch.iteration == sch.next_resample
        if resampled:
            self._resample()
        else:
            self._collapse()
        t_embed += time.perf_counter() - t0
        emb, ev = self.last.embedding, self.last.evaluation
        basis = ArcBasis.of(emb) if cfg.arc_basis else None
        grad = ev.grad if basis is None else basis.transpose(ev.grad)
        direction = self.adam.direction(grad, cfg)
        cap = self._sample_step_cap()
        step = sch.step
        accepted = False
        retries = -1
        t_eval = t_back = 0.0
        # Nodes held in place for this iteration: the ends of segments that crossed or touched
        # another arc in a rejected candidate, and the nodes of the patch whose face made a
        # candidate's energy jump (_jump_nodes). Holding them, rather than shrinking every
        # node's step, keeps one stuck sample from freezing the whole layout.
        hold = np.zeros(len(direction), bool)
        rejections: list[str] = []
        while not accepted and retries < cfg.max_backtracks:
            retries += 1
            t0 = time.perf_counter()
            move = np.where(hold[:, None], 0.0, np.minimum(step, cap)[:, None] * direction)
            if basis is not None:
                move = np.where(hold[:, None], 0.0, basis.apply(move))
            try:
                cand, m_moved = emb.moved_with_transport(move, self.adam.m)
            except EmbeddingError as exc:
                # on a surface with boundary a node off it can run into it: a failed candidate
                if not emb.mesh.boundary_loops:
                    raise
                t_embed += time.perf_counter() - t0
                rejections.append(str(exc))
                culprits = self._boundary_runner(move)
                if len(culprits) and not hold[culprits].all():
                    hold[culprits] = True
                else:
                    step *= 0.5
                continue
            t_embed += time.perf_counter() - t0
            cand_ev = self.objective.evaluate(cand)
            t_embed += cand_ev.seconds["embed"]
            t_eval += cand_ev.seconds["eval"]
            t_back += cand_ev.seconds["backprop"]
            # Adam may climb a little, but a jump means the step folded the patch geometry
            # (e.g. a vertex whose patch neighbours all lie on one side): treat it as invalid.
            accepted = cand_ev.valid and cand_ev.energy <= (1 + cfg.max_energy_increase) * ev.energy
            if not accepted:
                rejections.append(
                    cand_ev.reason
                    if not cand_ev.valid
                    else f"energy jump {ev.energy:.6g} -> {cand_ev.energy:.6g}"
                )
                culprits = (
                    self._conflict_nodes(cand_ev)
                    if not cand_ev.valid
                    else self._jump_nodes(cand_ev, ev.energy)
                )
                if len(culprits) and not hold[culprits].all():
                    hold[culprits] = True
                else:
                    step *= 0.5
        if accepted:
            emb, ev = cand, cand_ev
            self.adam.m = m_moved
            sch.step = min(cfg.step_max, step * cfg.step_growth)
        else:
            # Keep the iterate; shrink the step so the next attempt starts smaller.
            sch.step = step
        self.last = Iterate(emb, ev, sch.iteration)
        record = {
            "iteration": sch.iteration,
            "energy": ev.energy,
            "terms": dict(ev.terms),
            "step": step,
            "accepted": accepted,
            "retries": retries,
            "rejections": rejections,
            "held_nodes": int(hold.sum()),
            "resampled": resampled,
            "spacing": sch.spacing,
            "nodes": emb.layout.num_nodes,
            "flipped_faces": int(ev.stats.get("flipped_faces", 0)),
            "level": self.level,
            "seconds": {"embed": t_embed, "eval": t_eval, "backprop": t_back},
        }
        self._update_convergence()
        if ev.energy < self.result.evaluation.energy:
            self.result = self.last
        record["stall"] = sch.stall
        record["seconds"]["total"] = time.perf_counter() - t_start
        self.history.append(record)
        sch.iteration += 1
        return record

    def _sample_step_cap(self) -> np.ndarray:
        """(N,) largest step of each node's own variable: ``sample_step_ratio`` times the mean
        length of a sample's two segments, no cap (infinity) at corners."""
        cfg, emb = self.config, self.last.embedding
        lay = emb.layout
        cap = np.full(lay.num_nodes, np.inf)
        if cfg.sample_step_ratio <= 0:
            return cap
        seg = lay.segments.ravel()
        h = np.bincount(seg, np.repeat(emb.paths.lengths, 2), lay.num_nodes)
        sample = ~lay.is_corner
        cap[sample] = cfg.sample_step_ratio * 0.5 * h[sample]
        return cap

    def _boundary_runner(self, move: np.ndarray) -> np.ndarray:
        """Nodes off the boundary whose move runs into the surface boundary (held next try)."""
        emb = self.last.embedding
        inner = np.where(emb.layout.is_boundary_node[:, None], 0.0, move)
        return np.flatnonzero(trace_many(emb.mesh, emb.nodes, inner).hit_boundary)

    def _conflict_nodes(self, ev) -> np.ndarray:
        """Ends of the segments named by a crossing or touching failure (empty otherwise)."""
        segs = getattr(ev.overlay, "conflict_segments", np.zeros(0, np.int64))
        return np.unique(self.last.embedding.layout.segments[segs]) if len(segs) else segs

    def _jump_nodes(self, cand_ev: Evaluation, energy: float) -> np.ndarray:
        """Nodes on the arcs of the patch whose face makes an energy jump, when one face makes
        most of it (empty otherwise).

        A tiny overlay face (a node or crossing next to a target vertex) makes the energy so
        stiff that any move of the layout, however small, changes its patch's harmonic map
        enough to nearly fold the face: the candidate's energy jumps by orders of magnitude in
        that one face whatever the step (measured: 45.6 -> 1.8e8 at steps of 1e-8 to 1e-14 on
        the 17k bunny, ``docs/measurements.md``), and halving the step stalls the whole layout.
        A patch's energy depends only on the nodes of its own arcs (their segments carry its
        boundary and crossings, Section 5.1), so holding those leaves it as it is and lets the
        others move.
        """
        worst = cand_ev.stats.get("worst_face")
        jump = cand_ev.energy - energy
        share = self.objective.weights.w_dist * cand_ev.stats.get("worst_face_energy", 0.0)
        if worst is None or not share > 0.5 * jump:
            return np.zeros(0, np.int64)
        lay = self.last.embedding.layout
        patch = int(cand_ev.overlay.patch_of_face[worst])
        return np.unique(np.concatenate([lay.arcs[a] for a, _ in lay.patches[patch]]))

    def _update_convergence(self) -> None:
        """Count iterations without a relative improvement of the best energy by ``tolerance``."""
        sch, cfg = self.schedule, self.config
        e = self.last.evaluation.energy
        if e < sch.best_energy * (1 - cfg.tolerance):
            sch.best_energy = e
            sch.stall = 0
        else:
            sch.stall += 1

    @property
    def converged(self) -> bool:
        return self.schedule.stall >= self.config.patience

    def _collapse(self) -> None:
        """Drop samples that got too close to a neighbour or doubled back; keep their moments."""
        cfg = self.config
        emb, keep = collapse_samples(self.last.embedding, cfg.collapse_length, cfg.spike_angle)
        if emb is self.last.embedding:
            return
        ev = self.objective.evaluate(emb)
        if ev.valid:
            self.last = Iterate(emb, ev, self.last.iteration)
            self.adam = AdamState(self.adam.m[keep], self.adam.v[keep], self.adam.t)

    def _resample(self) -> None:
        cfg, sch = self.config, self.schedule
        spacing = cfg.sample_spacing
        if spacing is None:
            spacing = layout_spacing(self.last.embedding, cfg.segments_per_arc)
        emb = resample(self.last.embedding, spacing, cfg.collapse_length)
        sch.spacing = spacing
        ev = self.objective.evaluate(emb)
        if ev.valid:
            self.last = Iterate(emb, ev, self.last.iteration)
            self.adam = AdamState.zeros(emb.layout.num_nodes)
            sch.step = cfg.step_start
            # The energy jumps with the new discretization: restart the convergence test.
            sch.best_energy, sch.stall = ev.energy, 0
        sch.interval += cfg.resample_growth
        sch.next_resample += sch.interval

    # ------------------------------------------------------------------ driving
    def run(
        self,
        iterations: int | None = None,
        checkpoint: Path | None = None,
        callback: Callable[[dict], bool | None] | None = None,
        until_converged: bool = True,
    ) -> list[dict]:
        """Iterate until ``iterations`` (total, counting resumed ones), convergence or a stop.

        Parameters
        ----------
        iterations : int, optional
            Cap on the total iteration count; ``config.iterations`` by default.
        checkpoint : Path, optional
            Folder for checkpoints, written every ``config.checkpoint_every`` iterations and at
            the end.
        callback : callable, optional
            Called with each iteration's record (:meth:`step`), after that iteration's
            checkpoint (when one is due) is written; returning ``True`` stops the run after that
            iteration (the stop switch).
        until_converged : bool
            Stop when :attr:`converged`; ``False`` runs to the cap (the records' ``stall`` says
            where the convergence test would have stopped).

        Returns
        -------
        list of dict
            The whole history.

        Examples
        --------
        >>> opt = Optimizer(emb, OptimizerConfig(iterations=100))
        >>> history = opt.run(callback=lambda rec: rec["energy"] < 1.05)
        >>> opt.result.embedding  # the accepted iterate of lowest energy (opt.last: the last one)
        """
        total = self.config.iterations if iterations is None else iterations
        while self.schedule.iteration < total and not (until_converged and self.converged):
            rec = self.step()
            if (
                checkpoint is not None
                and self.schedule.iteration % self.config.checkpoint_every == 0
            ):
                self.save_checkpoint(checkpoint)
            if callback is not None and callback(rec):
                break
        if checkpoint is not None and self.checkpointed != self.schedule.iteration:
            self.save_checkpoint(checkpoint)
        return self.history

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, folder: Path) -> Path:
        """Write the whole state of the run to ``folder/checkpoint.json``, atomically.

        One file holds everything a resumed run needs and everything :meth:`resume` checks: the
        configuration, :attr:`run_info` (what the caller records about the run: inputs, thread
        count, ...), the embedding, the Adam moments, the schedule, the history so far and the
        best iterate (when it is not the last), with the SHA-256 of that state. Written through a
        temporary file and a rename, so a crash at any point leaves the previous checkpoint or
        this one, never a mix.

        Returns
        -------
        Path
            The checkpoint file.
        """
        path = Path(folder) / CHECKPOINT
        state = json_text(
            {
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "iteration": self.schedule.iteration,
                "run": self.run_info,
                "config": asdict(self.config),
                "embedding": self.last.embedding.to_dict(),
                "adam": {"m": self.adam.m, "v": self.adam.v, "t": self.adam.t},
                "schedule": asdict(self.schedule),
                "history": self.history,
                "best": {
                    "iteration": self.result.iteration,
                    "embedding": (
                        None
                        if self.result.embedding is self.last.embedding
                        else self.result.embedding.to_dict()
                    ),
                },
            },
            allow_nan=True,  # the schedule's best energy is +inf before the first iteration
        )
        digest = hashlib.sha256(state.encode()).hexdigest()
        atomic_write_text(path, f'{{"checksum": "{digest}",\n"state": {state}}}\n')
        self.checkpointed = self.schedule.iteration
        return path

    @classmethod
    def resume(
        cls,
        folder: Path,
        mesh,
        config: OptimizerConfig | None = None,
        objective: Objective | None = None,
    ) -> Optimizer:
        """Continue from the checkpoint in ``folder`` (:meth:`save_checkpoint`).

        The same configuration gives the same run, bit for bit, as the uninterrupted one; only
        the fields in :data:`RESUMABLE` (the iteration caps, which may only grow, and the
        checkpoint interval) may differ.

        Raises
        ------
        CheckpointError
            An unreadable or damaged checkpoint, or one whose configuration differs from
            ``config`` (the message names the first differing field) or has a larger iteration
            cap.

        Examples
        --------
        >>> opt = Optimizer.resume(Path("out"), mesh, OptimizerConfig(iterations=300))
        >>> opt.run(checkpoint=Path("out"))
        """
        path = Path(folder) / CHECKPOINT
        return cls.from_checkpoint(read_checkpoint(folder), mesh, config, objective, str(path))

    @classmethod
    def from_checkpoint(
        cls,
        state: dict,
        mesh,
        config: OptimizerConfig | None = None,
        objective: Objective | None = None,
        name: str = CHECKPOINT,
    ) -> Optimizer:
        """The optimizer of a checkpoint's state (:func:`read_checkpoint`); see :meth:`resume`."""
        cfg = config or OptimizerConfig()
        current = json_data(asdict(cfg))
        diff = first_difference(state["config"], current, skip=RESUMABLE) or shrunk_cap(
            state["config"], current
        )
        if diff is not None:
            raise CheckpointError(f"{name}: {diff}; {restart_hint(name)}")
        try:
            opt = cls(Embedding.from_dict(state["embedding"], mesh, name), cfg, objective)
            n = opt.last.embedding.layout.num_nodes
            a = state["adam"]
            opt.adam = AdamState(
                np.array(a["m"], dtype=np.float64), np.array(a["v"], dtype=np.float64), a["t"]
            )
            if opt.adam.m.shape != (n, 2) or opt.adam.v.shape != (n,) or type(a["t"]) is not int:
                raise ValueError(f"optimizer moments do not fit the embedding's {n} nodes")
            opt.schedule = Schedule(**state["schedule"])
            last = opt.last
            opt.last = Iterate(last.embedding, last.evaluation, opt.schedule.iteration - 1)
            best = state["best"]
            if best["embedding"] is None:
                opt.result = Iterate(last.embedding, last.evaluation, int(best["iteration"]))
            else:
                emb = Embedding.from_dict(best["embedding"], mesh, name)
                opt.result = Iterate(emb, opt.objective.evaluate(emb), int(best["iteration"]))
            opt.history = list(state["history"])
            # coarse-to-fine: the history starts with the coarse levels' records
            opt.level = int(opt.history[-1].get("level", 0)) if opt.history else 0
            own = sum(1 for r in opt.history if r.get("level", 0) == opt.level)
            if own != opt.schedule.iteration:
                raise ValueError("history length differs from the iteration count")
        except LayoutoptError as exc:
            raise CheckpointError(f"{exc}; {restart_hint(name)}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(
                f"{name}: malformed checkpoint ({type(exc).__name__}: {exc}); {restart_hint(name)}"
            ) from None
        opt.run_info = state["run"]
        opt.checkpointed = opt.schedule.iteration
        return opt
