"""Command line: ``layoutopt check | render | optimize``.

Bad input (missing file, unreadable or non-manifold mesh, a layout that is not a valid cell
complex or whose genus differs from the surface's, an invalid embedding, an out-of-range option)
prints one line on stderr naming the problem and exits with status 2; no traceback.

Options that tune the method default to ``None`` here and are passed on only when given, so the
defaults live in one place (:class:`~layoutopt.optimize.optimizer.OptimizerConfig`).

The commands import the library when they run, not when the parser is built: torch and numba
take a second or two to load, which ``--help`` and argument errors should not pay.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from layoutopt.errors import LayoutoptError

EXIT_BAD_INPUT = 2


def _number(kind: type, low: float | None = None, strict: bool = False, high: float | None = None):
    """An argparse type: a finite ``kind`` number, ``> low`` (``strict``) or ``>= low``, ``<= high``."""

    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a {kind.__name__}: {text!r}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if low is not None and (x <= low if strict else x < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {low}, got {text}")
        if high is not None and x > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}, got {text}")
        return x

    return parse


def _config(args: argparse.Namespace):
    """:class:`OptimizerConfig` with the options the user gave, the defaults elsewhere."""
    from layoutopt.optimize.optimizer import OptimizerConfig

    cfg = OptimizerConfig()
    given = {
        k: getattr(args, k)
        for k in ("iterations", "sample_spacing")
        if getattr(args, k, None) is not None
    }
    weights = cfg.weights
    if getattr(args, "w_align", None) is not None:
        weights = dataclasses.replace(weights, w_align=args.w_align)
    return dataclasses.replace(cfg, weights=weights, **given)


def _load(args: argparse.Namespace):
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh)
    layout, emb = load_layout(args.layout, mesh)
    return mesh, layout, emb


def cmd_check(args: argparse.Namespace) -> int:
    from layoutopt.energy.objective import Objective

    mesh, layout, emb = _load(args)
    ev = Objective(mesh, _config(args).weights).evaluate(emb, grad=False)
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
        print(
            f"layout:  {l['corners']} corners, {l['samples']} samples, {l['arcs']} arcs, "
            f"{l['patches']} patches ({l['quad_patches']} quads), genus {l['genus']}"
        )
        state = "usable" if verdict["valid"] else f"invalid: {verdict['reason']}"
        print(f"initial embedding: {state}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import render
    from layoutopt.overlay.overlay import build_overlay

    _, _, emb = _load(args)
    render(emb, Path(args.out), build_overlay(emb))
    print(f"wrote {args.out}")
    return 0


def cmd_optimize(args: argparse.Namespace) -> int:
    from layoutopt.optimize.run import optimize_run

    optimize_run(
        mesh_path=args.mesh,
        layout_path=args.layout,
        out=Path(args.out),
        config=_config(args),
        seed=args.seed,
        perturb=args.perturb,
        resume=args.resume,
        progress=not args.quiet,
        pictures=not args.no_pictures,
        threads=args.threads,
    )
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    p.add_argument("--layout", required=True, help="polygon-cage OBJ or embedding JSON")
    p.add_argument(
        "--threads",
        type=_number(int, 1),
        default=1,
        help="threads for torch, numba and BLAS (default 1; results depend on it)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="layoutopt", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser(
        "check", help="print surface and layout counts and whether the embedding is usable"
    )
    _common(c)
    c.add_argument("--w-align", type=_number(float, 0), help="alignment weight of the energy")
    c.add_argument("--json", action="store_true", help="print the report as JSON")
    c.set_defaults(func=cmd_check)

    r = sub.add_parser("render", help="render the mesh with the layout's arcs and nodes to PNG")
    _common(r)
    r.add_argument("--out", required=True, help="output PNG")
    r.set_defaults(func=cmd_render)

    o = sub.add_parser("optimize", help="optimize the embedding; write results to a folder")
    _common(o)
    o.add_argument("--out", required=True, help="output folder")
    o.add_argument("--iterations", type=_number(int, 1), help="iteration cap (default 200)")
    o.add_argument(
        "--w-align", type=_number(float, 0), help="alignment weight, 0 disables it (default 0.1)"
    )
    o.add_argument(
        "--sample-spacing",
        type=_number(float, 0, strict=True),
        help="arc resampling spacing on the unit-area surface (default 0.03)",
    )
    o.add_argument("--seed", type=_number(int, 0), default=0, help="seed of --perturb")
    o.add_argument(
        "--perturb",
        type=_number(float, 0, high=1.0),
        default=0.0,
        help="random initial node displacement, at most this far (unit-area units, <= 1)",
    )
    o.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    o.add_argument("--no-pictures", action="store_true", help="skip the before/after renders")
    o.set_defaults(func=cmd_optimize)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        from layoutopt.threads import set_threads

        set_threads(args.threads)
        return args.func(args)
    except (LayoutoptError, OSError) as exc:
        # OSError: an unwritable output folder, a full disk, a file that is a folder...
        print(f"layoutopt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
