"""``layoutopt evaluate``: the quality of a quad mesh against its surface (paper, Section 7.5).

Verdict's per-quad measures (scaled Jacobian, angles, aspect ratio) summarized, irregular
vertices by valence, and the Hausdorff and RMS distances between the quads and the triangle
surface relative to its bounding-box diagonal (:func:`layoutopt.quads.quality.quality_summary`);
for a surface with feature curves (creases, :mod:`layoutopt.surface.features`, or the user's edge
list) the share of their length the quads' edges follow and the quads folded across a diagonal
(:func:`layoutopt.quads.features.feature_summary`).
"""

from __future__ import annotations

import argparse
import json

from layoutopt.cli.options import add_features, add_threads, feature_curves


def register(sub) -> None:
    e = sub.add_parser("evaluate", help="quality of a quad mesh (Verdict measures, distances)")
    e.add_argument("--mesh", required=True, help="the triangle surface (OBJ, OFF, PLY)")
    e.add_argument(
        "--quads", required=True, help="closed quad mesh OBJ in the same coordinates as --mesh"
    )
    e.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_features(e, "the creases whose coverage is measured: ", edges=True)
    add_threads(e)
    e.set_defaults(func=run)


#: A quad mesh whose Hausdorff distance to the surface exceeds this fraction of the bounding-box
#: diagonal is likely of another surface (or in other coordinates): ``evaluate`` warns.
FAR_FROM_SURFACE = 0.05


def run(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from layoutopt.errors import MeshError
    from layoutopt.io import read_obj_polygons
    from layoutopt.quads.features import feature_summary
    from layoutopt.quads.quality import quality_summary
    from layoutopt.surface.mesh import load_mesh

    # Both in the files' own coordinates: every measure is invariant under a similarity.
    mesh = load_mesh(args.mesh, normalize=False)
    V, polys = read_obj_polygons(args.quads, MeshError, "quad mesh")
    sides = {len(p) for p in polys}
    if sides != {4}:
        raise MeshError(f"{args.quads}: not a pure quad mesh (faces with {sorted(sides)} sides)")
    _check_same_mesh(args.quads, mesh)
    curves = feature_curves(args, mesh)
    Q = np.array(polys, dtype=np.int64)
    s = quality_summary(V, Q, surface=(mesh.V, mesh.F))
    s |= feature_summary(V, Q, mesh.V, curves)
    if s["hausdorff"] > FAR_FROM_SURFACE:
        print(
            f"layoutopt: warning: {args.quads} is up to {s['hausdorff']:.3f} of the bounding-box "
            f"diagonal from {args.mesh} (over {FAR_FROM_SURFACE:g}): a quad mesh of another "
            "surface or in other coordinates?",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(s, indent=1))
        return 0
    valence = " ".join(f"{k}:{c}" for k, c in s["irregular_valence"].items()) or "none"
    print(
        f"quads: {s['quads']}, vertices: {s['vertices']}, irregular: {s['irregular']} ({valence})"
    )
    if s["degenerate"]:
        print(f"degenerate (zero-area) quads: {s['degenerate']}, left out of the measures below")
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
    _print_features(s)
    return 0


def _print_features(s: dict) -> None:
    """The feature lines of the text report: coverage only for a surface with features."""
    if s["feature_coverage"] is None:
        print("features: none")
    else:
        print(
            f"features: {s['feature_edges']} edges in {s['feature_chains']} curves "
            f"({s['feature_loops']} closed), {s['feature_corners']} corners, length "
            f"{s['feature_length']:.6g}; covered by quad edges: {s['feature_coverage']:.2%}; "
            f"distance to quad edges / mean quad edge: max {s['feature_distance_max']:.4f}, "
            f"median {s['feature_distance_median']:.4f}; quads straddling a crease: "
            f"{s['straddling']}"
        )
    print(f"folded quads: > 30 deg {s['folded_30']}, > 60 deg {s['folded_60']}")


def _check_same_mesh(quads: str, mesh) -> None:
    """Refuse a quad mesh whose sidecar (``layoutopt quads``) or report (``baseline
    quadriflow``) names another mesh than ``--mesh`` by its fingerprint."""
    from pathlib import Path

    from layoutopt.embedding.embedding import mesh_fingerprint
    from layoutopt.errors import LayoutError
    from layoutopt.files import verify_result
    from layoutopt.io import read_json
    from layoutopt.quads.extract import sidecar_path
    from layoutopt.quads.sidecar import check_fingerprint, read_sidecar

    fingerprint = mesh_fingerprint(mesh)
    if sidecar_path(quads).exists():
        read_sidecar(quads, fingerprint)
        return
    report = Path(quads).with_suffix(".quadriflow.json")
    if report.exists():
        data = read_json(report, "QuadriFlow report", LayoutError)
        verify_result(report, data, [Path(quads).name], LayoutError)
        check_fingerprint(report, data, fingerprint)
