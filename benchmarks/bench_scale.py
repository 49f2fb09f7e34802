"""Issue 25 at 300,000 faces: seconds per fine iteration and its split at 1 and 2 threads, peak
memory, picture time, and the README's commands from ``layout`` to ``evaluate``.

Case (made once in ``--workdir``, reused when its files are there): pymeshlab's bundled bunny
subdivided twice and decimated to ``--faces`` faces (:func:`common.dense_bunny`), written as
``mesh.obj``; a QuadriFlow layout of ``--patches`` patches made on the bundled bunny, in the same
coordinates, as ``cage.obj``. Nothing is read from outside the repository.

Iterations: for each round and each thread count of ``--threads`` (alternated: 1, 2, 1, 2, ...),
a fresh process (``--worker``) pins its threads (:func:`layoutopt.threads.set_threads`), loads the
two files, solves the alignment field first as ``optimize`` does
(:func:`layoutopt.energy.objective.mesh_field`), embeds the cage
(:func:`layoutopt.initial_embedding`), resamples it once at the
optimizer's spacing (as ``bench_optimize.py`` does, so that every measured iteration works on
sampled arcs), runs ``--warmup`` iterations and measures ``--iterations`` more with the default
:class:`~layoutopt.OptimizerConfig`: wall and CPU seconds per iteration, the split of the history
(embedding / evaluation / backpropagation), then the two pictures ``optimize`` draws (patches
tinted: ``after.png``; the layout alone: ``initial.png``), each timed once. Its peak resident
memory is the kernel's (``os.wait4``'s ``ru_maxrss`` of that process), also taken after the set-up
(``setup_rss_mb``) and after the iterations (``iterations_rss_mb``) to tell the set-up's peak
from the iterations' and the pictures'. The energies of two rounds of
one thread count must be equal bit for bit (``reproducible``).

The machine is shared: the figures carry the load average, CPU seconds beside wall seconds
(at 1 thread the CPU time is what a quiet machine's wall time is), and the speed-up at 2 threads
is the median over rounds of the ratio of two adjacent runs' median wall times.

``--pipeline`` then runs the README's commands on ``mesh.obj`` as separate processes, each timed
(wall seconds, peak memory): ``layout`` (the default method, ``--patches``), ``optimize``
(``--pipeline-iterations``, ``--pipeline-threads``; its pictures included), ``quads``
(``--quads``) and ``evaluate``.

Targets (issue 25): <= 0.5 s per iteration at 1 thread, >= 1.6x faster at 2 threads, <= 1 GB
peak, <= 10 s per picture, the pipeline in <= 5 minutes.

Usage::

    python benchmarks/bench_scale.py [--faces 300000] [--patches 150] [--iterations 8]
        [--warmup 3] [--threads 1,2] [--rounds 2] [--workdir DIR] [--pipeline]
        [--pipeline-iterations 200] [--pipeline-threads 2] [--quads 3000]
        [--out benchmarks/results/bench_scale.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import common
import numpy as np

#: Issue 25's targets.
TARGETS = {
    "s_per_iteration_1_thread": 0.5,
    "speedup_2_threads": 1.6,
    "peak_mb": 1024.0,
    "s_per_picture": 10.0,
    "pipeline_s": 300.0,
}


def make_case(workdir: Path, faces: int, patches: int) -> dict:
    """Write ``mesh.obj`` and ``cage.obj`` into ``workdir`` unless both are there; their sizes."""
    mesh_path, cage_path = workdir / "mesh.obj", workdir / "cage.obj"
    info_path = workdir / "case.json"
    if mesh_path.exists() and cage_path.exists() and info_path.exists():
        info = json.loads(info_path.read_text())
        if info["faces_requested"] == faces and info["patches_requested"] == patches:
            return info
    import pymeshlab

    from layoutopt.io import write_obj
    from layoutopt.layout.init import quadriflow_cage
    from layoutopt.surface.shapes import bundled_bunny_path

    t0 = time.perf_counter()
    V, F = common.dense_bunny(faces)
    src = pymeshlab.MeshSet()
    src.load_new_mesh(bundled_bunny_path())
    Vb = src.current_mesh().vertex_matrix()
    Fb = src.current_mesh().face_matrix()
    Vc, polys = quadriflow_cage(Vb, Fb, patches, name="bunny")
    write_obj(mesh_path, V, F)
    write_obj(cage_path, Vc, polys)
    info = {
        "faces_requested": faces,
        "patches_requested": patches,
        "faces": len(F),
        "vertices": len(V),
        "patches": len(polys),
        "make_s": time.perf_counter() - t0,
    }
    info_path.write_text(json.dumps(info))
    return info


def rss_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def timed_cpu(fn) -> dict:
    """Wall and CPU seconds of one call of ``fn``."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return {"wall": time.perf_counter() - w, "cpu": time.process_time() - c}


def worker(a: argparse.Namespace) -> dict:
    """One measurement in this process (see the module docstring)."""
    from layoutopt import OptimizerConfig, initial_embedding, load_mesh
    from layoutopt.embedding.resample import layout_spacing, resample
    from layoutopt.energy.objective import mesh_field
    from layoutopt.optimize.history import summarize_history
    from layoutopt.optimize.optimizer import Optimizer
    from layoutopt.optimize.run import render
    from layoutopt.threads import set_threads

    threads = set_threads(a.threads)
    t0 = time.perf_counter()
    mesh = load_mesh(a.workdir / "mesh.obj")
    config = OptimizerConfig(iterations=a.warmup + a.iterations)
    mesh_field(mesh)  # first, as optimize solves it (layoutopt.optimize.run)
    start = initial_embedding(mesh, a.workdir / "cage.obj").valid_embedding()
    emb = resample(start, layout_spacing(start))
    opt = Optimizer(emb, config)
    setup_s = time.perf_counter() - t0
    setup_rss = rss_mb()
    wall, cpu = [time.perf_counter()], [time.process_time()]

    def tick(rec: dict) -> None:
        wall.append(time.perf_counter())
        cpu.append(time.process_time())

    opt.run(until_converged=False, callback=tick)
    iterations_rss = rss_mb()
    summary = summarize_history(opt.history, skip=a.warmup)
    last = opt.last
    with tempfile.TemporaryDirectory() as tmp:
        pictures = {
            "patches": timed_cpu(
                lambda: render(last.embedding, Path(tmp) / "a.png", last.evaluation.overlay)
            ),
            "layout": timed_cpu(lambda: render(last.embedding, Path(tmp) / "i.png")),
        }
    return {
        "threads": threads,
        "setup_s": setup_s,
        "setup_rss_mb": setup_rss,
        "iterations_rss_mb": iterations_rss,
        "size": common.describe(last.embedding),
        "overlay_faces": int(last.evaluation.overlay.num_faces),
        "wall": common.summarize(list(np.diff(wall)[a.warmup :])),
        "cpu": common.summarize(list(np.diff(cpu)[a.warmup :])),
        "parts_median": summary["parts_median"],
        "accepted": summary["accepted"],
        "retries": summary["retries"],
        "resampled_at": summary["resampled_at"],
        "energies": [rec["energy"] for rec in opt.history],
        "pictures": pictures,
        "rss_mb": rss_mb(),
        "load_average": list(os.getloadavg()),
    }


def run_measured(cmd: list[str], env: dict, log: Path | None = None) -> dict:
    """Run ``cmd``; its exit code, wall seconds and peak resident memory (MB, the kernel's)."""
    t0 = time.perf_counter()
    out = open(log, "w") if log is not None else subprocess.DEVNULL  # noqa: SIM115
    try:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(proc.pid, 0)
    finally:
        if log is not None:
            out.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {
        "returncode": proc.returncode,
        "wall_s": time.perf_counter() - t0,
        "peak_mb": usage.ru_maxrss / 1024.0,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "load_average": list(os.getloadavg()),
    }


def child_env(threads: int) -> dict:
    """The environment of a child process pinned to ``threads`` threads."""
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env[var] = str(threads)
    return env


def iterations(a: argparse.Namespace, counts: list[int]) -> dict:
    """The rounds of worker processes, alternating the thread counts; per count a summary."""
    runs = {t: [] for t in counts}
    for r in range(a.rounds):
        for t in counts:
            out, log = a.workdir / f"worker_{t}_{r}.json", a.workdir / f"worker_{t}_{r}.log"
            cmd = [sys.executable, __file__, "--worker", "--threads", str(t)]
            cmd += ["--workdir", str(a.workdir), "--iterations", str(a.iterations)]
            cmd += ["--warmup", str(a.warmup), "--out", str(out)]
            proc = run_measured(cmd, child_env(t), log)
            if proc["returncode"]:
                raise SystemExit(f"worker ({t} threads, round {r}) failed: see {log}")
            res = json.loads(out.read_text())
            res.update(peak_mb=proc["peak_mb"], process_wall_s=proc["wall_s"])
            runs[t].append(res)
            w, c = res["wall"]["median"], res["cpu"]["median"]
            p = res["parts_median"]
            print(
                f"round {r}, {t} thread(s): {w:.3f} s per iteration (CPU {c:.3f}; embed "
                f"{p['embed']:.3f} / eval {p['eval']:.3f} / backprop {p['backprop']:.3f}), peak "
                f"{res['peak_mb']:.0f} MB (after set-up {res['setup_rss_mb']:.0f}, after the "
                f"iterations {res['iterations_rss_mb']:.0f}), pictures "
                f"{res['pictures']['patches']['wall']:.1f} / {res['pictures']['layout']['wall']:.1f}"
                f" s; load {res['load_average'][0]:.1f}",
                flush=True,
            )
    summary = {}
    for t, rs in runs.items():
        summary[t] = {
            "s_per_iteration": float(np.median([x["wall"]["median"] for x in rs])),
            "cpu_per_iteration": float(np.median([x["cpu"]["median"] for x in rs])),
            "parts_median": {
                k: float(np.median([x["parts_median"][k] for x in rs]))
                for k in rs[0]["parts_median"]
            },
            "peak_mb": float(max(x["peak_mb"] for x in rs)),
            "setup_rss_mb": float(max(x["setup_rss_mb"] for x in rs)),
            "iterations_rss_mb": float(max(x["iterations_rss_mb"] for x in rs)),
            "picture_s": float(max(x["pictures"][k]["wall"] for x in rs for k in x["pictures"])),
            # None with one round: nothing to compare with
            "reproducible": all(x["energies"] == rs[0]["energies"] for x in rs)
            if len(rs) > 1
            else None,
            "runs": rs,
        }
    if len(counts) > 1:
        base, other = counts[0], counts[1]
        ratios = [
            x["wall"]["median"] / y["wall"]["median"] for x, y in zip(runs[base], runs[other])
        ]
        summary["speedup"] = {
            "of": [base, other],
            "ratios": ratios,
            "median": float(np.median(ratios)),
        }
    return summary


def pipeline(a: argparse.Namespace) -> dict:
    """The README's commands from ``layout`` to ``evaluate`` on ``mesh.obj``, each timed."""
    d = a.workdir / "pipeline"
    d.mkdir(exist_ok=True)
    mesh = str(a.workdir / "mesh.obj")
    cli = [sys.executable, "-m", "layoutopt.cli"]
    threads = ["--threads", str(a.pipeline_threads)]
    steps = {
        "layout": ["layout", "--mesh", mesh, "--out", str(d / "layout.obj")],
        "optimize": ["optimize", "--mesh", mesh, "--layout", str(d / "layout.obj")],
        "quads": ["quads", "--mesh", mesh, "--embedding", str(d / "opt" / "optimized.json")],
        "evaluate": ["evaluate", "--mesh", mesh, "--quads", str(d / "quads.obj"), "--json"],
    }
    steps["layout"] += ["--patches", str(a.patches)]
    steps["optimize"] += ["--out", str(d / "opt"), "--quiet"]
    if a.pipeline_iterations is not None:
        steps["optimize"] += ["--iterations", str(a.pipeline_iterations)]
    steps["quads"] += ["--out", str(d / "quads.obj"), "--quads", str(a.quads)]
    result = {}
    for name, args in steps.items():
        cmd = [*cli, *args, *threads]
        r = run_measured(cmd, child_env(a.pipeline_threads), d / f"{name}.log")
        r["command"] = "layoutopt " + " ".join(args + threads)
        result[name] = r
        print(
            f"pipeline {name}: {r['wall_s']:.1f} s, peak {r['peak_mb']:.0f} MB, exit "
            f"{r['returncode']}; load {r['load_average'][0]:.1f}",
            flush=True,
        )
        if r["returncode"]:
            print((d / f"{name}.log").read_text()[-2000:])
            break
    result["total_s"] = sum(r["wall_s"] for r in result.values())
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=300_000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--iterations", type=int, default=8, help="measured iterations per run")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", default="1,2", help="thread counts, comma-separated ('' for none)")
    ap.add_argument("--rounds", type=int, default=2, help="runs per thread count, alternated")
    ap.add_argument("--workdir", type=Path, default=None, help="case files (default: temporary)")
    ap.add_argument("--pipeline", action="store_true", help="also run layout ... evaluate")
    ap.add_argument("--pipeline-iterations", type=int, default=None)
    ap.add_argument("--pipeline-threads", type=int, default=2)
    ap.add_argument("--quads", type=int, default=3000)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_scale.json")
    a = ap.parse_args()
    if a.worker:
        a.threads = int(a.threads)
        common.write_json(a.out, worker(a))
        return
    counts = [int(t) for t in a.threads.split(",") if t.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        a.workdir = Path(tmp) if a.workdir is None else a.workdir
        a.workdir.mkdir(parents=True, exist_ok=True)
        case = make_case(a.workdir, a.faces, a.patches)
        print(
            f"case: {case['faces']:,} faces, {case['patches']} patches (made in "
            f"{case['make_s']:.0f} s); load {os.getloadavg()[0]:.1f}",
            flush=True,
        )
        out = {"case": case, "targets": TARGETS, "machine": common.machine()}
        if counts:
            out["iterations"] = iterations(a, counts)
        if a.pipeline:
            out["pipeline"] = pipeline(a)
    common.write_json(a.out, out)
    report(out)
    print(f"wrote {a.out}")


def report(out: dict) -> None:
    """Each target with its figure."""
    it = out.get("iterations", {})
    lines = []
    if 1 in it:
        s = it[1]["s_per_iteration"]
        lines.append(
            f"1 thread: {s:.3f} s per iteration (target <= {TARGETS['s_per_iteration_1_thread']})"
        )
    if "speedup" in it:
        sp = it["speedup"]
        lines.append(
            f"{sp['of'][1]} threads: {sp['median']:.2f}x faster (target >= "
            f"{TARGETS['speedup_2_threads']})"
        )
    counts = [t for t in it if t != "speedup"]
    if counts:
        peak = max(it[t]["peak_mb"] for t in counts)
        pic = max(it[t]["picture_s"] for t in counts)
        lines.append(f"peak memory: {peak:.0f} MB (target <= {TARGETS['peak_mb']:.0f})")
        lines.append(f"slowest picture: {pic:.1f} s (target <= {TARGETS['s_per_picture']})")
        lines.append(
            "reproducible per thread count: "
            + ", ".join(f"{t}: {it[t]['reproducible']}" for t in counts)
        )
    if "pipeline" in out:
        lines.append(
            f"layout -> evaluate: {out['pipeline']['total_s']:.0f} s (target <= "
            f"{TARGETS['pipeline_s']:.0f})"
        )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
