"""Layouts from QuadriFlow quad meshes of the bunny: timing, and base complex vs motorcycle graph.

pymeshlab's bundled bunny is remeshed to ``--faces`` faces and normalized (unit area, as in
:mod:`common`), and QuadriFlow (:func:`layoutopt.layout.init.quadriflow_cage`) makes quad meshes of
about ``--quads`` quads each. For every quad mesh the script reports

* the irregular vertices (count and valence histogram);
* the base complex (:func:`layoutopt.layout.init.layout_from_quad_mesh` with the degeneracy check
  off): patches, corners, arcs, samples, patches per irregular vertex, the longest separatrix,
  and whether the default check (``MAX_PATCHES_PER_IRREGULAR``) refuses it;
* the motorcycle graph (:func:`layoutopt.layout.init.motorcycle_graph`): patches, T-junctions,
  one-quad-wide and pinched patches, the longest trail;

and, on the largest mesh (``--time-quads``, default the closest to 6,000), the median wall time of
``QuadMesh`` validation, ``layout_from_quad_mesh`` (all samples kept and thinned to
``--spacing``), ``Layout(len(Vc), polygons)`` on its result and ``motorcycle_graph``.

Usage::

    python benchmarks/bench_from_quads.py [--faces 20000] [--quads 1000 3000 6000] [--seed 0]
        [--repeats 7] [--spacing 0.03] [--out benchmarks/results/from_quads.json]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from common import RESULTS, machine, table, timed, write_json

from evaluation.demos import bunny_mesh
from layoutopt.errors import LayoutError
from layoutopt.layout.init import layout_from_quad_mesh, motorcycle_graph, quadriflow_cage
from layoutopt.layout.init.base_complex import MAX_PATCHES_PER_IRREGULAR
from layoutopt.layout.layout import Layout
from layoutopt.layout.quadmesh import QuadMesh


def structure(V: np.ndarray, Q: np.ndarray) -> dict:
    """Counts of one quad mesh's base complex and motorcycle graph."""
    qm = QuadMesh(V, Q, name="bunny quads")
    bc = layout_from_quad_mesh(V, Q, max_patches_per_irregular=None)
    try:
        layout_from_quad_mesh(V, Q)
        refused = None
    except LayoutError as exc:
        refused = str(exc)
    mg = motorcycle_graph(V, Q)
    irregular = len(qm.irregular)
    return {
        "quads": qm.num_quads,
        "vertices": qm.num_vertices,
        "genus": qm.genus,
        "irregular": irregular,
        "irregular_valence": qm.valence_histogram(),
        "polychords": qm.num_chords,
        "base_complex": {
            **bc.counts,
            "patches_per_irregular": bc.counts["patches"] / max(1, irregular),
            "refused_by_default": refused,
        },
        "motorcycle": mg.counts,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=20000, help="remeshed bunny faces")
    ap.add_argument("--quads", type=int, nargs="+", default=[1000, 3000, 6000])
    ap.add_argument("--time-quads", type=int, default=6000, help="time the mesh closest to this")
    ap.add_argument("--seed", type=int, default=0, help="QuadriFlow seed")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--spacing", type=float, default=0.03, help="sample spacing (unit-area units)")
    ap.add_argument("--out", default=str(RESULTS / "from_quads.json"))
    args = ap.parse_args()

    t0 = time.perf_counter()
    mesh = bunny_mesh(args.faces)
    meshes = {}
    for q in args.quads:
        V, polys = quadriflow_cage(mesh.V, mesh.F, q, seed=args.seed, name="bunny")
        meshes[q] = (V, np.array(polys, dtype=np.int64))
    setup = time.perf_counter() - t0
    print(f"setup (remesh to {mesh.num_faces} faces + QuadriFlow): {setup:.1f} s")

    rows, cases = [], {}
    for q, (V, Q) in meshes.items():
        s = structure(V, Q)
        cases[str(q)] = s
        bc, mc = s["base_complex"], s["motorcycle"]
        hist = " ".join(f"{k}:{v}" for k, v in s["irregular_valence"].items())
        rows.append(
            (
                q,
                s["quads"],
                s["irregular"],
                hist,
                bc["patches"],
                f"{bc['patches_per_irregular']:.1f}",
                bc["longest_separatrix"],
                "yes" if bc["refused_by_default"] else "no",
                mc["patches"],
                mc["tjunctions"],
                mc["thin_patches"],
                mc["pinched_patches"],
                mc["longest_trail"],
            )
        )
    print()
    print(
        table(
            rows,
            (
                "request",
                "quads",
                "irreg",
                "valences",
                "bc patches",
                "per irreg",
                "bc longest",
                f"refused (>{MAX_PATCHES_PER_IRREGULAR:g})",
                "mc patches",
                "mc T",
                "mc thin",
                "mc pinched",
                "mc longest",
            ),
        )
    )

    q = min(meshes, key=lambda k: abs(len(meshes[k][1]) - args.time_quads))
    V, Q = meshes[q]
    timings = {}
    timings["quadmesh"], _ = timed(lambda: QuadMesh(V, Q).straight, args.repeats)
    timings["layout_all_samples"], ql = timed(
        lambda: layout_from_quad_mesh(V, Q, max_patches_per_irregular=None), args.repeats
    )
    timings["layout_spacing"], qs = timed(
        lambda: layout_from_quad_mesh(V, Q, spacing=args.spacing, max_patches_per_irregular=None),
        args.repeats,
    )
    timings["Layout_of_result"], lay = timed(lambda: Layout(len(ql.Vc), ql.polygons), args.repeats)
    timings["motorcycle_graph"], _ = timed(lambda: motorcycle_graph(V, Q), args.repeats)
    info = machine()
    threads = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}
    print()
    print(
        f"timing on {len(Q)} quads, median of {args.repeats} (threads {threads}, load average "
        f"{' '.join(f'{x:.2f}' for x in info['load_average'])}):"
    )
    for k, v in timings.items():
        print(f"  {k:22s} {v['median']:.4f} s  (min {v['min']:.4f}, max {v['max']:.4f})")
    c = ql.counts
    print(
        f"  base complex: {c['patches']} patches, {c['corners']} corners, {c['arcs']} arcs, "
        f"{c['samples']} samples ({qs.counts['samples']} at spacing {args.spacing}); "
        f"Layout genus {lay.genus}; irregular valences {ql.irregular_valence}"
    )
    out = {
        "machine": info,
        "threads": threads,
        "faces": mesh.num_faces,
        "seed": args.seed,
        "setup_seconds": setup,
        "cases": cases,
        "timed_quads": len(Q),
        "spacing": args.spacing,
        "spacing_samples": qs.counts["samples"],
        "seconds": timings,
    }
    write_json(args.out, out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
