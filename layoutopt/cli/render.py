"""``layoutopt render``: a picture of the mesh with the layout's arcs and nodes, from the front and
the side, upright (:mod:`layoutopt.camera`)."""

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
    r.add_argument(
        "--up",
        choices=("x", "y", "z", "-x", "-y", "-z"),
        help="the mesh's up axis (default: detected; y-up and z-up meshes are recognized)",
    )
    r.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from layoutopt.camera import up_vector
    from layoutopt.optimize.run import render
    from layoutopt.overlay.overlay import build_overlay
    from layoutopt.render import image_format

    image_format(args.out)  # refuse an unknown suffix before the inputs take seconds to load
    _, _, emb = load_inputs(args)
    up = None if args.up is None else up_vector(args.up)
    render(emb, Path(args.out), build_overlay(emb), up=up)
    print(f"wrote {args.out}")
    return 0
