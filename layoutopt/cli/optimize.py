"""``layoutopt optimize``: optimize an embedding and write the results folder."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from layoutopt.cli.options import (
    BOUNDS,
    FEATURES_ON,
    add_deprecated,
    add_features,
    add_mesh_layout,
    add_w_align,
    config_from,
    number,
    optimizer_default,
)

#: Bound of ``--perturb``; the same as :data:`layoutopt.optimize.run.MAX_PERTURB` (not imported
#: here: building the parser must not load the library).
MAX_PERTURB = 1.0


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
    o.add_argument(
        "--iterations",
        type=BOUNDS["iterations"].parser(),
        help=optimizer_default(f"iteration cap, {BOUNDS['iterations'].text()}", "iterations"),
    )
    add_w_align(o)
    o.add_argument(
        "--sample-spacing",
        type=BOUNDS["sample_spacing"].parser(),
        help=f"arc resampling spacing on the unit-area surface, "
        f"{BOUNDS['sample_spacing'].text()} (default: from the layout, three segments on the "
        "median arc)",
    )
    o.add_argument("--seed", type=number(int, 0), default=0, help="seed of --perturb")
    o.add_argument(
        "--perturb",
        type=number(float, 0, high=MAX_PERTURB),
        default=0.0,
        help="random initial move of every node, up to this distance on the unit-area surface "
        f"(its area scaled to 1), 0 to {MAX_PERTURB:g}",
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
        type=BOUNDS["refine_iterations"].parser(),
        help=optimizer_default("iterations on the mesh after coarser levels", "refine_iterations"),
    )
    o.add_argument(
        "--resume",
        action="store_true",
        help="continue from the folder's checkpoint (same inputs and options; the iteration cap "
        "may grow); without one, start a new run",
    )
    o.add_argument(
        "--restart-other",
        action="store_true",
        help="with --resume: start over, with a notice, when the checkpoint is of another run or "
        "damaged (for pipelines) instead of refusing",
    )
    add_features(
        o,
        "the layout keeps to the surface's creases when it has some (nodes near one snap onto it "
        "and slide along it, nodes at feature corners stay put, arcs on one follow it, on every "
        "level of a coarse-to-fine run); ",
    )
    add_deprecated(o, "--crease-constraints", FEATURES_ON)
    o.add_argument("--quiet", action="store_true", help="no progress (bars, stage lines)")
    o.add_argument("--no-pictures", action="store_true", help="skip the before/after renders")
    o.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from layoutopt.layout.tjunctions import parse_tjunctions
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
        restart_other=args.restart_other,
        progress=not args.quiet,
        pictures=not args.no_pictures,
        threads=args.threads,
        tjunctions=parse_tjunctions(args.tjunctions),
        features=args.features,
        feature_angle=args.feature_angle,
    )
    return 0
