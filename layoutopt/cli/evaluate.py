"""``layoutopt evaluate``: the quality of a quad mesh against its surface (paper, Section 7.5).

Verdict's per-quad measures (scaled Jacobian, angles, aspect ratio) summarized, irregular
vertices by valence, and the Hausdorff and RMS distances between the quads and the triangle
surface relative to its bounding-box diagonal (:func:`layoutopt.quads.quality.quality_summary`).
"""

from __future__ import annotations

import argparse
import json

from layoutopt.cli.options import add_threads


def register(sub) -> None:
    e = sub.add_parser("evaluate", help="quality of a quad mesh (Verdict measures, distances)")
    e.add_argument("--mesh", required=True, help="the triangle surface (OBJ, OFF, PLY)")
    e.add_argument(
        "--quads", required=True, help="closed quad mesh OBJ in the same coordinates as --mesh"
    )
    e.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_threads(e)
    e.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from layoutopt.errors import MeshError
    from layoutopt.io import read_obj_polygons
    from layoutopt.quads.quality import quality_summary
    from layoutopt.surface.mesh import load_mesh

    # Both in the files' own coordinates: every measure is invariant under a similarity.
    mesh = load_mesh(args.mesh, normalize=False)
    V, polys = read_obj_polygons(args.quads, MeshError, "quad mesh")
    sides = {len(p) for p in polys}
    if sides != {4}:
        raise MeshError(f"{args.quads}: not a pure quad mesh (faces with {sorted(sides)} sides)")
    s = quality_summary(V, np.array(polys, dtype=np.int64), surface=(mesh.V, mesh.F))
    if args.json:
        print(json.dumps(s, indent=1))
        return 0
    valence = " ".join(f"{k}:{c}" for k, c in s["irregular_valence"].items()) or "none"
    print(
        f"quads: {s['quads']}, vertices: {s['vertices']}, irregular: {s['irregular']} ({valence})"
    )
    print(
        f"scaled Jacobian: min {s['sj_min']:.4f}, 1% {s['sj_p1']:.4f}, mean {s['sj_mean']:.4f}; "
        f"inverted (SJ <= 0): {s['inverted']}"
    )
    print(
        f"angles: min {s['min_angle_min']:.2f}, max {s['max_angle_max']:.2f}, mean max "
        f"{s['max_angle_mean']:.2f}; max angle > 135: {s['max_angle_over_135']:.2%}, > 150: "
        f"{s['max_angle_over_150']:.2%}"
    )
    print(f"aspect ratio: mean {s['aspect_mean']:.4f}, max {s['aspect_max']:.4f}")
    print(
        f"distance / bbox diagonal: Hausdorff {s['hausdorff']:.5f} (quads->surface "
        f"{s['hausdorff_q2s']:.5f}, surface->quads {s['hausdorff_s2q']:.5f}), RMS {s['rms']:.6f} "
        f"(quads->surface {s['rms_q2s']:.6f}, surface->quads {s['rms_s2q']:.6f})"
    )
    return 0
