"""``layoutopt layout``: make an initial layout cage for a mesh.

Each method is a function ``(args, mesh) -> (Vc, polys)`` in :data:`METHODS` with its options
added in :func:`register`; the cage is written in the mesh file's own coordinates, as published
layouts come, and its counts are printed.
"""

from __future__ import annotations

import argparse

from layoutopt.cli.options import add_threads, number


def _quadriflow(args: argparse.Namespace, mesh):
    from layoutopt.layout.init import quadriflow_cage

    patches = 150 if args.patches is None else args.patches
    return quadriflow_cage(mesh.V, mesh.F, patches, seed=args.seed, name=args.mesh)


def _auto(args: argparse.Namespace, mesh):
    from layoutopt.layout.init.auto import auto_layout
    from layoutopt.overlay.validate import cage_conflicts

    target = mesh.normalized()
    lay = auto_layout(
        mesh.V,
        mesh.F,
        patches=args.patches,
        max_deviation=args.max_deviation,
        seed=args.seed,
        check=lambda Vc, polys: cage_conflicts(target, Vc, polys),
        name=args.mesh,
    )
    valences = ", ".join(f"{c} of valence {v}" for v, c in lay.irregular_valence.items())
    print(
        f"auto layout: {lay.patches} patches (from {lay.counts['fine_quads']} QuadriFlow quads), "
        f"deviation {lay.deviation:.4f} of the diagonal (bound {lay.counts['max_deviation']:g}), "
        f"irregular corners: {valences or 'none'}"
        + ("" if lay.reached else "; the deviation bound stopped it above the patch target")
    )
    return lay.Vc, lay.polys


def _cube(args: argparse.Namespace, mesh):
    from layoutopt.layout.init import cube_cage

    return cube_cage(k=args.k, fit_to=mesh.V)


def _torus_grid(args: argparse.Namespace, mesh):
    from layoutopt.layout.init import torus_grid_cage

    return torus_grid_cage(args.k, max(3, args.k // 2), samples_per_arc=1)


#: Layout methods by name.
METHODS = {"quadriflow": _quadriflow, "cube": _cube, "torus_grid": _torus_grid, "auto": _auto}


def register(sub) -> None:
    p = sub.add_parser("layout", help="make an initial layout cage for a mesh")
    p.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    p.add_argument("--out", required=True, help="output cage OBJ (the mesh file's coordinates)")
    p.add_argument("--method", default="auto", choices=sorted(METHODS))
    p.add_argument(
        "--patches",
        type=number(int, 1),
        help="target patch count (default 150)",
    )
    p.add_argument(
        "--max-deviation",
        type=number(float),
        help="auto: largest surface-to-cage distance relative to the bounding-box diagonal "
        "(default 0.05)",
    )
    p.add_argument(
        "--k", type=number(int, 1), default=1, help="cube: patches per side; torus_grid: n"
    )
    p.add_argument(
        "--perturb",
        type=number(float, 0),
        default=0.0,
        help="random corner displacement, relative to the mean arc chord",
    )
    p.add_argument("--seed", type=number(int, 0), default=0)
    add_threads(p)
    p.set_defaults(func=run)


def make_cage(args: argparse.Namespace):
    """The cage of ``args.method`` for ``args.mesh``, perturbed by ``args.perturb``."""
    from layoutopt.layout.init import perturb_cage
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh, normalize=False)
    Vc, polys = METHODS[args.method](args, mesh)
    if args.perturb > 0:
        Vc = perturb_cage(Vc, polys, args.perturb, args.seed)
    return Vc, polys


def run(args: argparse.Namespace) -> int:
    from layoutopt.layout.cage import check_cage, save_cage

    Vc, polys = make_cage(args)
    counts = check_cage(Vc, polys, name=args.out)
    save_cage(args.out, Vc, polys)
    print(
        f"wrote {args.out}: {counts['corners']} corners, {counts['arcs']} arcs, "
        f"{counts['faces']} patches, genus {counts['genus']}"
    )
    return 0
