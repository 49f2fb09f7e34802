"""General layouts (paper, Appendix B): non-quad patches and T-junctions, optimized and meshed.

Part 1, the procedural layouts of :mod:`layoutopt.layout.init.procedural` on built-in shapes:
the cube cage with a face split into two triangles and the cube cage with a face split by an
arc between two T-junctions, both turned by 25 degrees on the rounded cube; the cube cage with a
corner cut off (three pentagons, a triangle), its corners perturbed by 0.3 on the sphere. Each is
optimized at the default settings (alignment off) for ``--iterations``; the script reports the
energy before and after, the iterations run, the flipped harmonic-map faces at the end and the
smallest ``det J``.

Part 2, motorcycle layouts of QuadriFlow quad meshes of the bunny (``--faces`` faces, unit area)
with about ``--quads`` quads each (:func:`layoutopt.layout.init.layout_from_motorcycle`):
patches, T-junctions, side equations, the energy before and after ``--bunny-iterations``
iterations and the median time per iteration, then the quad extraction of the optimized
embedding with the quad mesh's own integers and with integers for the same quad count (the
integer program of :mod:`layoutopt.quads.sizes`): quads, irregular vertices, flipped-uv
fallbacks and the time of the integer program.

Usage::

    python benchmarks/bench_general_layouts.py [--iterations 120] [--faces 6000]
        [--quads 1000 2000 3000] [--bunny-iterations 40] [--out benchmarks/results/general.json]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import RESULTS, machine, table, write_json

from evaluation.cases import bunny_mesh
from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy.objective import ObjectiveWeights
from layoutopt.layout.chords import arc_chords, chord_equations
from layoutopt.layout.init import (
    cube_cage,
    cut_corner,
    layout_from_motorcycle,
    perturb_cage,
    quadriflow_cage,
    split_into_triangles,
    split_with_tjunctions,
)
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.sizes import embedded_arc_lengths, sizes_for_quad_count, sizes_from_quad_layout
from layoutopt.surface.shapes import icosphere, rounded_cube


def turn(degrees: float) -> np.ndarray:
    u = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    t = np.radians(degrees)
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def procedural(iterations: int) -> list[dict]:
    rounded = TriMesh(*rounded_cube(14), name="rounded cube").normalized()
    sphere = TriMesh(*icosphere(3), name="sphere").normalized()
    cases = {}
    Vc, polys = split_into_triangles(*cube_cage(fit_to=rounded.V))
    cases["triangles"] = embed_cage(rounded, Vc @ turn(25).T, polys, transform=False)
    Vc, polys, tj = split_with_tjunctions(*cube_cage(fit_to=rounded.V))
    cases["tjunctions"] = embed_cage(rounded, Vc @ turn(25).T, polys, False, tj)
    Vc, polys = cut_corner(*cube_cage(fit_to=sphere.V))
    cases["pentagons"] = embed_cage(sphere, perturb_cage(Vc, polys, 0.3, seed=2), polys, False)
    rows = []
    for name, (lay, emb) in cases.items():
        cfg = OptimizerConfig(iterations=iterations, weights=ObjectiveWeights(w_align=0.0))
        opt = Optimizer(emb, cfg)
        e0 = opt.last.evaluation.energy
        t0 = time.perf_counter()
        opt.run()
        st = opt.last.evaluation.stats
        rows.append(
            {
                "layout": name,
                "corners_per_patch": sorted(lay.patch_corner_counts.tolist()),
                "tjunctions": lay.num_tjunctions,
                "energy_start": e0,
                "energy_end": opt.last.evaluation.energy,
                "iterations": len(opt.history),
                "flipped_faces": st["flipped_faces"],
                "min_det": st["min_det"],
                "seconds": time.perf_counter() - t0,
            }
        )
    return rows


def bunny(faces: int, quads: list[int], iterations: int) -> list[dict]:
    mesh = bunny_mesh(faces)
    rows = []
    for target in quads:
        V, Q = quadriflow_cage(mesh.V, mesh.F, target)
        ql = layout_from_motorcycle(V, Q)
        lay, emb = embed_cage(mesh, ql.Vc, ql.polygons, transform=False, tjunctions=ql.tjunctions)
        chord, C = arc_chords(lay)
        opt = Optimizer(emb, OptimizerConfig(iterations=iterations))
        e0 = opt.last.evaluation.energy
        opt.run(until_converged=False)
        per_iter = float(np.median([r["seconds"]["total"] for r in opt.history]))
        emb = opt.last.embedding
        L = embedded_arc_lengths(emb)
        own = extract_quads(emb, sizes_from_quad_layout(emb.layout, ql, L))
        t0 = time.perf_counter()
        sizes = sizes_for_quad_count(emb.layout, L, len(Q))
        t_milp = time.perf_counter() - t0
        same = extract_quads(emb, sizes)
        for qe in (own, same):
            QuadMesh(qe.V, qe.Q)  # closed, manifold, oriented pure quads, or it raises
        rows.append(
            {
                "quads_in": len(Q),
                "patches": lay.num_patches,
                "tjunctions": lay.num_tjunctions,
                "thin_patches": ql.counts["thin_patches"],
                "chords": C,
                "side_equations": len(chord_equations(lay, chord, C)),
                "energy_start": e0,
                "energy_end": opt.last.evaluation.energy,
                "iterations": len(opt.history),
                "s_per_iteration": per_iter,
                "quads_own_sizes": own.stats["quads"],
                "quads_count_sizes": same.stats["quads"],
                "irregular": sum(same.stats["irregular_valence"].values()),
                "fallback_patches": same.stats["fallback_patches"],
                "quad_count_search_s": t_milp,
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--iterations", type=int, default=120)
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--quads", type=int, nargs="+", default=[1000, 2000, 3000])
    ap.add_argument("--bunny-iterations", type=int, default=40)
    ap.add_argument("--out", default=str(RESULTS / "general.json"))
    args = ap.parse_args()
    info = machine()
    print(f"threads {info['torch_threads']}, load average {info['load_average']}")
    rows = procedural(args.iterations)
    print(
        table(
            [
                (r["layout"], r["energy_start"], r["energy_end"], r["iterations"],
                 r["flipped_faces"], r["min_det"], r["seconds"])
                for r in rows
            ],
            ("layout", "E start", "E end", "iterations", "flipped", "min det J", "s"),
        )
    )  # fmt: skip
    brows = bunny(args.faces, args.quads, args.bunny_iterations)
    print(
        table(
            [
                (r["quads_in"], r["patches"], r["tjunctions"], r["side_equations"],
                 r["energy_start"], r["energy_end"], r["s_per_iteration"], r["quads_own_sizes"],
                 r["quads_count_sizes"], r["fallback_patches"], r["quad_count_search_s"])
                for r in brows
            ],
            ("quads", "patches", "T", "equations", "E start", "E end", "s/iter", "quads own",
             "quads count", "fallback", "search s"),
        )
    )  # fmt: skip
    write_json(args.out, {"machine": info, "procedural": rows, "bunny": brows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
