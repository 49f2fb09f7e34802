"""Command line: ``layoutopt check | render``.

Bad input (missing file, unreadable or non-manifold mesh, a layout that is not a valid cell
complex or whose genus differs from the surface's, an invalid embedding) prints one line on
stderr naming the problem and exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import LayoutoptError

EXIT_BAD_INPUT = 2


def _load(args: argparse.Namespace):
    from .embedding import load_layout
    from .mesh import load_mesh

    mesh = load_mesh(args.mesh)
    layout, emb = load_layout(args.layout, mesh)
    return mesh, layout, emb


def cmd_check(args: argparse.Namespace) -> int:
    from .validity import check_embedding

    mesh, layout, emb = _load(args)
    verdict = check_embedding(emb)
    report = {
        "surface": mesh.summary(),
        "layout": layout.summary(),
        "embedding": verdict,
    }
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
    from .render import render_embedding

    _, _, emb = _load(args)
    render_embedding(emb, Path(args.out))
    print(f"wrote {args.out}")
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
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except LayoutoptError as exc:
        print(f"layoutopt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
