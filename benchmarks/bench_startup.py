"""Time to the first optimizer iteration in a fresh process, phase by phase.

What ``layoutopt optimize`` does before its first iteration, measured in a new Python process
each time (so imports and numba's kernel loading count, as they do for a user):

* ``import``: ``layoutopt`` and what the optimization needs (numpy, scipy, torch, numba);
* ``threads``: :func:`layoutopt.threads.set_threads`;
* ``mesh``: :func:`~layoutopt.surface.mesh.load_mesh` of the OBJ (parse, validate, normalize);
* ``layout``: :func:`~layoutopt.embedding.embedding.load_layout` of the cage OBJ (projection and
  initial sleeves) and the shortening of those sleeves into geodesics;
* ``objective``: the first evaluation (overlay, energy, gradient; :class:`Optimizer` does it);
* ``first step``: the first :meth:`Optimizer.step`.

Each phase reports its wall time, the process's CPU time (less sensitive to other processes on a
shared machine) and how much of it numba spent compiling kernels (numba's ``numba:compile``
events; loading a kernel from the cache is not compiling). Modes:

* ``warm`` (default): numba's on-disk cache as the project leaves it (run once before, so the
  kernels load from the cache);
* ``cold``: the package copied to a temporary folder, so its ``__pycache__`` holds no compiled
  kernels: every kernel compiles once (what the very first run after an install pays).

The inputs are the bunny remeshed to about 6,000 faces and a QuadriFlow cage of about 150
patches, written to a temporary folder first (outside the timed processes).

Usage::

    python benchmarks/bench_startup.py [--mode warm,cold] [--repeats 3] [--faces 6000]
        [--out benchmarks/results/bench_startup.json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import common

ROOT = Path(__file__).resolve().parents[1]

#: Runs in the fresh process: prints one JSON line with the phase timings.
CHILD = r"""
import json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from numba.core import event
compiling = event.TimingListener()
event.register("numba:compile", compiling)
from layoutopt.embedding.embedding import load_layout
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.surface.mesh import load_mesh
from layoutopt.threads import set_threads
mesh_path, cage_path = sys.argv[1], sys.argv[2]
marks = [("start", t0, c0, 0.0)]
def mark(name):
    numba_s = compiling.duration if compiling.done else 0.0
    marks.append((name, time.perf_counter(), time.process_time(), numba_s))
mark("import")
set_threads(1)
mark("threads")
mesh = load_mesh(mesh_path)
mark("mesh")
_, emb = load_layout(cage_path, mesh)
emb.paths
mark("layout")
opt = Optimizer(emb, OptimizerConfig())
mark("objective")
opt.step()
mark("first step")
out = {}
for (_, t_prev, c_prev, n_prev), (name, t, c, n) in zip(marks, marks[1:]):
    out[name] = {"seconds": t - t_prev, "cpu": c - c_prev, "numba": n - n_prev}
out["total"] = {"seconds": marks[-1][1] - t0, "cpu": marks[-1][2] - c0, "numba": marks[-1][3]}
print(json.dumps(out))
"""

PHASES = ("import", "threads", "mesh", "layout", "objective", "first step", "total")


def make_inputs(folder: Path, faces: int, patches: int) -> tuple[Path, Path]:
    """The bunny remeshed to about ``faces`` faces and a QuadriFlow cage, as OBJ files."""
    from layoutopt.io import write_mesh
    from layoutopt.layout.cage import save_cage
    from layoutopt.layout.init.quadriflow import quadriflow_cage
    from layoutopt.surface.shapes import builtin

    V, F = builtin("bunny", faces=faces)
    mesh, cage = folder / "bunny.obj", folder / "bunny_cage.obj"
    write_mesh(mesh, V, F)
    save_cage(cage, *quadriflow_cage(V, F, patches, seed=0, name="bunny"))
    return mesh, cage


def fresh_run(package_root: Path, mesh: Path, cage: Path) -> dict:
    """Phase timings of :data:`CHILD` in a new interpreter importing the package at
    ``package_root``, one thread everywhere."""
    env = dict(os.environ, PYTHONPATH=str(package_root))
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env[var] = "1"
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(mesh), str(cage)],
        env=env,
        cwd=package_root,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode:
        raise SystemExit(f"the timed process failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def cold_copy(folder: Path) -> Path:
    """A copy of the package without compiled files: numba finds no cached kernel in it."""
    dst = folder / "cold"
    shutil.copytree(
        ROOT / "layoutopt", dst / "layoutopt", ignore=shutil.ignore_patterns("__pycache__")
    )
    return dst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="warm,cold", help="comma-separated: warm, cold")
    ap.add_argument("--repeats", type=int, default=3, help="fresh processes per warm mode")
    ap.add_argument("--faces", type=int, default=6000, help="target face count of the bunny")
    ap.add_argument("--patches", type=int, default=150, help="target QuadriFlow patch count")
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_startup.json")
    args = ap.parse_args()
    modes = [m.strip() for m in args.mode.split(",") if m.strip()]
    if set(modes) - {"warm", "cold"}:
        raise SystemExit(f"unknown mode(s) in {modes}; choose from warm, cold")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        mesh, cage = make_inputs(tmp, args.faces, args.patches)
        if "warm" in modes:
            fresh_run(ROOT, mesh, cage)  # fills numba's cache if this checkout never ran
            runs = [fresh_run(ROOT, mesh, cage) for _ in range(args.repeats)]
            results["warm"] = {
                p: {
                    k: common.summarize([r[p][k] for r in runs])["median"]
                    for k in ("seconds", "cpu", "numba")
                }
                for p in PHASES
            }
        if "cold" in modes:
            results["cold"] = fresh_run(cold_copy(tmp), mesh, cage)
    machine = common.machine()
    common.write_json(args.out, {"modes": results, "faces": args.faces, "machine": machine})
    rows = [
        (
            phase,
            *(
                f"{results[m][phase]['seconds']:.2f} / {results[m][phase]['cpu']:.2f}"
                f" ({results[m][phase]['numba']:.2f})"
                for m in modes
            ),
        )
        for phase in PHASES
    ]
    header = ("phase", *(f"{m}: wall / cpu s (numba compiling s)" for m in modes))
    print(f"bunny, about {args.faces} faces, QuadriFlow cage; fresh process each, 1 thread")
    print(common.table(rows, header))
    if "warm" in modes:
        print(f"warm: medians of {args.repeats} processes (after one that fills the cache)")
    print(
        f"load average {machine['load_average'][0]:.2f} on {machine['cpus']} cores; "
        f"wrote {args.out}"
    )


if __name__ == "__main__":
    main()
