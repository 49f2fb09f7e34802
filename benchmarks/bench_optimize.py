"""Seconds per optimizer iteration on the bunny at two sizes, against one sparse factorization of
the same system, alone and with other runs in parallel.

Cases (:func:`common.bunny_case`, QuadriFlow layouts resampled once at the optimizer's spacing so
that the measured iterations work on sampled arcs from the start):

* ``6k``: the bunny remeshed to about 6,000 faces, about 150 patches (paper, Table 1: bunny,
  6,000 faces, 148 patches, 16.0 s per iteration); target 0.03 s per iteration;
* ``17k``: the bunny remeshed to about 17,000 faces, about 200 patches (Table 1's largest model,
  spot: 17,018 faces, 206 patches, 58.8 s per iteration); target 0.08 s per iteration.

Each case runs :class:`~layoutopt.optimize.optimizer.Optimizer` with the default
:class:`~layoutopt.optimize.optimizer.OptimizerConfig` for ``--warmup`` iterations (numba kernels
loaded, caches warm), then measures ``--iterations`` more (with the default schedule they include
the resampling at iteration 5 or 25). Reported: the median and mean wall time of
:meth:`Optimizer.step`, the median of each part of the history's ``seconds`` (``embed``: node
moves, geodesic updates, resampling and overlays; ``eval``: energy forward; ``backprop``:
gradient), each part's share of the measured wall time (Table 1's percentages), step acceptance
and backtracking, the median time of one SuperLU factorization of the interior Laplacian of the
last iterate's overlay (the natural floor of an iteration) and the ratio of the two.

``--parallel N`` then starts ``N`` copies of the same measurement at once, each in its own
process pinned to one thread (what ``snakemake --cores N`` does with ``N`` shapes), waits until
all have built their case, lets them measure together and prints every copy's median beside the
figure measured alone.

Usage::

    python benchmarks/bench_optimize.py [--cases 6k,17k] [--iterations 20] [--warmup 3]
        [--seed 0] [--threads 1] [--parallel 0] [--out benchmarks/results/bench_optimize.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import common
import numpy as np

from layoutopt.optimize.history import summarize_history
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.threads import set_threads

#: name -> (target faces, target patches, target seconds per iteration, Table 1 model).
CASES = {
    "6k": (6000, 150, 0.03, "bunny"),
    "17k": (17000, 200, 0.08, "spot"),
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
        ``wall`` (:func:`common.summarize` of the iteration times), ``cpu`` (the same for the
        process's CPU time, which other processes on a shared machine disturb less), ``init_seconds``, the energy
        at the start and the end, the records, and ``factorization`` (:func:`common.
        time_factorization` of the last iterate) with ``ratio``, the median iteration over the
        median factorization.
    """
    t0 = time.perf_counter()
    opt = Optimizer(emb, dataclasses.replace(config, iterations=warmup + iterations))
    init_s = time.perf_counter() - t0
    e_start = opt.last.evaluation.energy
    cpu = [time.process_time()]
    opt.run(until_converged=False, callback=lambda rec: cpu.append(time.process_time()))
    records = opt.history[warmup:]
    r = summarize_history(opt.history, skip=warmup)
    r.update(
        wall=common.summarize([rec["seconds"]["total"] for rec in records]),
        cpu=common.summarize(list(np.diff(cpu)[warmup:])),
        warmup=warmup,
        init_seconds=init_s,
        energy_start=e_start,
        energy_end=opt.last.evaluation.energy,
        history=records,
    )
    floor, system = common.time_factorization(
        opt.last.embedding, build_overlay(opt.last.embedding), 15
    )
    r.update(
        factorization=floor,
        system=system,
        ratio=r["wall"]["median"] / floor["factorize"]["median"],
    )
    return r


def wait_for_all(barrier: Path, me: int, total: int, timeout: float = 600.0) -> None:
    """Mark worker ``me`` ready in the folder ``barrier`` and wait until ``total`` are."""
    (barrier / f"ready_{me}").touch()
    t0 = time.perf_counter()
    while len(list(barrier.glob("ready_*"))) < total:
        if time.perf_counter() - t0 > timeout:
            raise SystemExit(f"worker {me}: the other workers did not get ready in {timeout} s")
        time.sleep(0.05)


def run_parallel(args: argparse.Namespace, copies: int) -> list[dict]:
    """Run ``copies`` workers of this script at once, each on one thread; their case results."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        env.update(OPENBLAS_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
        base = [sys.executable, __file__, "--cases", args.cases, "--threads", "1"]
        base += ["--iterations", str(args.iterations), "--warmup", str(args.warmup)]
        base += ["--seed", str(args.seed), "--barrier", str(tmp), "--workers", str(copies)]
        if args.w_align is not None:
            base += ["--w-align", str(args.w_align)]
        procs = [
            subprocess.Popen(
                [*base, "--worker", str(i), "--out", str(tmp / f"w{i}.json")],
                env=env,
                stdout=subprocess.DEVNULL,
            )
            for i in range(copies)
        ]
        codes = [p.wait() for p in procs]
        if any(codes):
            raise SystemExit(f"parallel workers failed with exit codes {codes}")
        return [json.loads((tmp / f"w{i}.json").read_text()) for i in range(copies)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="6k,17k", help="comma-separated: " + ", ".join(CASES))
    ap.add_argument("--iterations", type=int, default=20, help="measured iterations per case")
    ap.add_argument("--warmup", type=int, default=3, help="iterations run before measuring")
    ap.add_argument("--seed", type=int, default=0, help="QuadriFlow seed")
    ap.add_argument("--threads", type=int, default=1, help="threads for torch, numba and BLAS")
    ap.add_argument("--parallel", type=int, default=0, help="then measure this many copies at once")
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--barrier", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument(
        "--w-align", type=float, default=None, help="alignment weight (default: the library's)"
    )
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_optimize.json")
    args = ap.parse_args()
    threads = set_threads(args.threads)["torch"]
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
        if args.worker is not None:
            (args.barrier / name).mkdir(exist_ok=True)
            wait_for_all(args.barrier / name, args.worker, args.workers)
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
    if args.worker is not None:
        common.write_json(args.out, out)
        return
    if args.parallel > 0:
        load_before = os.getloadavg()[0]
        out["parallel"] = {
            "copies": args.parallel,
            "load_average_before": load_before,
            "workers": run_parallel(args, args.parallel),
        }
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
        f = r["factorization"]["factorize"]["median"]
        print(
            f"[{name}] one factorization of the same system ({r['system']['n']} unknowns, "
            f"{r['system']['nnz']} nonzeros): {f:.4f} s; iteration / factorization = "
            f"{r['ratio']:.1f}; CPU time per iteration: median {r['cpu']['median']:.3f} s"
        )
        if "parallel" in out:
            others = [w["cases"][name] for w in out["parallel"]["workers"]]
            meds = " / ".join(
                f"{w['wall']['median']:.3f} (cpu {w['cpu']['median']:.3f})" for w in others
            )
            ratios = " / ".join(f"{w['ratio']:.1f}" for w in others)
            loads = " / ".join(
                f"{w['machine']['load_average'][0]:.2f}" for w in out["parallel"]["workers"]
            )
            print(
                f"[{name}] {len(others)} copies at once, 1 thread each: median {meds} s per "
                f"iteration (alone {r['wall']['median']:.3f}); iteration / factorization "
                f"{ratios}; load average at their end {loads}"
            )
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
