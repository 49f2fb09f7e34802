"""Quad extraction on the bunny: timing, layouts from quad meshes, round trips, quad quality.

The case is :mod:`common`'s: pymeshlab's bunny remeshed to ``--faces`` faces (unit area) with a
QuadriFlow layout of about ``--patches`` patches, resampled at the optimizer's spacing. The script
reports

* **extraction**: median wall time of :func:`layoutopt.quads.extract.extract_quads` (overlay,
  patch maps, grid points, checks) at about ``--quads`` quads, and of the chord search;
* **layout from quads**: median time of
  :func:`~layoutopt.layout.init.base_complex.layout_from_quad_mesh` on an extracted mesh of about
  ``--layout-quads`` quads (all samples kept, and thinned to 0.03);
* **round trip, QuadriFlow**: a QuadriFlow mesh of ~3,000 quads of the bunny remeshed to
  ``--rt-faces`` faces -> its base complex (degeneracy check lifted: nearly every quad is a patch)
  -> embedding -> extraction at its grid sizes; the first seed from 3 whose embedding is valid
  (QuadriFlow folds quads over the ears for some seeds, and their arcs cross);
* **round trip, extracted**: the case's layout -> ~3,000 extracted quads -> their base complex ->
  embedding -> extraction at its grid sizes;
* **quality**: Verdict's scaled Jacobian (pyvista) of the quads extracted at about
  ``--quality-quads`` from the initial embedding and after ``--iterations`` optimizer iterations
  (default configuration), with the patch corners whose angle exceeds 180 degrees (a quad at
  such a corner cannot be convex).

Usage::

    python benchmarks/bench_quads.py [--faces 6000] [--patches 150] [--quads 4000]
        [--layout-quads 6000] [--rt-faces 20000] [--quality-quads 3700] [--iterations 40]
        [--repeats 7] [--out benchmarks/results/quads.json]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from common import RESULTS, bunny_case, machine, table, timed, write_json
from scipy.spatial import cKDTree

from evaluation.cases import bunny_mesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.layout.init import layout_from_quad_mesh, quadriflow_cage
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.sizes import (
    embedded_arc_lengths,
    sizes_for_quad_count,
    sizes_from_quad_layout,
)


def structure(V: np.ndarray, Q: np.ndarray) -> dict:
    qm = QuadMesh(V, Q)
    return {
        "quads": qm.num_quads,
        "vertices": qm.num_vertices,
        "valence": qm.valence_histogram(),
    }


def scaled_jacobian(V: np.ndarray, Q: np.ndarray) -> np.ndarray:
    import pyvista as pv

    cells = np.hstack([np.full((len(Q), 1), 4), Q]).ravel()
    return np.asarray(pv.PolyData(V, cells).cell_quality("scaled_jacobian")["scaled_jacobian"])


def corner_angles(emb) -> tuple[np.ndarray, np.ndarray]:
    """Angle (degrees) of every patch at each of its corners, and the patch: the sum of the
    overlay triangles' angles there."""
    ov = build_overlay(emb)
    P = ov.V[ov.F]
    a = np.roll(P, -1, axis=1) - P
    b = np.roll(P, 1, axis=1) - P
    cos = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    ang = np.arccos(np.clip(cos, -1, 1))
    f, k = np.nonzero(ov.corner_mask[ov.F])
    key = ov.patch_of_face[f] * ov.num_vertices + ov.F[f, k]
    u, inv = np.unique(key, return_inverse=True)
    return np.degrees(np.bincount(inv, weights=ang[f, k])), u // ov.num_vertices


def quality(emb, quads: int) -> dict:
    sizes = sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), quads)
    qe = extract_quads(emb, sizes)
    sj = scaled_jacobian(qe.V, qe.Q)
    angle, patch = corner_angles(emb)
    reflex = np.unique(patch[angle > 180])
    bad = sj <= 0
    return {
        "quads": qe.num_quads,
        "sj_min": float(sj.min()),
        "sj_mean": float(sj.mean()),
        "sj_p1": float(np.percentile(sj, 1)),
        "inverted": int(bad.sum()),
        "inverted_in_reflex_patches": int(np.isin(qe.quad_patch[bad], reflex).sum()),
        "patches_with_inverted": int(len(np.unique(qe.quad_patch[bad]))),
        "reflex_corners": int((angle > 180).sum()),
        "corner_angle_min": float(angle.min()),
        "corner_angle_max": float(angle.max()),
        "fallback_patches": qe.fallback_patches.tolist(),
    }


def round_trip_quadriflow(faces: int) -> dict:
    mesh = bunny_mesh(faces)
    tried = []
    for seed in (3, 4, 5, 6):
        V0, P0 = quadriflow_cage(mesh.V, mesh.F, 3000, seed=seed, name="bunny")
        ql = layout_from_quad_mesh(V0, P0, max_patches_per_irregular=None)
        _, emb = embed_cage(mesh, ql.Vc, ql.polygons, transform=False)
        ov = build_overlay(emb)
        tried.append(seed)
        if ov.is_valid:
            break
    else:
        return {"tried_seeds": tried, "valid": False, "reason": ov.reason}
    qe = extract_quads(emb, sizes_from_quad_layout(emb.layout, ql, embedded_arc_lengths(emb)))
    return {
        "faces": mesh.num_faces,
        "seed": seed,
        "tried_seeds": tried,
        "input": structure(V0, np.array(P0)),
        "layout": {k: ql.counts[k] for k in ("patches", "corners", "arcs")},
        "output": structure(qe.V, qe.Q),
        "fallback_patches": qe.fallback_patches.tolist(),
    }


def round_trip_extracted(emb, quads: int) -> dict:
    mesh = emb.mesh
    q1 = extract_quads(emb, sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), quads))
    ql = layout_from_quad_mesh(q1.V, q1.Q, spacing=0.03)
    _, emb1 = embed_cage(mesh, ql.Vc, ql.polygons, transform=False)
    q2 = extract_quads(emb1, sizes_from_quad_layout(emb1.layout, ql))
    # Corners stay where the first extraction put them; the other vertices are re-spaced along
    # the merged arcs.
    d, _ = cKDTree(q1.V).query(q2.V[: len(q2.vertex_node)])
    return {
        "layout_in": {
            "patches": emb.layout.num_patches,
            "corners": emb.layout.num_corners,
            "arcs": emb.layout.num_arcs,
        },
        "input": structure(q1.V, q1.Q),
        "layout": {k: ql.counts[k] for k in ("patches", "corners", "arcs")},
        "output": structure(q2.V, q2.Q),
        "max_corner_move": float(d.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=6000)
    ap.add_argument("--patches", type=int, default=150)
    ap.add_argument("--quads", type=int, default=4000, help="extraction timing target")
    ap.add_argument("--layout-quads", type=int, default=6000, help="layout-from-quads target")
    ap.add_argument("--rt-faces", type=int, default=20000, help="QuadriFlow round-trip surface")
    ap.add_argument("--quality-quads", type=int, default=3700)
    ap.add_argument("--iterations", type=int, default=40, help="optimizer iterations")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=str(RESULTS / "quads.json"))
    args = ap.parse_args()

    case = bunny_case(args.faces, args.patches)
    emb = case.embedding
    lay = emb.layout
    print(
        f"bunny: {emb.mesh.num_faces} faces, layout {lay.num_patches} patches, "
        f"{lay.num_corners} corners, {lay.num_arcs} arcs"
    )
    lengths = embedded_arc_lengths(emb)
    timings = {}
    timings["chord_search"], sizes = timed(
        lambda: sizes_for_quad_count(lay, lengths, args.quads), args.repeats
    )
    timings["extract"], qe = timed(lambda: extract_quads(emb, sizes), args.repeats)
    print(f"chords: {sizes.summary()}")
    q6 = extract_quads(
        emb, sizes_for_quad_count(lay, lengths, args.layout_quads)
    )  # the layout-from-quads input
    timings["layout_from_quads"], ql = timed(
        lambda: layout_from_quad_mesh(q6.V, q6.Q), args.repeats
    )
    timings["layout_from_quads_spacing"], _ = timed(
        lambda: layout_from_quad_mesh(q6.V, q6.Q, spacing=0.03), args.repeats
    )
    info = machine()
    threads = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}
    print(
        f"\ntiming, median of {args.repeats} (threads {threads}, load average "
        f"{' '.join(f'{x:.2f}' for x in info['load_average'])}):"
    )
    for k, v in timings.items():
        print(f"  {k:26s} {v['median']:.4f} s  (min {v['min']:.4f}, max {v['max']:.4f})")
    split = ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in qe.stats["seconds"].items())
    print(f"  extraction of {qe.num_quads} quads, last run: {split}")
    print(
        f"  layout from {q6.num_quads} quads: {ql.counts['patches']} patches, "
        f"{ql.counts['corners']} corners, {ql.counts['arcs']} arcs"
    )

    t0 = time.perf_counter()
    rt_q = round_trip_quadriflow(args.rt_faces)
    rt_e = round_trip_extracted(emb, 3000)
    rt_seconds = time.perf_counter() - t0
    print(f"\nround trips ({rt_seconds:.0f} s):")
    rows = []
    for name, rt in (("QuadriFlow", rt_q), ("extracted", rt_e)):
        if "input" not in rt:
            rows.append((name, "no valid embedding", rt["reason"], "", "", "", ""))
            continue
        i, o, lo = rt["input"], rt["output"], rt["layout"]
        rows.append(
            (
                name,
                f"{i['quads']} / {i['vertices']}",
                " ".join(f"{k}:{v}" for k, v in i["valence"].items()),
                f"{lo['patches']} / {lo['corners']} / {lo['arcs']}",
                f"{o['quads']} / {o['vertices']}",
                " ".join(f"{k}:{v}" for k, v in o["valence"].items()),
                "yes" if (i == o) else "NO",
            )
        )
    print(
        table(
            rows,
            (
                "round trip",
                "in quads / verts",
                "in valences",
                "layout patches / corners / arcs",
                "out quads / verts",
                "out valences",
                "same",
            ),
        )
    )
    if "seed" in rt_q:
        print(f"  QuadriFlow: seed {rt_q['seed']} (tried {rt_q['tried_seeds']}), check lifted")
    print(
        f"  extracted: layout in {rt_e['layout_in']}, corners moved <= {rt_e['max_corner_move']:.2e}"
    )

    t0 = time.perf_counter()
    opt = Optimizer(case.initial, OptimizerConfig(iterations=args.iterations))
    opt.run()
    opt_seconds = time.perf_counter() - t0
    qual = {
        "initial": quality(case.initial, args.quality_quads),
        f"optimized_{args.iterations}": quality(opt.last.embedding, args.quality_quads),
    }
    print(f"\nquality at ~{args.quality_quads} quads (optimizer {opt_seconds:.0f} s):")
    rows = [
        (
            name,
            q["quads"],
            f"{q['sj_min']:.3f}",
            f"{q['sj_mean']:.3f}",
            f"{q['sj_p1']:.3f}",
            q["inverted"],
            q["inverted_in_reflex_patches"],
            q["reflex_corners"],
            f"{q['corner_angle_min']:.0f} - {q['corner_angle_max']:.0f}",
            len(q["fallback_patches"]),
        )
        for name, q in qual.items()
    ]
    print(
        table(
            rows,
            (
                "embedding",
                "quads",
                "SJ min",
                "SJ mean",
                "SJ 1%",
                "inverted",
                "in reflex patches",
                "reflex corners",
                "corner angles",
                "fallback",
            ),
        )
    )
    write_json(
        args.out,
        {
            "machine": info,
            "threads": threads,
            "case": {
                "faces": emb.mesh.num_faces,
                "patches": lay.num_patches,
                "setup_seconds": case.setup_seconds,
            },
            "chords": sizes.report(),
            "extraction": qe.stats,
            "seconds": timings,
            "layout_from_quads": {"input_quads": q6.num_quads, **ql.counts},
            "round_trip_quadriflow": rt_q,
            "round_trip_extracted": rt_e,
            "quality": qual,
        },
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
