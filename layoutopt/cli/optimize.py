"""``layoutopt optimize``: optimize an embedding and write the results folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from layoutopt.cli.options import add_mesh_layout, config_from, number


def register(sub) -> None:
    o = sub.add_parser("optimize", help="optimize the embedding; write results to a folder")
    add_mesh_layout(o)
    o.add_argument("--out", required=True, help="output folder")
    o.add_argument("--iterations", type=number(int, 1), help="iteration cap (default 200)")
    o.add_argument(
        "--w-align", type=number(float, 0), help="alignment weight, 0 disables it (default 0.1)"
    )
    o.add_argument(
        "--sample-spacing",
        type=number(float, 0, strict=True),
        help="arc resampling spacing on the unit-area surface (default 0.03)",
    )
    o.add_argument("--seed", type=number(int, 0), default=0, help="seed of --perturb")
    o.add_argument(
        "--perturb",
        type=number(float, 0, high=1.0),
        default=0.0,
        help="random initial node displacement, at most this far (unit-area units, <= 1)",
    )
    o.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    o.add_argument("--no-pictures", action="store_true", help="skip the before/after renders")
    o.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import optimize_run

    optimize_run(
        mesh_path=args.mesh,
        layout_path=args.layout,
        out=Path(args.out),
        config=config_from(args),
        seed=args.seed,
        perturb=args.perturb,
        resume=args.resume,
        progress=not args.quiet,
        pictures=not args.no_pictures,
        threads=args.threads,
    )
    return 0
