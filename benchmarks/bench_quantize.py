"""Chord integers by the integer program and the quantized stage on the 6k bunny: their times.

The embedding is ``--embedding`` on ``--mesh`` (e.g. the pipeline's
``results/bunny/optimized/optimized.json`` and ``results/bunny/mesh.obj``), or without them
:mod:`common`'s case (pymeshlab's bunny remeshed to ``--faces`` faces, a QuadriFlow layout of
about ``--patches`` patches) after ``--iterations`` optimizer iterations. The script reports

* **integer program**: median wall time of
  :func:`~layoutopt.quads.sizes.sizes_fitted_to_quad_count` at ``--quads`` (program and local
  search), and the count it lands on;
* **quantized stage**: wall time of :func:`~layoutopt.quads.quantize.quantized_stage`
  (``--stage-iterations``, ``--cell``, ``--blend``), per iteration, and its energies.

Usage::

    python benchmarks/bench_quantize.py [--mesh M.obj --embedding E.json] [--faces 6000]
        [--patches 150] [--iterations 40] [--quads 3000] [--stage-iterations 60]
        [--cell patch] [--blend 0.5] [--repeats 5] [--out benchmarks/results/quantize.json]
"""

from __future__ import annotations

import argparse
import time

from common import RESULTS, bunny_case, machine, set_threads, table, timed, write_json

from layoutopt.embedding.embedding import load_layout
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.quads.quantize import quantized_stage
from layoutopt.quads.sizes import embedded_arc_lengths, sizes_fitted_to_quad_count
from layoutopt.surface.mesh import load_mesh


def embedding_of(args: argparse.Namespace):
    """The embedding to quantize and a description of where it came from."""
    if args.embedding:
        mesh = load_mesh(args.mesh)
        _, emb = load_layout(args.embedding, mesh)
        return emb, {"mesh": args.mesh, "embedding": args.embedding}
    case = bunny_case(args.faces, args.patches)
    opt = Optimizer(case.embedding, OptimizerConfig(iterations=args.iterations))
    opt.run()
    return opt.result.embedding, {
        "faces": args.faces,
        "patches": args.patches,
        "iterations": args.iterations,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mesh")
    ap.add_argument("--embedding")
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--quads", type=int, default=3000)
    ap.add_argument("--stage-iterations", type=int, default=60)
    ap.add_argument("--cell", default="patch")
    ap.add_argument("--blend", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(RESULTS / "quantize.json"))
    args = ap.parse_args()
    if bool(args.mesh) != bool(args.embedding):
        ap.error("--mesh and --embedding go together")
    threads = set_threads(1)
    emb, source = embedding_of(args)
    lengths = embedded_arc_lengths(emb)
    ip, sizes = timed(
        lambda: sizes_fitted_to_quad_count(emb.layout, lengths, args.quads), args.repeats
    )
    # CPU time beside wall time: at one thread they agree on a quiet machine, and on a loaded
    # one the CPU time is the figure that does not count the other processes' turns.
    t0, c0 = time.perf_counter(), time.process_time()
    stage = quantized_stage(emb, sizes, args.stage_iterations, args.cell, args.blend)
    stage_s, stage_cpu = time.perf_counter() - t0, time.process_time() - c0
    result = {
        "machine": machine(),
        "threads": threads,
        "source": source,
        "patches": emb.layout.num_patches,
        "chords": sizes.num_chords,
        "integer_program": {"seconds": ip, "target": args.quads, "quads": sizes.num_quads},
        "quantized_stage": {
            **stage.report(),
            "seconds": stage_s,
            "cpu_seconds": stage_cpu,
            "seconds_per_iteration": stage_s / max(stage.iterations, 1),
        },
        "total_seconds": ip["median"] + stage_s,
    }
    write_json(args.out, result)
    print(
        table(
            [
                ("integer program (median)", f"{ip['median']:.3f} s", f"{sizes.num_quads} quads"),
                (
                    f"quantized stage ({stage.iterations} it.)",
                    f"{stage_s:.2f} s ({stage_cpu:.2f} s CPU)",
                    f"E {stage.energy_before:.4g} -> {stage.energy_after:.4g}",
                ),
                ("both", f"{result['total_seconds']:.2f} s", ""),
            ],
            ("step", "time", ""),
        )
    )


if __name__ == "__main__":
    main()
