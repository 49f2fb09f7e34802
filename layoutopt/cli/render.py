"""``layoutopt render``: a picture of the mesh with the layout's arcs and nodes."""

from __future__ import annotations

import argparse
from pathlib import Path

from layoutopt.cli.options import add_mesh_layout, load_inputs


def register(sub) -> None:
    r = sub.add_parser("render", help="render the mesh with the layout's arcs and nodes")
    add_mesh_layout(r)
    r.add_argument(
        "--out", required=True, help="output picture; its suffix names the format (.png, .jpg, ...)"
    )
    r.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import render
    from layoutopt.overlay.overlay import build_overlay
    from layoutopt.render import image_format

    image_format(args.out)  # refuse an unknown suffix before the inputs take seconds to load
    _, _, emb = load_inputs(args)
    render(emb, Path(args.out), build_overlay(emb))
    print(f"wrote {args.out}")
    return 0
