"""Timing of the geodesic engine on the bunny: shortening from scratch and per-iteration updates.

Builds ``--segments`` random short segments (endpoints at straightest-geodesic distance up to
``--max-length`` on the unit-area bunny remeshed to about ``--faces`` faces), then times

* ``walks``: the Steiner-graph A* walks that start :func:`layoutopt.embedding.geodesic.sleeves_between`,
* ``shorten``: :func:`layoutopt.embedding.geodesic.shortest_paths` from those walks (funnel + flip-out),
* ``sleeves``: :func:`layoutopt.embedding.geodesic.sleeves_between` (walks, flip-out, vertex hops),
* ``trace``: tracing every endpoint by a small random step (``--step``),
* ``update``: :func:`layoutopt.embedding.geodesic.update_paths` after those moves (the optimizer's call).

Each figure is the median of ``--repeats`` runs (after one warm-up run that also compiles or
loads the numba kernels). Prints a table and writes JSON (default
``benchmarks/results/bench_geodesic.json``).

Usage::

    python benchmarks/bench_geodesic.py [--segments 5000] [--faces 6000] [--repeats 7] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from layoutopt import SurfacePoints, TriMesh, load_mesh
from layoutopt.embedding import geodesic as G
from layoutopt.embedding._search_kernels import steiner_paths
from layoutopt.embedding.trace import trace_many


def bunny(faces: int) -> TriMesh:
    """pymeshlab's bunny, normalized and remeshed to about ``faces`` faces, normalized again."""
    import pymeshlab

    from layoutopt.surface.remesh import isotropic_remesh

    path = os.path.join(os.path.dirname(pymeshlab.__file__), "tests", "sample_meshes", "bunny.obj")
    m0 = load_mesh(path)
    V, F = isotropic_remesh(m0.V, m0.F, target_faces=faces)
    mesh = TriMesh(V, F, name="bunny")
    mesh = mesh.normalized()
    return mesh


def random_steps(rng: np.random.Generator, k: int, lo: float, hi: float) -> np.ndarray:
    ang = rng.uniform(0, 2 * np.pi, k)
    r = rng.uniform(lo, hi, k)
    return np.stack([np.cos(ang) * r, np.sin(ang) * r], axis=1)


def timed(fn, repeats: int) -> tuple[float, object]:
    out = fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--segments", type=int, default=5000)
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--max-length", type=float, default=0.1)
    ap.add_argument("--step", type=float, default=1.5e-3, help="node move per update")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parent / "results" / "bench_geodesic.json",
    )
    args = ap.parse_args()

    t0 = time.perf_counter()
    mesh = bunny(args.faces)
    t_mesh = time.perf_counter() - t0
    rng = np.random.default_rng(args.seed)
    S = args.segments
    face = rng.choice(mesh.num_faces, S, p=mesh.face_areas / mesh.total_area)
    a = SurfacePoints(face, rng.dirichlet([1, 1, 1], S))
    b = trace_many(mesh, a, random_steps(rng, S, 0.01, args.max_length)).end

    res = {}
    xa, xb = a.positions(mesh), b.positions(mesh)
    res["walks"], walks = timed(
        lambda: steiner_paths(
            a.face, b.face, xa, xb, mesh.FE, mesh.EF, mesh.E, mesh.V, G.STEINER_POINTS
        ),
        args.repeats,
    )
    res["shorten"], _ = timed(lambda: G.shortest_paths(mesh, a, b, walks), args.repeats)
    res["sleeves"], sleeves = timed(lambda: G.sleeves_between(mesh, a, b), args.repeats)
    paths = G.shortest_paths(mesh, a, b, sleeves)

    # one small move of every endpoint: the two ends are traced as 2S independent nodes
    pts = SurfacePoints.concatenate([a, b])
    steps = random_steps(rng, 2 * S, 0.5 * args.step, args.step)
    res["trace"], tr = timed(lambda: trace_many(mesh, pts, steps), args.repeats)
    ia, ib = np.arange(S), np.arange(S, 2 * S)
    res["update"], new = timed(
        lambda: G.update_paths(mesh, paths, tr.end[ia], tr.end[ib], tr, ia, ib), args.repeats
    )

    info = {
        "mesh_faces": mesh.num_faces,
        "segments": S,
        "crossings_per_segment": float(paths.num_crossings / S),
        "vertex_passages": int((paths.vertex >= 0).sum()),
        "mean_length": float(paths.lengths.mean()),
        "step": args.step,
        "repeats": args.repeats,
        "mesh_seconds": t_mesh,
        "seconds": res,
        "us_per_segment": {k: 1e6 * v / S for k, v in res.items()},
        "update_changed_length": float(np.abs(new.lengths - paths.lengths).mean()),
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }
    cps = info["crossings_per_segment"]
    print(f"bunny {mesh.num_faces} faces, {S} segments, {cps:.1f} crossings each")
    for k, v in res.items():
        print(f"  {k:8s} {v * 1e3:9.2f} ms  ({1e6 * v / S:7.2f} us/segment)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(info, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
