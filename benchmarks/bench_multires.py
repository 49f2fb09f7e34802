"""Coarse-to-fine against fine-only optimization: wall time to reach the fine-only run's energy.

Case: pymeshlab's bunny remeshed to about 17,000 faces with a QuadriFlow layout of about 150
patches (:func:`common.bunny_case`, the initial embedding without samples). Two runs from the same
start, each timed from its first line (remeshing, transfers, direction fields, optimizer
set-up and every iteration included):

* **fine only**: :class:`~layoutopt.optimize.optimizer.Optimizer` on the 17k mesh with the default
  configuration (``--iterations`` cap, stopping at convergence);
* **coarse to fine**: :func:`~layoutopt.optimize.multires.coarse_to_fine` with one coarse level of
  ``--coarse-faces`` (``--iterations`` cap there, stopping at convergence), then
  ``--refine-iterations`` on the 17k mesh.

The target is the fine-only run's final energy plus 1%; each run's time to target is the wall
time at the end of its first iteration on the 17k mesh whose energy is at or below it (coarse
levels' energies are on another mesh and do not count). Issue 13 asks for coarse to fine at least
2 x faster. Runs are deterministic for a thread count, so ``--repeats`` (alternating the two
runs) changes only the timings: medians are quoted, with the ratio per repeat and the CPU
times, which a changing load on the shared machine disturbs less than wall times.

Usage::

    python benchmarks/bench_multires.py [--faces 17000] [--patches 150] [--coarse-faces 2500]
        [--iterations 300] [--refine-iterations 60] [--repeats 3] [--threads 1]
        [--out benchmarks/results/bench_multires.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import common
import numpy as np

from layoutopt.optimize.multires import coarse_to_fine
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig

#: Relative slack over the fine-only run's final energy that counts as reaching it.
SLACK = 0.01


class Tracer:
    """Callback recording per iteration ``(wall s, level, energy, CPU s)`` since it was made."""

    def __init__(self):
        self.trace: list[tuple] = []
        self.t0, self.c0 = time.perf_counter(), time.process_time()

    def __call__(self, r: dict) -> None:
        wall = time.perf_counter() - self.t0
        self.trace.append((wall, r["level"], r["energy"], time.process_time() - self.c0))


def fine_only(emb, config: OptimizerConfig) -> dict:
    """One fine-only run, traced."""
    tick = Tracer()
    opt = Optimizer(emb, config)
    opt.run(callback=tick)
    return {
        "trace": tick.trace,
        "final": opt.last.evaluation.energy,
        "iterations": len(opt.history),
    }


def coarse_then_fine(emb, config: OptimizerConfig) -> dict:
    """One coarse-to-fine run, traced; also the coarse mesh's size."""
    faces = []
    tick = Tracer()
    opt = coarse_to_fine(
        emb, config, callback=tick, on_level=lambda k, m: faces.append(m.num_faces)
    )
    t_transfer = time.perf_counter() - tick.t0
    opt.run(callback=tick)
    trace, fine_level = tick.trace, len(config.levels)
    return {
        "trace": trace,
        "final": opt.last.evaluation.energy,
        "iterations": {
            "coarse": sum(1 for x in trace if x[1] < fine_level),
            "fine": sum(1 for x in trace if x[1] == fine_level),
        },
        "coarse_faces": faces,
        "seconds_until_refinement": t_transfer,
    }


def time_to(trace: list, level: int, target: float, cpu: bool = False) -> float | None:
    """Wall (or CPU) time of the first record on ``level`` with energy <= ``target`` (None:
    never)."""
    return next((c if cpu else t for t, lv, e, c in trace if lv == level and e <= target), None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=17000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--coarse-faces", type=int, default=2500)
    ap.add_argument("--iterations", type=int, default=300, help="cap per level (fine only: total)")
    ap.add_argument("--refine-iterations", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0, help="QuadriFlow seed")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (0: torch's default)")
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_multires.json")
    args = ap.parse_args()
    threads = common.set_threads(args.threads or None)
    case = common.bunny_case(args.faces, args.patches, seed=args.seed)
    emb = case.initial
    size = common.describe(emb)
    print(
        f"bunny {size['mesh_faces']} faces, {size['patches']} patches, {size['nodes']} nodes; "
        f"coarse level {args.coarse_faces} faces; {args.repeats} repeat(s)",
        flush=True,
    )
    fine_cfg = OptimizerConfig(iterations=args.iterations)
    c2f_cfg = dataclasses.replace(
        fine_cfg, levels=(args.coarse_faces,), refine_iterations=args.refine_iterations
    )
    runs = {"fine_only": [], "coarse_to_fine": []}
    for _ in range(args.repeats):
        runs["fine_only"].append(fine_only(emb, fine_cfg))
        print(f"  fine only: {runs['fine_only'][-1]['trace'][-1][0]:.1f} s", flush=True)
        runs["coarse_to_fine"].append(coarse_then_fine(emb, c2f_cfg))
        print(f"  coarse to fine: {runs['coarse_to_fine'][-1]['trace'][-1][0]:.1f} s", flush=True)
    target = (1 + SLACK) * runs["fine_only"][0]["final"]
    seconds, med = {}, {}
    for clock in ("wall", "cpu"):
        f = [time_to(r["trace"], 0, target, clock == "cpu") for r in runs["fine_only"]]
        c = [time_to(r["trace"], 1, target, clock == "cpu") for r in runs["coarse_to_fine"]]
        seconds[clock] = {"fine_only": f, "coarse_to_fine": c}
        med[clock] = {
            "fine_only": float(np.median(f)),
            "coarse_to_fine": float(np.median(c)) if None not in c else None,
        }
    speedup = {
        clock: m["fine_only"] / m["coarse_to_fine"] if m["coarse_to_fine"] else None
        for clock, m in med.items()
    }
    # repeats alternate the two runs, so a load change hits a pair less than the medians
    pair = [
        f / c if c else None
        for f, c in zip(seconds["wall"]["fine_only"], seconds["wall"]["coarse_to_fine"])
    ]
    c2f = runs["coarse_to_fine"][0]
    out = {
        "size": size,
        "config": {
            "fine_only": dataclasses.asdict(fine_cfg),
            "coarse_to_fine": dataclasses.asdict(c2f_cfg),
        },
        "target_energy": target,
        "fine_only_final": runs["fine_only"][0]["final"],
        "coarse_to_fine_final": c2f["final"],
        "seconds_to_target": seconds,
        "median_seconds_to_target": med,
        "speedup": speedup,
        "speedup_per_repeat": pair,
        "meets_2x": bool(speedup["wall"] is not None and speedup["wall"] >= 2.0),
        "runs": runs,
        "torch_threads": threads,
        "machine": common.machine(),
    }
    common.write_json(args.out, out)
    f0 = runs["fine_only"][0]
    rows = [
        (
            "fine only",
            size["mesh_faces"],
            f0["iterations"],
            f"{f0['trace'][-1][0]:.1f}",
            f"{f0['final']:.5g}",
            f"{med['wall']['fine_only']:.1f}",
            f"{med['cpu']['fine_only']:.1f}",
        ),
        (
            "coarse to fine",
            f"{c2f['coarse_faces'][0]} -> {size['mesh_faces']}",
            f"{c2f['iterations']['coarse']} + {c2f['iterations']['fine']}",
            f"{c2f['trace'][-1][0]:.1f}",
            f"{c2f['final']:.5g}",
            *(
                "not reached"
                if med[k]["coarse_to_fine"] is None
                else f"{med[k]['coarse_to_fine']:.1f}"
                for k in ("wall", "cpu")
            ),
        ),
    ]
    header = ("run", "faces", "iterations", "total s", "final energy",
              f"wall s to {target:.5g}", "CPU s to it")  # fmt: skip
    print(common.table(rows, header))
    verdict = "not reached" if speedup["wall"] is None else f"{speedup['wall']:.2f} x"
    cpu = "not reached" if speedup["cpu"] is None else f"{speedup['cpu']:.2f} x"
    pairs = ", ".join("-" if p is None else f"{p:.2f}" for p in pair)
    print(
        f"coarse to fine reaches the fine-only energy (+{SLACK:.0%}) {verdict} faster in wall "
        f"time (medians; per repeat {pairs}), {cpu} in CPU time "
        f"{'(meets' if out['meets_2x'] else '(misses'} the 2 x target); load average "
        f"{out['machine']['load_average'][0]:.2f} on {out['machine']['cpus']} cores, "
        f"{threads} torch thread(s); wrote {args.out}"
    )


if __name__ == "__main__":
    main()
