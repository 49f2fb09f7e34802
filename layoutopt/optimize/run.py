"""One optimization run from files to a results folder (what ``layoutopt optimize`` does).

The folder is either complete or marked incomplete: ``status.json``, written first as
``running`` and last as ``complete`` (with the list of the run's files), says which. A new run in
a folder first removes the files an earlier run wrote there (the names in :data:`RESULT_FILES`;
other files are left alone), so no picture or field of another run survives beside this one's.
The checkpoint (:meth:`~layoutopt.optimize.optimizer.Optimizer.save_checkpoint`) records the
run's configuration, thread count, perturbation and the SHA-256 of its mesh and layout files;
``resume`` continues only the same run and refuses anything else in one line.

One run at a time writes a folder: the run holds its lock (:class:`~layoutopt.lock.FolderLock`)
from before it reads the checkpoint until ``status.json`` says ``complete``, ``failed`` or
``interrupted``. While it runs, ``status.json`` follows the phase, the level, the iteration and
the last checkpoint (:class:`RunStatus`, rewritten at each phase and every ``checkpoint_every``
iterations), and stderr gets a line per phase of the start (issue 25: on a 300,000-face surface
the field solve, the start's check and its probe take minutes before the first iteration). A
failure before the run writes its results (bad input, a busy folder) leaves the folder as it
was: the ``status.json`` of the start's phases is put back.

An invalid initial embedding is repaired first
(:func:`~layoutopt.start.initial.initial_embedding`; one line on stderr says so). A start the
optimizer cannot work from (its map folds on a very noisy surface) is begun on a smoothed copy
of the surface (:func:`~layoutopt.optimize.start.optimizer_start`, on the coarsest level when
there are coarse levels; one line on stderr). With ``config.levels`` the coarse levels (:func:`~layoutopt.optimize.multires.coarse_to_fine`) run in
the folder after ``initial.*`` / ``before.png`` (the start before the coarse levels), without
checkpoints: the folder's checkpoint and ``--resume`` are the input mesh's level's.
"""

from __future__ import annotations

import hashlib
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from layoutopt import __version__
from layoutopt.embedding.embedding import Embedding, load_layout
from layoutopt.energy.objective import mesh_field
from layoutopt.errors import CheckpointError, EmbeddingError, LayoutError, LayoutoptError
from layoutopt.files import atomic_write_bytes, atomic_write_json
from layoutopt.interrupt import Interrupted, interruption, signal_of
from layoutopt.layout.cage import save_cage
from layoutopt.lock import LOCK, FolderLock
from layoutopt.optimize.checkpoint import (
    CHECKPOINT,
    first_difference,
    read_checkpoint,
    restart_hint,
)
from layoutopt.optimize.multires import check_levels, coarse_to_fine, fine_config
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.progress import Progress
from layoutopt.optimize.start import Phase, optimizer_start
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.record import Overlay
from layoutopt.render import render_embedding
from layoutopt.start.creases import crease_report, snap_to_creases
from layoutopt.start.initial import initial_embedding, projected_start
from layoutopt.surface.creases import attach_creases
from layoutopt.surface.features import FEATURE_ANGLE, detect_features
from layoutopt.surface.mesh import load_mesh

#: The folder's status file, written first (``running``) and last (``complete``).
STATUS = "status.json"
#: The two-file checkpoint of earlier versions; never resumed (it cannot be checked), removed by
#: a new run.
LEGACY_CHECKPOINT = ("checkpoint_state.json", "checkpoint_embedding.json")
#: Every file a run may write in its folder.
RESULT_FILES = (
    "initial.json",
    "initial.obj",
    "before.png",
    CHECKPOINT,
    "direction_field.json",
    "optimized.json",
    "optimized.obj",
    "overlay.obj",
    "history.json",
    "after.png",
    STATUS,
    *LEGACY_CHECKPOINT,
)
#: Files of the run's start, kept by a resumed run (the checkpoint vouches that they are its own).
START_FILES = ("initial.json", "initial.obj", "before.png")
#: The phases ``status.json`` names, in the order a run goes through them: the alignment field's
#: solve, the start's check and the probe of a start with flipped faces
#: (:func:`~layoutopt.optimize.start.optimizer_start`), its start on a smoothed copy, writing
#: ``initial.*`` and ``before.png``, moving the embedding to a level of a coarse-to-fine run,
#: the optimizer's iterations, writing the results; ``done`` once complete (``start`` before the
#: first phase, and a resumed run's until its iterations).
PHASES = (
    "start",
    "field",
    "start check",
    "probe",
    "smoothed start",
    "start files",
    "transfer",
    "iterations",
    "results",
    "done",
)
#: Largest ``perturb`` (unit-area units): a node moved further wraps around a small surface.
MAX_PERTURB = 1.0


class RunInterrupted(Interrupted):
    """Ctrl-C or SIGTERM during :func:`optimize_run`; the message says where, and how to
    resume."""

    def __init__(self, signum: int, where: str):
        super().__init__(signum, f"{Interrupted(signum)} {where}")


def perturbed(emb: Embedding, amount: float, seed: int) -> Embedding:
    """Move every node by a random tangent vector of length up to ``amount`` (unit-area units)."""
    rng = np.random.default_rng(seed)
    n = emb.layout.num_nodes
    ang = rng.uniform(0, 2 * np.pi, n)
    r = amount * rng.uniform(0, 1, n)
    return emb.moved(np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1))


def write_results(emb: Embedding, folder: Path, name: str) -> list[str]:
    """Embedding JSON and the layout as a cage OBJ (nodes in the mesh's original coordinates);
    returns the two file names."""
    emb.save(folder / f"{name}.json")
    X = emb.mesh.transform.invert(emb.node_positions())
    save_cage(folder / f"{name}.obj", X, emb.layout.polygons)
    return [f"{name}.json", f"{name}.obj"]


def render(emb: Embedding, out: Path, overlay: Overlay | None = None, **kwargs) -> Path:
    """Picture of the embedding; patches are coloured when ``overlay`` is given and valid.

    ``kwargs`` go to :func:`layoutopt.render.render_layout` (``window_size``, ``camera``, ...).
    """
    valid = overlay is not None and overlay.is_valid
    return render_embedding(emb, out, overlay if valid else None, **kwargs)


def file_digest(path: str | Path, what: str, error: type[LayoutoptError]) -> dict:
    """``{"file": name, "sha256": hex}`` of an input file (``error`` when it is missing)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        reason = "file not found" if not path.exists() else f"cannot read file ({exc.strerror})"
        raise error(f"{path}: {what} {reason}") from None
    return {"file": path.name, "sha256": hashlib.sha256(data).hexdigest()}


def run_description(
    mesh_path: str | Path,
    layout_path: str | Path,
    threads: int,
    seed: int,
    perturb: float,
    tjunctions: list[int] | str | None = None,
) -> dict:
    """What a checkpoint records about a run besides its configuration: the inputs' content
    hashes, the thread count (it changes round-off), the perturbation, the T-junctions marked on
    an OBJ cage (only when some are) and the version."""
    out = {
        "layoutopt": __version__,
        "mesh": file_digest(mesh_path, "mesh", LayoutoptError),
        "layout": file_digest(layout_path, "layout", LayoutError),
        "threads": threads,
        "seed": seed,
        "perturb": perturb,
    }
    if tjunctions is not None:
        out["tjunctions"] = tjunctions
    return out


def check_same_run(stored: dict, current: dict, name: str) -> None:
    """Refuse to resume a checkpoint of another run, naming the first differing item.

    Input files are compared by content (a moved or renamed file is the same input).
    """
    for key in ("mesh", "layout"):
        if stored.get(key, {}).get("sha256") != current[key]["sha256"]:
            raise CheckpointError(
                f"{name}: --{key} {current[key]['file']} differs from the {key} the checkpoint "
                f"was made from ({stored.get(key, {}).get('file')}); {restart_hint(name)}"
            )
    diff = first_difference(stored, current, skip=("mesh", "layout"))
    if diff is not None:
        raise CheckpointError(f"{name}: {diff}; {restart_hint(name)}")


def optimize_run(
    mesh_path: str | Path,
    layout_path: str | Path,
    out: Path,
    config: OptimizerConfig | None = None,
    seed: int = 0,
    perturb: float = 0.0,
    resume: bool = False,
    progress: bool = True,
    pictures: bool = True,
    threads: int = 1,
    restart_other: bool = False,
    tjunctions: list[int] | str | None = None,
    features: bool = True,
    feature_angle: float | None = None,
) -> Optimizer:
    """Optimize an embedding and write everything into ``out``.

    ``out`` receives ``initial.json/.obj``, ``optimized.json/.obj`` (embedding state and cage of
    :attr:`Optimizer.result`, the accepted iterate of lowest energy), ``overlay.obj`` (its overlay
    with patch labels), ``history.json`` (a header with the thread count, the configuration, the
    version and the result's ``iteration``, ``energy`` and ``terms``, then one record per
    iteration),
    ``direction_field.json`` (singularities of the alignment field, when ``w_align > 0``), with
    ``pictures`` ``before.png`` and ``after.png``, ``checkpoint.json`` (written every
    ``config.checkpoint_every`` iterations) and ``status.json`` (``running``, ``interrupted``,
    ``failed`` or ``complete``, with the list of files). The inputs are checked before the
    folder is touched: a run that fails on its input leaves no folder behind.

    Parameters
    ----------
    mesh_path, layout_path : str or Path
        The surface and the layout (polygon-cage OBJ or embedding JSON).
    out : Path
        Results folder.
    config : OptimizerConfig, optional
        Defaults to :class:`OptimizerConfig`'s.
    seed, perturb : int, float
        Random initial node displacement of up to ``perturb`` (unit-area units, at most
        :data:`MAX_PERTURB`).
    resume : bool
        Continue from the folder's checkpoint, which must come from the same run: the same
        input files (by content), configuration (the iteration cap may grow), thread count,
        ``seed`` and ``perturb``; otherwise :class:`CheckpointError`. Without a checkpoint in
        ``out`` a new run starts (with a notice on stderr).
    progress, pictures : bool
        A progress bar; the before/after renders.
    threads : int
        The thread count the caller pinned (:func:`layoutopt.threads.set_threads`), recorded in
        the history's header and the checkpoint.
    restart_other : bool
        With ``resume``: a checkpoint of another run, or a damaged one, starts a new run (with a
        notice on stderr) instead of raising. What a pipeline wants, where a changed input or
        option reruns the job and an interrupted job should continue.
    tjunctions : list of int or "auto", optional
        T-junctions to mark on an OBJ cage (:func:`~layoutopt.embedding.embedding.load_layout`).
    features : bool
        Constrain the layout to the surface's sharp features (issue 22; on by default): the
        creases detected above ``feature_angle`` degrees (default
        :data:`~layoutopt.surface.features.FEATURE_ANGLE`) are attached to the mesh
        (:func:`~layoutopt.surface.creases.attach_creases`), the layout's nodes within
        :data:`~layoutopt.start.creases.CREASE_SNAP` of a crease snap onto it
        (:func:`~layoutopt.start.creases.snap_to_creases`; the projection snapped when that is
        valid, before any repair), crease nodes slide along their curves, nodes at feature
        corners stay put and arcs on a curve follow it, on every level of a coarse-to-fine run;
        recorded in the checkpoint (only when the surface has creases, with the angle when it
        is not the default). A surface without creases runs as with ``features`` off, bit for
        bit.
    feature_angle : float, optional
        The dihedral threshold of the creases, in degrees.

    Raises
    ------
    RunInterrupted
        Ctrl-C or SIGTERM (:mod:`layoutopt.interrupt`) once the run has begun writing; the last
        checkpoint is intact, temporary files are gone and ``status.json`` says ``interrupted``
        with the level, iteration and checkpoint reached.
    FolderBusy
        Another live run holds ``out``'s lock (:mod:`layoutopt.lock`).

    Examples
    --------
    >>> opt = optimize_run("bunny.obj", "cage.obj", Path("out"), OptimizerConfig(iterations=50))
    >>> opt.result.evaluation.energy  # of optimized.json
    """
    out = Path(out)
    cfg = config or OptimizerConfig()
    if not 0 <= perturb <= MAX_PERTURB:
        raise EmbeddingError(
            f"perturb must be in [0, {MAX_PERTURB}] (unit-area units), got {perturb}"
        )
    mesh = load_mesh(mesh_path)
    check_levels(cfg.levels, mesh)
    run_info = run_description(mesh_path, layout_path, threads, seed, perturb, tjunctions)
    angle = FEATURE_ANGLE if feature_angle is None else feature_angle
    creases = attach_creases(mesh, detect_features(mesh, angle) if features else None) is not None
    if creases:
        run_info["creases"] = True
        if angle != FEATURE_ANGLE:
            run_info["feature_angle"] = angle
    report = Progress(enabled=progress)
    created = _missing_ancestor(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot create folder {out}: {exc.strerror}") from None
    lock = FolderLock(out, "optimize")
    status = RunStatus(out, len(cfg.levels) + 1)

    def phase(name: str, line: str) -> None:
        status.enter_phase(name)
        if line:
            report.stage(line)

    try:
        lock.acquire()
        opt = _resumed(out, mesh, fine_config(cfg), run_info, restart_other) if resume else None
        if opt is None:
            _, projected = load_layout(layout_path, mesh, tjunctions)
            if cfg.weights.w_align > 0:
                # first, while the process holds the least: the solve's working memory (0.4 GB
                # at 300,000 faces) would add to the embedding's and its overlay's (issue 25)
                phase("field", "")
                began = time.perf_counter()
                mesh_field(mesh)
                phase(
                    "field", f"start: alignment field solved ({time.perf_counter() - began:.1f} s)"
                )
            snapped = _snapped_projection(mesh, projected) if creases else None
            if snapped is not None:
                emb, ids = snapped
            else:
                start = initial_embedding(mesh, projected, cfg.sample_spacing, cfg.segments_per_arc)
                if start.repaired:
                    _notify(start.note())
                emb = start.valid_embedding()
                if creases:
                    emb, ids, notice = snap_to_creases(emb)
                    _notify(notice)
            if creases:
                _notify(crease_report(emb, ids))
            if perturb > 0:
                emb = perturbed(emb, perturb, seed)
            if cfg.levels:
                # The start is checked on the coarsest level, where it runs; here it is only
                # drawn (an optimizer on the input mesh would solve its field for nothing).
                phase("start files", "")
                opt, start, start_overlay = None, emb, build_overlay(emb)
            else:
                layout = layout_path if tjunctions is None else projected
                begun = optimizer_start(emb, cfg, layout, phase=phase)
                _notify(begun.note)
                opt = begun.begin(cfg)
                start = begun.embedding
                start_overlay = begun.evaluation.overlay if begun.evaluation else None
            opt = _new_run(opt, cfg, start, start_overlay, out, pictures, status, report, phase)
        else:
            _continued_run(opt, out, mesh, pictures, status)
        opt.run_info = run_info
        _finish(opt, out, pictures, status, report)
    except BaseException as exc:
        stop = interruption(exc)
        if not status.started or (created is not None and _names(out) <= {STATUS, LOCK}):
            # Nothing of this run's results was written: leave the folder as it was.
            if created is not None:
                lock.release()
                _remove_created(out, created)
            else:
                status.restore()
            raise
        if stop is None:
            if isinstance(exc, Exception):
                status.write("failed", error=str(exc))
            raise
        status.write("interrupted")
        _remove_temporaries(out)
        raise RunInterrupted(signal_of(stop), status.interruption()) from None
    finally:
        lock.release()
    return opt


def _snapped_projection(mesh, projected) -> tuple[Embedding, np.ndarray] | None:
    """The projected layout snapped onto the creases and the snapped nodes, when that is valid
    (a layout made to follow them, ``layout --method auto`` on a surface with creases: its arcs
    on a crease become the crease's polyline, while unsnapped they run along the crease edges
    and may touch), else ``None``."""
    emb, ids, notice = snap_to_creases(projected_start(mesh, projected).embedding)
    return (emb, ids) if len(ids) and not notice else None


def _resumed(
    out: Path, mesh, cfg: OptimizerConfig, run_info: dict, restart_other: bool = False
) -> Optimizer | None:
    """The optimizer of ``out``'s checkpoint after the run checks, ``None`` without one (or,
    with ``restart_other``, with one of another run)."""
    path = out / CHECKPOINT
    if not path.is_file():
        old = [out / n for n in LEGACY_CHECKPOINT if (out / n).is_file()]
        if old:
            raise CheckpointError(
                f"{old[0]}: checkpoint of an older layoutopt, which cannot be checked; "
                "run without --resume to start over"
            )
        _notify(f"no checkpoint in {out}; starting a new run")
        return None
    try:
        state = read_checkpoint(out)
        check_same_run(state["run"], run_info, str(path))
        return Optimizer.from_checkpoint(state, mesh, cfg, name=str(path))
    except CheckpointError as exc:
        if not restart_other:
            raise
        _notify(f"not resuming ({exc}); starting a new run")
        return None


class RunStatus:
    """``status.json`` of a run's folder, kept true while the run goes: its ``state``, the
    ``phase`` it is in (:data:`PHASES`), the ``level`` being optimized (of ``levels``; 0 without
    coarse levels), the ``iteration`` reached on it and the iteration of the last ``checkpoint``
    (``null``: none yet; coarse levels are not checkpointed)."""

    def __init__(self, out: Path, levels: int):
        self.out, self.levels = out, levels
        self.level, self.iteration, self.checkpoint = 0, 0, None
        self.phase = "start"
        #: Whether this run has begun writing its results (a failure before leaves no trace).
        self.started = False
        #: The folder's ``status.json`` before this run's first write (``None``: there was none),
        #: read at that write, under the folder's lock.
        self.previous: bytes | None = None
        self._wrote = False

    def write(self, state: str, **extra) -> None:
        if not self._wrote:
            path = self.out / STATUS
            self.previous = path.read_bytes() if path.is_file() else None
            self._wrote = True
        if state == "complete":
            self.phase = "done"
        status = {
            "state": state,
            "phase": self.phase,
            "level": self.level,
            "levels": self.levels,
            "iteration": self.iteration,
            "checkpoint": self.checkpoint,
            "layoutopt": __version__,
            **extra,
        }
        try:
            atomic_write_json(self.out / STATUS, status)
        except OSError:
            # Marking an interruption or a failure must not hide the error the user needs to see.
            if state in ("running", "complete"):
                raise

    def restore(self) -> None:
        """Put back the ``status.json`` the folder had before this run wrote one (a run that
        stops in its start's phases leaves the folder as it was)."""
        if not self._wrote:
            return
        if self.previous is None:
            (self.out / STATUS).unlink(missing_ok=True)
        else:
            atomic_write_bytes(self.out / STATUS, self.previous)

    def enter_phase(self, name: str) -> None:
        """The run enters phase ``name`` (:data:`PHASES`): say so."""
        self.phase = name
        self.write("running")

    def follow(self, opt: Optimizer) -> None:
        """Take the level, iteration and checkpoint of ``opt``."""
        self.level, self.iteration, self.checkpoint = (
            opt.level,
            opt.schedule.iteration,
            opt.checkpointed,
        )

    def enter(self, level: int) -> None:
        """A new level starts (iteration 0, no checkpoint; the embedding moves there): say so."""
        self.level, self.iteration, self.checkpoint = level, 0, None
        self.enter_phase("transfer")

    def tracker(self, every: int, opt: Optimizer | None = None):
        """A run callback that follows each record (and ``opt``'s checkpoints, when given) and
        rewrites the file every ``every`` iterations."""

        def track(rec: dict) -> None:
            self.level, self.iteration = rec["level"], rec["iteration"] + 1
            if opt is not None:
                self.checkpoint = opt.checkpointed
            if self.iteration % every == 0:
                self.write("running")

        return track

    def interruption(self) -> str:
        """Where the run stopped and how it resumes, in one line."""
        at = (
            f"level {self.level}, iteration {self.iteration}"
            if self.levels > 1
            else (f"iteration {self.iteration}")
        )
        j = self.checkpoint
        since = "it starts over: no checkpoint yet" if j is None else f"from iteration {j}"
        return f"at {at}; resume with --resume ({since})"


def _new_run(
    opt: Optimizer | None,
    cfg: OptimizerConfig,
    start: Embedding,
    overlay: Overlay | None,
    out: Path,
    pictures: bool,
    status: RunStatus,
    progress: Progress,
    phase: Phase,
) -> Optimizer:
    """Start a new run of ``cfg`` in ``out`` from ``start`` (``overlay`` draws its patches):
    remove an earlier run's files, write the start (``initial.*``, ``before.png``) and, with
    coarse levels, run them; returns the input mesh's optimizer (``opt`` without levels, begun
    at ``start``; it may be some iterations in, see
    :attr:`~layoutopt.optimize.start.OptimizerStart.optimizer`). ``phase`` follows the phases
    (:data:`PHASES`)."""
    # status.json stays: it is rewritten at once, and a reader should not find it gone
    _remove(out, [n for n in RESULT_FILES if n != STATUS])
    _remove_temporaries(out)
    status.started = True
    phase("start files", "")
    write_results(start, out, "initial")
    if pictures:
        began = time.perf_counter()
        render(start, out / "before.png", overlay)
        phase("start files", f"start: before.png drawn ({time.perf_counter() - began:.1f} s)")
    if not cfg.levels:
        return opt
    return coarse_to_fine(
        start,
        cfg,
        callback=status.tracker(cfg.checkpoint_every),
        on_level=lambda k, mesh: status.enter(k),
        progress=progress,
        notice=_notify,
        phase=phase,
    )


def _notify(line: str) -> None:
    """A one-line notice on stderr (nothing for an empty line)."""
    if line:
        print(f"layoutopt: {line}", file=sys.stderr)


def _continued_run(opt: Optimizer, out: Path, mesh, pictures: bool, status: RunStatus) -> None:
    """Continue the run of ``out``'s checkpoint (``opt``): mark the folder running, and draw
    ``before.png`` if the run started with ``--no-pictures``."""
    status.started = True
    status.follow(opt)
    status.write("running")
    if pictures and not (out / "before.png").is_file() and (out / "initial.json").is_file():
        start = Embedding.load(out / "initial.json", mesh)
        render(start, out / "before.png", build_overlay(start))


def _finish(
    opt: Optimizer, out: Path, pictures: bool, status: RunStatus, progress: Progress
) -> None:
    """Optimize on the input mesh (checkpointed), then write the results and mark the folder
    complete."""
    cfg = opt.config
    status.follow(opt)
    status.enter_phase("iterations")
    label = f"level {opt.level}" if status.levels > 1 else "optimize"
    track = status.tracker(cfg.checkpoint_every, opt)
    with progress.iterations(label, cfg.iterations, opt.schedule.iteration) as tick:

        def both(rec: dict) -> None:
            track(rec)
            tick(rec)

        opt.run(checkpoint=out, callback=both)
    status.follow(opt)
    status.enter_phase("results")
    files = [n for n in START_FILES if (out / n).is_file()] + [CHECKPOINT]
    if cfg.weights.w_align > 0:
        vertices, indices = opt.objective.field.singularities()
        atomic_write_json(
            out / "direction_field.json",
            {
                "singularities": len(vertices),
                "total_index": float(indices.sum()),
                "vertices": vertices.tolist(),
                "indices": indices.tolist(),
            },
        )
        files.append("direction_field.json")
    # the lowest-energy accepted iterate (Optimizer.result), usually the last one
    result = opt.result.evaluation
    files += write_results(opt.result.embedding, out, "optimized")
    # in the source's coordinates, like every mesh file the tool writes
    result.overlay.save_obj(out / "overlay.obj", opt.result.embedding.mesh.transform)
    header = {
        "layoutopt": __version__,
        "threads": opt.run_info.get("threads"),
        "config": asdict(cfg),
        "result": {
            "iteration": opt.result.iteration,
            "energy": result.energy,
            "terms": dict(result.terms),
        },
    }
    atomic_write_json(out / "history.json", {"header": header, "records": opt.history})
    files += ["overlay.obj", "history.json"]
    if pictures:
        render(opt.result.embedding, out / "after.png", result.overlay)
        files.append("after.png")
    # Files of an earlier stretch of this run that this one did not rewrite (after.png of a
    # resume with --no-pictures, say), and temporaries of writes a kill cut short.
    _remove(out, [n for n in RESULT_FILES if n not in files and n != STATUS])
    _remove_temporaries(out)
    status.write("complete", files=sorted([*files, STATUS]))


def _remove_temporaries(out: Path) -> None:
    """Temporary files of result writes that a kill cut short."""
    for name in RESULT_FILES:
        for tmp in out.glob(f".{name}.*.tmp"):
            tmp.unlink(missing_ok=True)


def _names(out: Path) -> set[str]:
    return {p.name for p in out.iterdir()} if out.is_dir() else set()


def _remove(out: Path, names) -> None:
    for name in names:
        (out / name).unlink(missing_ok=True)


def _missing_ancestor(path: Path) -> Path | None:
    """The outermost of ``path`` and its parents that does not exist yet (``None``: it exists)."""
    top = None
    for p in (path, *path.parents):
        if p.exists():
            break
        top = p
    return top


def _remove_created(out: Path, top: Path) -> None:
    """Undo the folders :func:`optimize_run` created, from ``out`` up to ``top``, if empty."""
    (out / STATUS).unlink(missing_ok=True)
    for p in (out, *out.parents):
        try:
            p.rmdir()
        except OSError:
            return
        if p == top:
            return
