"""``layoutopt optimize``: optimize an embedding and write the results folder."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from layoutopt.cli.options import add_mesh_layout, config_from, number


def face_counts(text: str) -> tuple[int, ...]:
    """An argparse type: comma-separated face counts, each >= 4, strictly increasing."""
    try:
        counts = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of integers: {text!r}"
        ) from None
    if min(counts) < 4 or any(b <= a for a, b in zip(counts, counts[1:])):
        raise argparse.ArgumentTypeError(f"face counts must be >= 4 and increasing, got {text}")
    return counts


def face_count(text: str) -> tuple[int]:
    """An argparse type: one face count >= 4, as the one coarse level."""
    return (number(int, 4)(text),)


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
    levels = o.add_mutually_exclusive_group()
    levels.add_argument(
        "--coarse-faces",
        type=face_count,
        dest="levels",
        metavar="N",
        help="optimize on a remesh with about N faces first, then refine on the mesh",
    )
    levels.add_argument(
        "--levels",
        type=face_counts,
        metavar="N1,N2,...",
        help="coarse-to-fine face counts of the remeshes optimized before the mesh",
    )
    o.add_argument(
        "--refine-iterations",
        type=number(int, 1),
        help="iterations on the mesh after coarser levels (default 60)",
    )
    o.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    o.add_argument("--no-pictures", action="store_true", help="skip the before/after renders")
    o.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import optimize_run

    given = {k: getattr(args, k) for k in ("levels", "refine_iterations") if getattr(args, k)}
    optimize_run(
        mesh_path=args.mesh,
        layout_path=args.layout,
        out=Path(args.out),
        config=dataclasses.replace(config_from(args), **given),
        seed=args.seed,
        perturb=args.perturb,
        resume=args.resume,
        progress=not args.quiet,
        pictures=not args.no_pictures,
        threads=args.threads,
    )
    return 0
