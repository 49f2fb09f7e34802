"""Layouts on surfaces with boundary (paper, Appendix B): energy before and after, how far the
boundary nodes get from the boundary, seconds per iteration, and before/after pictures.

Cases:

* ``hemisphere``: the built-in hemisphere (a disk; :func:`layoutopt.surface.shapes.hemisphere`,
  1536 faces) with a 3 x 3 grid layout (:func:`~layoutopt.layout.init.hemisphere_grid_cage`)
  whose corners are perturbed by ``--perturb``;
* ``tube``: the built-in tube (two boundary loops, 1024 faces) with a 6 x 2 grid, perturbed;
* ``hand``: ``/work/shared/data/meshes/hand_open_lowres.obj`` (open at the wrist, 1602 faces; read
  in place, skipped when missing) with a QuadriFlow layout of the capped hand
  (:func:`~layoutopt.layout.init.quadriflow_cage` with ``cap=True``, ``--hand-patches`` requested,
  seed 0), not perturbed.

Each runs :class:`~layoutopt.optimize.optimizer.Optimizer` (default configuration) for
``--iterations``. After every iteration the largest distance of a boundary node to the boundary
polyline is measured (:meth:`~layoutopt.surface.boundary.Boundary.distance`). Reported per case:
patches, boundary nodes at the end, energy at the start and the end, the largest boundary distance
over all accepted iterates, accepted iterations, the median seconds per iteration; pictures
``<case>_before.png`` / ``<case>_after.png`` (patches coloured, the surface boundary in green) go
next to the JSON.

Usage::

    python benchmarks/bench_boundary.py [--cases hemisphere,tube,hand] [--iterations 100]
        [--perturb 0.2] [--hand-patches 400] [--threads 1]
        [--out benchmarks/results/bench_boundary.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import common

from layoutopt.embedding.embedding import embed_cage
from layoutopt.layout.init import (
    hemisphere_grid_cage,
    perturb_cage,
    quadriflow_cage,
    tube_grid_cage,
)
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.render import render_embedding
from layoutopt.surface import shapes
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh, load_mesh

HAND = Path("/work/shared/data/meshes/hand_open_lowres.obj")

#: Camera per case (position, focal point, view up) on the normalized surfaces.
CAMERAS = {
    "hemisphere": [(1.1, -1.5, -0.35), (0.0, 0.0, 0.1), (0, 0, 1)],
    "tube": [(1.2, -1.4, 0.9), (0.0, 0.0, 0.0), (0, 0, 1)],
    "hand": [(0.5, -1.2, 0.6), (0.0, -0.3, 0.0), (0, 0, 1)],
}


def case(name: str, perturb: float, hand_patches: int):
    """The case's normalized mesh and initial embedding."""
    if name == "hand":
        mesh = load_mesh(HAND)
        Vc, polys = quadriflow_cage(mesh.V, mesh.F, hand_patches, seed=0, cap=True)
        return mesh, embed_cage(mesh, Vc, polys, transform=False)[1]
    if name == "hemisphere":
        mesh = TriMesh(*shapes.builtin("hemisphere"), name=name).normalized()
        Vc, polys = hemisphere_grid_cage(3)
    else:
        mesh = TriMesh(*shapes.builtin("tube"), name=name).normalized()
        Vc, polys = tube_grid_cage(6, 2)
    return mesh, embed_cage(mesh, perturb_cage(Vc, polys, perturb, seed=1), polys, True)[1]


def run(name: str, args, folder: Path) -> dict:
    mesh, emb = case(name, args.perturb, args.hand_patches)
    bd = boundary_of(mesh)
    opt = Optimizer(emb, OptimizerConfig(iterations=args.iterations))
    e0 = opt.last.evaluation.energy
    render_embedding(
        emb, folder / f"{name}_before.png", opt.last.evaluation.overlay, camera=CAMERAS[name],
        window_size=(900, 900), tube_radius=0.0015,
    )  # fmt: skip
    far, times = [], []

    def record(rec):
        e = opt.last.embedding
        far.append(float(bd.distance(e.node_positions()[e.boundary_nodes]).max()))
        times.append(rec["seconds"]["total"])

    t0 = time.perf_counter()
    opt.run(callback=record, until_converged=False)
    total = time.perf_counter() - t0
    end = opt.result.embedding
    render_embedding(
        end, folder / f"{name}_after.png", build_overlay(end), camera=CAMERAS[name],
        window_size=(900, 900), tube_radius=0.0015,
    )  # fmt: skip
    return {
        "faces": mesh.num_faces,
        "boundary_loops": mesh.boundary_loops,
        "patches": end.layout.num_patches,
        "boundary_nodes": int(len(end.boundary_nodes)),
        "energy_start": e0,
        "energy_end": opt.last.evaluation.energy,
        "max_boundary_distance": max(far),
        "accepted": int(sum(r["accepted"] for r in opt.history)),
        "iterations": len(opt.history),
        "s_per_iter": common.summarize(times),
        "seconds": total,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="hemisphere,tube,hand")
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--perturb", type=float, default=0.2)
    ap.add_argument("--hand-patches", type=int, default=400)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=common.RESULTS / "bench_boundary.json")
    args = ap.parse_args()
    threads = common.set_threads(args.threads)
    folder = args.out.parent
    folder.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in args.cases.split(","):
        if name == "hand" and not HAND.exists():
            print(f"hand: {HAND} not found, skipped")
            continue
        results[name] = run(name, args, folder)
    rows = [
        (
            n,
            r["patches"],
            r["boundary_nodes"],
            f"{r['energy_start']:.4f}",
            f"{r['energy_end']:.4f}",
            f"{r['max_boundary_distance']:.1e}",
            f"{r['accepted']}/{r['iterations']}",
            f"{r['s_per_iter']['median']:.3f}",
        )
        for n, r in results.items()
    ]
    print(
        common.table(
            rows,
            (
                "case",
                "patches",
                "bnd nodes",
                "E start",
                "E end",
                "max bnd dist",
                "accepted",
                "s/iter",
            ),
        )
    )
    info = common.machine()
    print(f"threads {threads}, load average {info['load_average']}")
    common.write_json(args.out, {"machine": info, "threads": threads, "cases": results})
    print(f"wrote {args.out} and the pictures beside it")


if __name__ == "__main__":
    main()
