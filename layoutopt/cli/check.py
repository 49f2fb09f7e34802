"""``layoutopt check``: surface and layout counts, and whether the initial embedding is usable."""

from __future__ import annotations

import argparse
import json

from layoutopt.cli.options import add_mesh_layout, add_w_align, config_from, load_inputs


def register(sub) -> None:
    c = sub.add_parser(
        "check", help="print surface and layout counts and whether the embedding is usable"
    )
    add_mesh_layout(c)
    add_w_align(c)
    c.add_argument("--json", action="store_true", help="print the report as JSON")
    c.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from layoutopt.energy.objective import Objective

    mesh, layout, emb = load_inputs(args)
    ev = Objective(mesh, config_from(args).weights).evaluate(emb, grad=False)
    paths = emb.paths
    verdict = {
        "valid": ev.valid,
        "reason": ev.reason,
        "energy": ev.energy if ev.valid else None,
        "terms": ev.terms if ev.valid else None,
        "segments": layout.num_segments,
        "edge_crossings": int(len(paths.edges)),
        "vertex_passages": int((paths.vertex >= 0).sum()),
        "flipped_faces": int(ev.stats.get("flipped_faces", 0)),
    }
    report = {"surface": mesh.summary(), "layout": layout.summary(), "embedding": verdict}
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        s, l = report["surface"], report["layout"]
        print(
            f"surface: {s['vertices']} vertices, {s['faces']} faces, genus {s['genus']}, "
            f"{s['boundary_loops']} boundary loops"
        )
        tj = f", {l['tjunctions']} T-junctions" if l["tjunctions"] else ""
        print(
            f"layout:  {l['corners']} corners, {l['samples']} samples, {l['arcs']} arcs, "
            f"{l['patches']} patches ({l['quad_patches']} quads){tj}, genus {l['genus']}"
        )
        state = "usable" if verdict["valid"] else f"invalid: {verdict['reason']}"
        print(f"initial embedding: {state}")
    return 0
