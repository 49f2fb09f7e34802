"""Quad-quality metrics at scale: Verdict's measures, the summary and the surface distances.

The case is a quad mesh of about ``--quads`` quads extracted from :mod:`common`'s bunny
(remeshed to ``--faces`` faces, QuadriFlow layout of ``--patches`` patches, resampled): the
script times, median of ``--repeats`` runs,

* ``quality``: :func:`~layoutopt.quads.quality.quad_quality` (pyvista's cell-quality filter,
  four measures);
* ``summary``: :func:`~layoutopt.quads.quality.quality_summary` without distances (adds the
  quad-mesh check and the valences);
* ``distance``: :func:`~layoutopt.quads.quality.surface_distance` (both directions, libigl);
* ``full``: the summary with distances, what ``layoutopt evaluate`` computes;
* ``corner_angles``: :func:`~layoutopt.quads.quality.patch_corner_angles` of the embedding.

Usage::

    python benchmarks/bench_evaluate.py [--faces 20000] [--patches 150] [--quads 10000]
        [--repeats 7] [--out benchmarks/results/evaluate.json]
"""

from __future__ import annotations

import argparse
import os

from common import RESULTS, bunny_case, machine, timed, write_json

from layoutopt.quads.extract import extract_quads
from layoutopt.quads.quality import (
    patch_corner_angles,
    quad_quality,
    quality_summary,
    surface_distance,
)
from layoutopt.quads.sizes import embedded_arc_lengths, sizes_for_quad_count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=20000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--quads", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=str(RESULTS / "evaluate.json"))
    args = ap.parse_args()

    case = bunny_case(args.faces, args.patches)
    emb, mesh = case.embedding, case.mesh
    qe = extract_quads(emb, sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), args.quads))
    V, Q, surface = qe.V, qe.Q, (mesh.V, mesh.F)
    print(f"bunny: {mesh.num_faces} faces, {emb.layout.num_patches} patches, {len(Q)} quads")
    timings = {}
    timings["quality"], q = timed(lambda: quad_quality(V, Q), args.repeats)
    timings["summary"], _ = timed(lambda: quality_summary(V, Q, quality=q), args.repeats)
    timings["distance"], d = timed(lambda: surface_distance(V, Q, *surface), args.repeats)
    timings["full"], s = timed(lambda: quality_summary(V, Q, surface), args.repeats)
    timings["corner_angles"], _ = timed(lambda: patch_corner_angles(emb), args.repeats)
    info = machine()
    threads = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}
    print(
        f"median of {args.repeats} (threads {threads}, load average "
        f"{' '.join(f'{x:.2f}' for x in info['load_average'])}):"
    )
    for k, v in timings.items():
        print(f"  {k:14s} {v['median']:.4f} s  (min {v['min']:.4f}, max {v['max']:.4f})")
    print(
        f"  SJ min {s['sj_min']:.3f}, inverted {s['inverted']}, Hausdorff {d['hausdorff']:.4f}, "
        f"RMS {d['rms']:.5f} (of the diagonal)"
    )
    write_json(
        args.out,
        {
            "machine": info,
            "threads": threads,
            "case": {"faces": mesh.num_faces, "patches": emb.layout.num_patches, "quads": len(Q)},
            "seconds": timings,
            "summary": s,
        },
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
