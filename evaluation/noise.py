"""Robustness to noise (paper Section 7.1 "Noise", Figure 8), with and without the repair of
invalid initial embeddings (Appendix C).

The bunny (pymeshlab's, isotropically remeshed to ``--faces``) gets one layout of about
``--patches`` patches, computed on the clean surface: a coarse QuadriFlow mesh (the default, as
in the paper's Figure 8) or the automatic layout (``--layout auto``, what the pipeline uses). For each noise level ``a`` the vertices
are displaced along their normals by ``U(-a, a)`` times the mean edge length
(:func:`layoutopt.surface.shapes.noisy`), the surface is normalized again, and the same cage (in
the surface file's coordinates) is projected onto it. Per level:

* **projection**: is the projected embedding valid? If so it is optimized (``--iterations``,
  default configuration otherwise): energy before and after, and whether the result is valid;
* **repair**: the repaired embedding (:func:`layoutopt.start.initial.initial_embedding`; when
  the projection is valid the repair is run anyway, marked "not needed", to show what it costs)
  is checked and optimized the same way.

Both are optimized as the pipeline does, from :func:`layoutopt.optimize.start.optimizer_start`:
a start the optimizer cannot work from is begun on a smoothed copy of the surface (the table
shows the given start's energy, then ``smoothed start``, the energy it starts from and ends at).

Writes ``noise.json`` and, per level and start, ``before.png`` / ``after.png`` into ``--out``,
and prints the table. Slow (minutes): not part of the test suite.

Usage::

    python -m evaluation.noise --out DIR [--faces 6000] [--patches 150] [--levels 0,0.25,0.5,1]
        [--layout quadriflow|auto] [--iterations 150] [--seed 0] [--threads 1] [--no-pictures]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.errors import LayoutoptError
from layoutopt.files import atomic_write_json
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.optimize.run import render
from layoutopt.optimize.start import optimizer_start
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.cage import FILE_FRAME, Cage
from layoutopt.start.initial import initial_embedding, repaired, thin_spacing
from layoutopt.start.methods import make_layout
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.shapes import builtin, noisy
from layoutopt.threads import set_threads


def optimized(emb: Embedding, config: OptimizerConfig, folder: Path | None, layout=None) -> dict:
    """Optimize a valid embedding as the pipeline does (from
    :func:`~layoutopt.optimize.start.optimizer_start`, which starts on a smoothed copy when the
    optimizer cannot work from ``emb``); energies, validity and time, pictures into ``folder``
    (``refused`` instead when the optimizer refuses the start, e.g. a non-finite energy;
    ``crashed`` says why a run stopped with an exception, the energies are its last iterate's;
    ``energy_given`` is ``emb``'s energy, ``smoothed`` whether the start was made on the
    smoothed copy, ``start_note`` the start's one-line notice)."""
    t0 = time.perf_counter()
    begun = optimizer_start(emb, config, layout)
    given = begun.energy_given if math.isfinite(begun.energy_given) else None  # JSON: no inf
    info = {"smoothed": begun.smoothed, "energy_given": given}
    info["start_note"] = begun.note
    emb = begun.embedding
    try:  # the start's probe, when it passed, is the run's first iterations
        opt = begun.begin(config)
    except LayoutoptError as exc:
        return {"refused": str(exc), "nodes_before": emb.layout.num_nodes, **info}
    except ArithmeticError as exc:  # the energy kernels divide by zero on degenerate faces
        return {
            "refused": f"{type(exc).__name__}: {exc}",
            "nodes_before": emb.layout.num_nodes,
            **info,
        }
    start = begun.evaluation if begun.evaluation is not None else opt.last.evaluation
    e0 = start.energy
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        render(emb, folder / "before.png", start.overlay)
    crash = ""
    try:
        opt.run()
    except Exception as exc:  # recorded, not hidden: the table shows it
        crash = f"{type(exc).__name__} at iteration {opt.schedule.iteration}: {exc}"
    if folder is not None:
        render(opt.result.embedding, folder / "after.png", opt.result.evaluation.overlay)
    e1 = opt.result.evaluation.energy
    return {
        "crashed": crash,
        "energy_before": e0,
        "energy_after": e1,
        "drop_pct": 100.0 * (e0 - e1) / e0,
        "valid_after": bool(build_overlay(opt.result.embedding).is_valid),
        "iterations": len(opt.history),
        "seconds": time.perf_counter() - t0,
        "nodes_before": emb.layout.num_nodes,
        **info,
    }


def level_row(
    V, F, cage, level: float, seed: int, config: OptimizerConfig, out: Path | None
) -> dict:
    """One noise level: the projection and the repair, each checked and optimized."""
    Vn, Fn = (V, F) if level == 0 else noisy(V, F, level, seed)
    mesh = TriMesh(Vn, Fn, name=f"bunny, noise {level}").normalized()
    _, emb = embed_cage(mesh, *cage, transform=True)  # the cage is in the file's coordinates
    made = Cage(cage[0], cage[1], FILE_FRAME)  # for the start on a smoothed copy

    def folder(name: str) -> Path | None:
        return None if out is None else out / f"noise_{level:g}" / name

    start = initial_embedding(mesh, emb, config.sample_spacing, config.segments_per_arc)
    row = {"noise": level, "faces": mesh.num_faces, "projection_valid": start.projected_valid}
    row["projection_reason"] = start.projected_reason
    row["projection"] = (
        optimized(emb, config, folder("projection"), made) if start.projected_valid else None
    )
    # the repair, also where the projection needs none (then forced, to compare)
    t0 = time.perf_counter()
    try:
        rep = (
            start.embedding
            if start.repaired
            else repaired(emb, thin_spacing(emb, config.sample_spacing, config.segments_per_arc))
        )
        error = ""
    except LayoutoptError as exc:
        rep, error = None, str(exc)
    row["repair"] = {
        "needed": not start.projected_valid,
        "valid": rep is not None and bool(build_overlay(rep).is_valid),
        "error": error,
        "seconds": time.perf_counter() - t0,
    }
    if row["repair"]["valid"]:
        row["repair"].update(optimized(rep, config, folder("repair"), made))
    return row


def table(rows: list[dict]) -> str:
    head = ("noise", "projection", "E before -> after (drop)", "valid after", "repair",
            "E before -> after (drop)", "valid after")  # fmt: skip

    def run(r):
        if r is not None and "refused" in r:
            return f"refused: {r['refused']}", "-"
        if r is None or "energy_before" not in r:
            return "-", "-"
        e = f"{r['energy_before']:.4g} -> {r['energy_after']:.4g} ({r['drop_pct']:.1f}%)"
        if r.get("smoothed"):
            given = "inf" if r["energy_given"] is None else f"{r['energy_given']:.4g}"
            e = f"{given}, smoothed start {e}"
        if r.get("crashed"):
            e += f" CRASHED ({r['crashed'].split(':')[0]})"
        return e, "yes" if r["valid_after"] else "NO"

    lines = []
    for row in rows:
        rep = row["repair"]
        state = ("needed" if rep["needed"] else "not needed") + (
            ", valid" if rep["valid"] else f", FAILED: {rep['error']}"
        )
        lines.append(
            (
                f"{row['noise']:g}",
                "valid" if row["projection_valid"] else "INVALID",
                *run(row["projection"]),
                state,
                *run(rep),
            )
        )
    widths = [max(len(str(x)) for x in col) for col in zip(head, *lines)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join(
        [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
        + [fmt.format(*r) for r in lines]
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--levels", default="0,0.25,0.5,1")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--layout", choices=("quadriflow", "auto"), default="quadriflow")
    ap.add_argument("--seed", type=int, default=0, help="noise and layout seed")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--no-pictures", action="store_true")
    args = ap.parse_args(argv)
    set_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    V, F = builtin("bunny", faces=args.faces)
    clean = TriMesh(V, F, name="bunny").normalized()
    made = make_layout(clean, args.layout, patches=args.patches, seed=args.seed)
    polys = made.polygons
    cage = (made.in_frame(FILE_FRAME), polys)
    config = OptimizerConfig(iterations=args.iterations)
    rows = []
    for level in (float(x) for x in args.levels.split(",")):
        print(f"noise {level:g} ...", flush=True)
        rows.append(
            level_row(V, F, cage, level, args.seed, config, None if args.no_pictures else args.out)
        )
    result = {
        "rows": rows,
        "faces": args.faces,
        "layout": args.layout,
        "patches": len(polys),
        "iterations": args.iterations,
        "threads": args.threads,
        "load_average": list(os.getloadavg()),
    }
    print(table(rows))
    atomic_write_json(args.out / "noise.json", result)
    print(
        f"bunny {args.faces} faces, {args.layout} layout of {len(polys)} patches, "
        f"{args.iterations} iterations cap, "
        f"{args.threads} thread(s), load average {os.getloadavg()[0]:.2f}; wrote {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
