"""Seconds per optimizer iteration on the bunny at two sizes, with the paper's Table 1 breakdown.

Cases (:func:`common.bunny_case`, QuadriFlow layouts resampled once at the optimizer's spacing so
that the measured iterations work on sampled arcs from the start):

* ``6k``: the bunny remeshed to about 6,000 faces, about 150 patches (paper, Table 1: bunny,
  6,000 faces, 148 patches, 16.0 s per iteration); target < 0.25 s per iteration;
* ``17k``: the bunny remeshed to about 17,000 faces, about 200 patches (Table 1's largest model,
  spot: 17,018 faces, 206 patches, 58.8 s per iteration); target < 1 s per iteration.

Each case runs :class:`~layoutopt.optimize.optimizer.Optimizer` with the default
:class:`~layoutopt.optimize.optimizer.OptimizerConfig` for ``--warmup`` iterations (numba kernels loaded,
caches warm), then measures ``--iterations`` more, which include the resamplings at iterations 5
and 20 of the schedule. Reported: the median and mean wall time of :meth:`Optimizer.step`, the
median of each part of the history's ``seconds`` (``embed``: node moves, geodesic updates,
resampling and overlays; ``eval``: energy forward; ``backprop``: gradient), each part's share of
the measured wall time (Table 1's percentages), step acceptance and backtracking, and the ratio
to the reference figures (C++, 12 cores, versus the cores here).

Usage::

    python benchmarks/bench_optimize.py [--cases 6k,17k] [--iterations 20] [--warmup 3]
        [--seed 0] [--threads 1] [--out benchmarks/results/bench_optimize.json]

``--threads`` sets torch's intra-op threads (default 1, see :func:`common.set_threads`; 0 keeps
torch's default).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import common

from layoutopt.optimize.history import summarize_history
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig

#: name -> (target faces, target patches, target seconds per iteration, Table 1 model).
CASES = {
    "6k": (6000, 150, 0.25, "bunny"),
    "17k": (17000, 200, 1.0, "spot"),
}


def measure(emb, iterations: int, warmup: int, config: OptimizerConfig) -> dict:
    """Run the optimizer on ``emb`` and summarize the measured iterations.

    Parameters
    ----------
    emb : Embedding
        A valid embedding.
    iterations : int
        Measured iterations.
    warmup : int
        Iterations run first and left out of the figures.
    config : OptimizerConfig
        Its ``iterations`` is replaced by ``warmup + iterations``.

    Returns
    -------
    dict
        :func:`~layoutopt.optimize.history.summarize_history` of the measured iterations, plus
        ``wall`` (:func:`common.summarize` of the iteration times), ``init_seconds``, the energy
        at the start and the end, and the records.
    """
    t0 = time.perf_counter()
    opt = Optimizer(emb, dataclasses.replace(config, iterations=warmup + iterations))
    init_s = time.perf_counter() - t0
    e_start = opt.current.energy
    opt.run(until_converged=False)
    records = opt.history[warmup:]
    r = summarize_history(opt.history, skip=warmup)
    r.update(
        wall=common.summarize([rec["seconds"]["total"] for rec in records]),
        warmup=warmup,
        init_seconds=init_s,
        energy_start=e_start,
        energy_end=opt.current.energy,
        history=records,
    )
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="6k,17k", help="comma-separated: " + ", ".join(CASES))
    ap.add_argument("--iterations", type=int, default=20, help="measured iterations per case")
    ap.add_argument("--warmup", type=int, default=3, help="iterations run before measuring")
    ap.add_argument("--seed", type=int, default=0, help="QuadriFlow seed")
    ap.add_argument(
        "--threads", type=int, default=1, help="torch threads (0: keep torch's default)"
    )
    ap.add_argument(
        "--w-align", type=float, default=None, help="alignment weight (default: the library's)"
    )
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_optimize.json")
    args = ap.parse_args()
    threads = common.set_threads(args.threads or None)
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        raise SystemExit(f"unknown case(s) {unknown}; choose from {list(CASES)}")

    config = OptimizerConfig()
    if args.w_align is not None:
        config = dataclasses.replace(
            config, weights=dataclasses.replace(config.weights, w_align=args.w_align)
        )
    results = {}
    for name in names:
        faces, patches, target, ref_name = CASES[name]
        case = common.bunny_case(faces, patches, OptimizerConfig().sample_spacing, args.seed)
        size = common.describe(case.embedding)
        print(
            f"[{name}] bunny {size['mesh_faces']} faces, {size['patches']} patches, "
            f"{size['nodes']} nodes (setup {sum(case.setup_seconds.values()):.1f} s); "
            f"running {args.warmup} + {args.iterations} iterations ...",
            flush=True,
        )
        r = measure(case.embedding, args.iterations, args.warmup, config)
        ref = common.REFERENCE[ref_name]
        r.update(
            size=size,
            setup_seconds=case.setup_seconds,
            target_s=target,
            meets_target=bool(r["wall"]["median"] < target),
            reference=dict(ref, model=ref_name),
            speedup_vs_reference=ref["s_per_iter"] / r["wall"]["median"],
        )
        results[name] = r

    out = {"cases": results, "torch_threads": threads, "machine": common.machine()}
    common.write_json(args.out, out)

    rows = []
    for name, r in results.items():
        ref, p, s = r["reference"], r["parts_median"], r["shares"]
        rows.append(
            (
                f"{name}: ours",
                r["size"]["mesh_faces"],
                r["size"]["patches"],
                f"{r['wall']['median']:.3f}",
                f"{r['wall_mean']:.3f}",
                f"{p['embed']:.3f} / {p['eval']:.3f} / {p['backprop']:.3f}",
                f"{s['embed']:.1f} / {s['eval']:.1f} / {s['backprop']:.1f}",
                f"{r['accepted']}/{r['iterations']}, {r['retries']}",
            )
        )
        rows.append(
            (
                f"{name}: paper ({ref['model']}, 12 cores)",
                ref["faces"],
                ref["patches"],
                f"{ref['s_per_iter']:.1f}",
                "",
                "",
                f"{ref['embed_pct']:.1f} / {ref['eval_pct']:.1f} / {ref['backprop_pct']:.1f}",
                "",
            )
        )
    header = (
        "case",
        "faces",
        "patches",
        "median s/it",
        "mean s/it",
        "median embed / eval / bp (s)",
        "share embed / eval / bp (%)",
        "accepted, retries",
    )
    print(common.table(rows, header))
    for name, r in results.items():
        verdict = "meets" if r["meets_target"] else "MISSES"
        print(
            f"[{name}] {r['wall']['median']:.3f} s per iteration {verdict} the "
            f"{r['target_s']} s target; {r['speedup_vs_reference']:.0f} x faster than the "
            f"reference's {r['reference']['s_per_iter']} s on {r['reference']['model']} "
            f"(12 cores vs {out['machine']['cpus']} here); resampled at {r['resampled_at']}; "
            f"energy {r['energy_start']:.6g} -> {r['energy_end']:.6g}"
        )
    print(
        f"load average {out['machine']['load_average'][0]:.2f} on {out['machine']['cpus']} "
        f"cores, {threads} torch thread(s); wrote {args.out}"
    )


if __name__ == "__main__":
    main()
