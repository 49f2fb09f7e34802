"""Option types and option groups shared by the commands."""

from __future__ import annotations

import argparse
import dataclasses
import math

#: What the message calls each option type.
_KIND_NAMES = {int: "an integer", float: "a number"}


def number(kind: type, low: float | None = None, strict: bool = False, high: float | None = None):
    """An argparse type: a finite ``kind`` number, ``> low`` (``strict``) or ``>= low``, ``<= high``.

    A bad value ends in argparse's one-line error and exit status 2, e.g.
    ``layoutopt optimize: error: argument --iterations: must be >= 1, got 0``.
    """

    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {_KIND_NAMES.get(kind, kind.__name__)}: {text!r}"
            ) from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if low is not None and (x <= low if strict else x < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {low}, got {text}")
        if high is not None and x > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}, got {text}")
        return x

    return parse


#: Most threads ``--threads`` accepts: more only oversubscribe (torch starts them all).
MAX_THREADS = 1024
#: Range of ``--w-align``: beyond a thousand the distortion term no longer counts.
W_ALIGN_RANGE = (0.0, 1000.0)


def add_threads(p: argparse.ArgumentParser) -> None:
    """``--threads``, which every command has (:func:`layoutopt.threads.set_threads`)."""
    p.add_argument(
        "--threads",
        type=number(int, 1, high=MAX_THREADS),
        default=1,
        help=f"threads for torch, numba and BLAS, 1 to {MAX_THREADS} (default 1; results depend "
        "on it)",
    )


def add_mesh_layout(p: argparse.ArgumentParser) -> None:
    """``--mesh``, ``--layout`` and ``--tjunctions`` (and ``--threads``)."""
    p.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    p.add_argument("--layout", required=True, help="polygon-cage OBJ, cage JSON or embedding JSON")
    add_tjunctions(p)
    add_threads(p)


def add_tjunctions(p: argparse.ArgumentParser) -> None:
    """``--tjunctions``: T-junctions of an OBJ cage (:mod:`layoutopt.layout.tjunctions`)."""
    p.add_argument(
        "--tjunctions",
        help="OBJ cage: mark T-junctions, 'auto' (every valence-3 vertex where exactly one patch "
        "goes straight on, cage angle >= 150 degrees) or node ids N,M,... (0-based cage vertices)",
    )


def add_w_align(p: argparse.ArgumentParser) -> None:
    """``--w-align``, the weight of the alignment term (Section 5.2), and ``--w-corner``, the
    weight of the corner regularizer (:mod:`layoutopt.energy.corners`)."""
    lo, hi = W_ALIGN_RANGE
    p.add_argument(
        "--w-align",
        type=number(float, lo, high=hi),
        help=f"alignment weight, {lo:g} (off) to {hi:g} (default 0.1)",
    )
    p.add_argument(
        "--w-corner",
        type=number(float, lo, high=hi),
        help=f"corner-angle regularizer weight, {lo:g} (off: the paper's energy) to {hi:g} "
        "(default 30)",
    )


def config_from(args: argparse.Namespace):
    """:class:`OptimizerConfig` with the options the user gave, the defaults elsewhere."""
    from layoutopt.optimize.optimizer import OptimizerConfig

    cfg = OptimizerConfig()
    given = {
        k: getattr(args, k)
        for k in ("iterations", "sample_spacing")
        if getattr(args, k, None) is not None
    }
    weights = cfg.weights
    for key in ("w_align", "w_corner"):
        if getattr(args, key, None) is not None:
            weights = dataclasses.replace(weights, **{key: getattr(args, key)})
    return dataclasses.replace(cfg, weights=weights, **given)


def load_inputs(args: argparse.Namespace):
    """The mesh of ``--mesh`` and the layout and embedding of ``--layout``."""
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.layout.tjunctions import parse_tjunctions
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh)
    layout, emb = load_layout(args.layout, mesh, parse_tjunctions(args.tjunctions))
    return mesh, layout, emb
