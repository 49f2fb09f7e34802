"""``layoutopt check``: surface and layout counts, whether the initial embedding is usable, and
whether it needed a repair (paper Section 7.1, Appendix C) and got one."""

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
    from layoutopt.start.initial import initial_embedding

    mesh, layout, emb = load_inputs(args)
    config = config_from(args)
    objective = Objective(mesh, config.weights)
    ev = objective.evaluate(emb, grad=False)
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
    # Section 7.1 / Appendix C: what optimize would start from when the projection is invalid
    start = initial_embedding(mesh, emb, config.sample_spacing, config.segments_per_arc)
    repair = {"needed": not start.projected_valid, "succeeded": None, "error": None}
    if start.repaired:
        rep = objective.evaluate(start.embedding, grad=False)
        repair.update(succeeded=True, nodes=start.embedding.layout.num_nodes, energy=rep.energy)
    elif repair["needed"]:
        repair.update(succeeded=False, error=start.repair_error)
    report = {
        "surface": mesh.summary(),
        "layout": layout.summary(),
        "embedding": verdict,
        "repair": repair,
    }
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
        if start.repaired:
            print(
                f"repair: succeeded, arcs re-routed between the same corners ({repair['nodes']} "
                f"nodes, energy {repair['energy']:.6g}); optimize starts from it"
            )
        elif repair["needed"]:
            print(f"repair: failed: {repair['error']}")
        else:
            print("repair: not needed")
    return 0
