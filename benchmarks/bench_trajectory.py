"""The energy trajectory of the default optimizer on the 6k bunny, to compare two versions of the
code: a performance change must leave it the same up to round-off.

Runs :class:`~layoutopt.optimize.optimizer.Optimizer` with the default
:class:`~layoutopt.optimize.optimizer.OptimizerConfig` for ``--iterations`` iterations (no
convergence stop) on :func:`common.bunny_case` and writes every iteration's energy, terms,
acceptance and node count to ``--out``. With ``--compare OTHER.json`` (the same run of another
version of the code) it prints the largest relative energy difference per iteration and overall.

The case takes a minute to build (remeshing, QuadriFlow); ``--case FOLDER`` stores it there on the
first run (mesh and embedding, in the formats of :mod:`layoutopt.io`) and reads it back on later
runs, so that two versions of the code start from the same bits.

Usage::

    python benchmarks/bench_trajectory.py [--iterations 100] [--threads 1] [--case FOLDER]
        [--out benchmarks/results/bench_trajectory.json] [--compare OTHER.json]

Run it from the checkout whose ``layoutopt`` is to be measured (``PYTHONPATH=.``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import common
import numpy as np

from layoutopt import TriMesh
from layoutopt.embedding.embedding import Embedding
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.threads import set_threads


def load_case(folder: Path | None) -> Embedding:
    """The 6k bunny case, built or read from ``folder`` (written there when missing)."""
    if folder is not None and (folder / "embedding.json").exists():
        z = np.load(folder / "mesh.npz")
        mesh = TriMesh(z["V"], z["F"])
        return Embedding.from_dict(json.loads((folder / "embedding.json").read_text()), mesh)
    case = common.bunny_case(6000, 150, OptimizerConfig().sample_spacing, 0)
    if folder is None:
        return case.embedding
    folder.mkdir(parents=True, exist_ok=True)
    np.savez(folder / "mesh.npz", V=case.mesh.V, F=case.mesh.F)
    (folder / "embedding.json").write_text(json.dumps(case.embedding.to_dict()))
    return load_case(folder)  # the same bits as every later run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--case", type=Path, default=None, help="folder to keep the built case in")
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_trajectory.json")
    ap.add_argument("--compare", type=Path, default=None, help="another run's --out")
    args = ap.parse_args()
    set_threads(args.threads)
    emb = load_case(args.case)
    config = dataclasses.replace(OptimizerConfig(), iterations=args.iterations)
    t0 = time.process_time()
    opt = Optimizer(emb, config)
    start = opt.last.evaluation.energy
    opt.run(until_converged=False)
    cpu = time.process_time() - t0
    records = [
        {k: r[k] for k in ("iteration", "energy", "terms", "accepted", "retries", "nodes")}
        for r in opt.history
    ]
    out = {
        "start_energy": start,
        "records": records,
        "cpu_seconds": cpu,
        "threads": args.threads,
        "machine": common.machine(),
    }
    common.write_json(args.out, out)
    print(
        f"{len(records)} iterations, energy {records[0]['energy']:.10g} -> "
        f"{records[-1]['energy']:.10g}, {cpu:.1f} s CPU; wrote {args.out}"
    )
    if args.compare is not None:
        other = json.loads(args.compare.read_text())["records"]
        n = min(len(other), len(records))
        a = np.array([r["energy"] for r in records[:n]])
        b = np.array([r["energy"] for r in other[:n]])
        rel = np.abs(a - b) / np.abs(b)
        same_steps = all(
            (r["accepted"], r["retries"], r["nodes"]) == (o["accepted"], o["retries"], o["nodes"])
            for r, o in zip(records[:n], other[:n])
        )
        worst = int(np.argmax(rel))
        print(
            f"largest relative energy difference over {n} iterations: {rel.max():.3e} "
            f"(iteration {worst}: {a[worst]:.17g} vs {b[worst]:.17g}); bitwise equal "
            f"iterations: {int((a == b).sum())}; same acceptance, retries and node counts: "
            f"{same_steps}"
        )
        for k in (0, 9, 24, 49, n - 1):
            if k < n:
                print(f"  iteration {k}: relative difference {rel[k]:.3e}")


if __name__ == "__main__":
    main()
