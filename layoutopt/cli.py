"""Command line: ``layoutopt check | render | optimize``.

Bad input (missing file, unreadable or non-manifold mesh, a layout that is not a valid cell
complex or whose genus differs from the surface's, an invalid embedding) prints one line on
stderr naming the problem and exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from layoutopt.errors import LayoutoptError

EXIT_BAD_INPUT = 2


def _load(args: argparse.Namespace):
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh)
    layout, emb = load_layout(args.layout, mesh)
    return mesh, layout, emb


def cmd_check(args: argparse.Namespace) -> int:
    from layoutopt.energy.objective import Objective

    mesh, layout, emb = _load(args)
    ev = Objective(mesh).evaluate(emb, grad=False)
    paths = emb.paths
    verdict = {
        "valid": ev.valid,
        "reason": ev.reason,
        "energy": ev.energy if ev.valid else None,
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
        print(
            f"layout:  {l['corners']} corners, {l['samples']} samples, {l['arcs']} arcs, "
            f"{l['patches']} patches ({l['quad_patches']} quads), genus {l['genus']}"
        )
        state = "usable" if verdict["valid"] else f"invalid: {verdict['reason']}"
        print(f"initial embedding: {state}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import render

    _, _, emb = _load(args)
    render(emb, Path(args.out))
    print(f"wrote {args.out}")
    return 0


def cmd_optimize(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import optimize_run

    optimize_run(
        mesh_path=args.mesh,
        layout_path=args.layout,
        out=Path(args.out),
        iterations=args.iterations,
        w_align=args.w_align,
        sample_spacing=args.sample_spacing,
        seed=args.seed,
        perturb=args.perturb,
        resume=args.resume,
        progress=not args.quiet,
        pictures=not args.no_pictures,
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="layoutopt", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser(
        "check", help="print surface and layout counts and whether the embedding is usable"
    )
    c.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    c.add_argument("--layout", required=True, help="polygon-cage OBJ or embedding JSON")
    c.add_argument("--json", action="store_true", help="print the report as JSON")
    c.set_defaults(func=cmd_check)

    r = sub.add_parser("render", help="render the mesh with the layout's arcs and nodes to PNG")
    r.add_argument("--mesh", required=True)
    r.add_argument("--layout", required=True)
    r.add_argument("--out", required=True, help="output PNG")
    r.set_defaults(func=cmd_render)

    o = sub.add_parser("optimize", help="optimize the embedding; write results to a folder")
    o.add_argument("--mesh", required=True)
    o.add_argument("--layout", required=True, help="polygon-cage OBJ or embedding JSON")
    o.add_argument("--out", required=True, help="output folder")
    o.add_argument("--iterations", type=int, default=200)
    o.add_argument("--w-align", type=float, default=0.1, help="alignment weight (0 disables it)")
    o.add_argument(
        "--sample-spacing",
        type=float,
        default=0.03,
        help="arc resampling spacing (unit-area surface)",
    )
    o.add_argument("--seed", type=int, default=0, help="seed of --perturb")
    o.add_argument("--perturb", type=float, default=0.0, help="random initial node displacement")
    o.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    o.add_argument("--no-pictures", action="store_true", help="skip the before/after renders")
    o.set_defaults(func=cmd_optimize)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (LayoutoptError, OSError) as exc:
        # OSError: an unwritable output folder, a full disk, a file that is a folder...
        print(f"layoutopt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
