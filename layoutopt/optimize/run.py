"""One optimization run from files to a results folder (what ``layoutopt optimize`` does)."""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from layoutopt import __version__
from layoutopt.embedding.embedding import Embedding, load_layout
from layoutopt.io import atomic_write_json
from layoutopt.layout.cage import save_cage
from layoutopt.optimize.multires import check_levels, coarse_to_fine, fine_config
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.start import initial_embedding
from layoutopt.overlay.overlay import Overlay
from layoutopt.render import render_embedding
from layoutopt.surface.mesh import load_mesh


def perturbed(emb: Embedding, amount: float, seed: int) -> Embedding:
    """Move every node by a random tangent vector of length up to ``amount`` (unit-area units)."""
    rng = np.random.default_rng(seed)
    n = emb.layout.num_nodes
    ang = rng.uniform(0, 2 * np.pi, n)
    r = amount * rng.uniform(0, 1, n)
    return emb.moved(np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1))


def write_results(emb: Embedding, folder: Path, name: str) -> None:
    """Embedding JSON and the layout as a cage OBJ (nodes in the mesh's original coordinates)."""
    emb.save(folder / f"{name}.json")
    X = emb.mesh.transform.invert(emb.node_positions())
    save_cage(folder / f"{name}.obj", X, emb.layout.polygons)


def render(emb: Embedding, out: Path, overlay: Overlay | None = None, **kwargs) -> Path:
    """Picture of the embedding; patches are coloured when ``overlay`` is given and valid.

    ``kwargs`` go to :func:`layoutopt.render.render_layout` (``window_size``, ``camera``, ...).
    """
    valid = overlay is not None and overlay.is_valid
    return render_embedding(emb, out, overlay if valid else None, **kwargs)


def _announce_level(k: int, mesh) -> None:
    print(f"level {k}: {mesh.num_faces} faces", file=sys.stderr)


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
) -> Optimizer:
    """Optimize an embedding and write everything into ``out``.

    ``out`` receives ``initial.json/.obj``, ``optimized.json/.obj`` (embedding state and cage),
    ``overlay.obj`` (overlay with patch labels), ``history.json`` (a header with the thread
    count, the configuration and the version, then one record per iteration),
    ``direction_field.json`` (singularities of the alignment field, when ``w_align > 0``) and,
    with ``pictures``, ``before.png`` and ``after.png``. Checkpoints (``checkpoint_*.json``) are
    written during the run; ``resume`` continues from them. With ``config.levels`` the run goes
    coarse to fine (:func:`~layoutopt.optimize.multires.coarse_to_fine`); checkpoints are
    written on the input mesh's level only. An invalid initial embedding is repaired
    (:func:`~layoutopt.optimize.start.initial_embedding`, one line on stderr says so).

    Parameters
    ----------
    mesh_path, layout_path : str or Path
        The surface and the layout (polygon-cage OBJ or embedding JSON).
    out : Path
        Results folder.
    config : OptimizerConfig, optional
        Defaults to :class:`OptimizerConfig`'s.
    seed, perturb : int, float
        Random initial node displacement of up to ``perturb`` (unit-area units).
    resume : bool
        Continue from the folder's checkpoint.
    progress, pictures : bool
        A progress bar; the before/after renders.
    threads : int
        The thread count the caller pinned (:func:`layoutopt.threads.set_threads`), recorded in
        the history's header.

    Examples
    --------
    >>> opt = optimize_run("bunny.obj", "cage.obj", Path("out"), OptimizerConfig(iterations=50))
    >>> opt.current.energy
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mesh = load_mesh(mesh_path)
    cfg = config or OptimizerConfig()
    check_levels(cfg.levels, mesh)
    if resume and (out / "checkpoint_state.json").is_file():
        opt = Optimizer.resume(out, mesh, fine_config(cfg))
    else:
        _, emb = load_layout(layout_path, mesh)
        start = initial_embedding(emb, cfg.sample_spacing)
        if start.repaired:
            print(f"layoutopt: {start.note()}", file=sys.stderr)
        emb = start.valid_embedding()
        if perturb > 0:
            emb = perturbed(emb, perturb, seed)
        opt = Optimizer(emb, cfg)
        write_results(opt.embedding, out, "initial")
        if pictures:
            render(opt.embedding, out / "before.png", opt.current.overlay)
        if cfg.levels:
            opt = coarse_to_fine(opt.embedding, cfg, on_level=_announce_level if progress else None)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=opt.config.iterations, initial=opt.schedule.iteration, unit="it", leave=False
        )

    def tick(rec: dict) -> None:
        bar.update(1)
        bar.set_postfix(E=f"{rec['energy']:.5g}", step=f"{rec['step']:.1e}")

    opt.run(checkpoint=out, callback=tick if bar is not None else None)
    if bar is not None:
        bar.close()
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
    write_results(opt.embedding, out, "optimized")
    opt.current.overlay.save_obj(out / "overlay.obj")
    header = {"layoutopt": __version__, "threads": threads, "config": asdict(cfg)}
    atomic_write_json(out / "history.json", {"header": header, "records": opt.history})
    if pictures:
        render(opt.embedding, out / "after.png", opt.current.overlay)
    return opt
