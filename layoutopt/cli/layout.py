"""``layoutopt layout``: make an initial layout cage for a mesh.

Each method is a function ``(args, mesh) -> (Vc, polys)`` (or ``(Vc, polys, tjunctions)``) in
:data:`METHODS` with its options added in :func:`register`; the cage is written in the mesh
file's own coordinates, as published layouts come, and its counts are printed. A ``.json``
``--out`` writes the cage JSON (:func:`layoutopt.io.write_cage_json`), the only form that holds
T-junctions (``--method from_quads --motorcycle``).
"""

from __future__ import annotations

import argparse

from layoutopt.cli.options import add_threads, number


def _quadriflow(args: argparse.Namespace, mesh):
    from layoutopt.layout.init import quadriflow_cage

    patches = 150 if args.patches is None else args.patches
    return quadriflow_cage(
        mesh.V, mesh.F, patches, seed=args.seed, name=args.mesh, cap=mesh.boundary_loops > 0
    )


def _auto(args: argparse.Namespace, mesh):
    from layoutopt.layout.init.auto import auto_layout
    from layoutopt.overlay.validate import cage_conflicts

    # On the unit-area, centred surface, as the library's callers run it: the layout of a mesh
    # then does not depend on the units or the placement of its file.
    target = mesh.normalized()
    lay = auto_layout(
        target.V,
        target.F,
        patches=args.patches,
        max_deviation=args.max_deviation,
        seed=args.seed,
        check=lambda Vc, polys: cage_conflicts(target, Vc, polys, transform=False),
        name=args.mesh,
    )
    valences = ", ".join(f"{c} of valence {v}" for v, c in lay.irregular_valence.items())
    print(
        f"auto layout: {lay.patches} patches (from {lay.counts['fine_quads']} QuadriFlow quads), "
        f"deviation {lay.deviation:.4f} of the diagonal (bound {lay.counts['max_deviation']:g}), "
        f"irregular corners: {valences or 'none'}"
        + ("" if lay.reached else "; the deviation bound stopped it above the patch target")
    )
    return target.transform.invert(lay.Vc), lay.polys


def _cube(args: argparse.Namespace, mesh):
    from layoutopt.layout.init import cube_cage

    return cube_cage(k=args.k, fit_to=mesh.V)


def _torus_grid(args: argparse.Namespace, mesh):
    from layoutopt.layout.init import torus_grid_cage

    return torus_grid_cage(args.k, max(3, args.k // 2), samples_per_arc=1)


#: Bounds of ``--patches`` and ``--k``: beyond them a layout has more patches than a mesh this
#: tool handles has room for (each patch needs a few dozen triangles).
MAX_PATCHES = 100_000
MAX_K = 100


def _from_quads(args: argparse.Namespace, mesh):
    from layoutopt.errors import LayoutError, MeshError
    from layoutopt.io import read_obj_polygons
    from layoutopt.layout.chords import arc_chords, chord_equations
    from layoutopt.layout.init import layout_from_motorcycle, layout_from_quad_mesh
    from layoutopt.layout.layout import Layout

    if args.from_quads is None:
        raise LayoutError("--method from_quads needs --from-quads Q.obj")
    V, polys = read_obj_polygons(args.from_quads, MeshError, "quad mesh")
    # --spacing is in unit-area units, like the optimizer's sample spacing.
    spacing = None if args.spacing is None else args.spacing / mesh.normalized().transform.scale
    make = layout_from_motorcycle if args.motorcycle else layout_from_quad_mesh
    ql = make(V, polys, spacing=spacing, name=args.from_quads)
    layout = Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)
    chord, chords = arc_chords(layout)
    c = ql.counts
    valence = ", ".join(f"{k} of valence {v}" for v, k in ql.irregular_valence.items())
    extra = ""
    if args.motorcycle:
        equations = len(chord_equations(layout, chord, chords))
        extra = (
            f", {c['tjunctions']} T-junctions ({equations} side equations), "
            f"{c['thin_patches']} patches one quad wide"
        )
    print(
        f"{args.from_quads}: {c['quads']} quads, {c['irregular']} irregular vertices "
        f"({valence or 'none'}); layout: {c['corners']} corners, {c['arcs']} arcs, "
        f"{c['patches']} patches, {chords} chords{extra}"
    )
    return ql.Vc, ql.polygons, ql.tjunctions


#: Layout methods by name.
METHODS = {
    "auto": _auto,
    "quadriflow": _quadriflow,
    "cube": _cube,
    "torus_grid": _torus_grid,
    "from_quads": _from_quads,
}


def register(sub) -> None:
    p = sub.add_parser("layout", help="make an initial layout cage for a mesh")
    p.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    p.add_argument("--out", required=True, help="output cage OBJ (the mesh file's coordinates)")
    p.add_argument("--method", default="auto", choices=sorted(METHODS))
    p.add_argument(
        "--patches",
        type=number(int, 1, high=MAX_PATCHES),
        help=f"auto, quadriflow: target patch count, 1 to {MAX_PATCHES} (default 150)",
    )
    p.add_argument(
        "--max-deviation",
        type=number(float),
        help="auto: largest surface-to-cage distance relative to the bounding-box diagonal "
        "(default 0.05)",
    )
    p.add_argument(
        "--k",
        type=number(int, 1, high=MAX_K),
        default=1,
        help=f"cube: patches per side; torus_grid: n (1 to {MAX_K})",
    )
    p.add_argument(
        "--perturb",
        type=number(float, 0, high=1.0),
        default=0.0,
        help="random corner displacement relative to the mean arc chord, 0 to 1",
    )
    p.add_argument("--seed", type=number(int, 0), default=0)
    p.add_argument(
        "--from-quads", help="from_quads: a closed pure-quad mesh OBJ whose base complex to take"
    )
    p.add_argument(
        "--motorcycle",
        action="store_true",
        help="from_quads: the motorcycle graph (trails stopped at the first one they hit: fewer "
        "patches, with T-junctions; needs a .json --out) instead of the base complex",
    )
    p.add_argument(
        "--spacing",
        type=number(float, 0, strict=True),
        help="from_quads: arc sample spacing on the unit-area surface (default: keep every "
        "quad vertex)",
    )
    add_threads(p)
    p.set_defaults(func=run)


def make_cage(args: argparse.Namespace):
    """The cage of ``args.method`` for ``args.mesh``, perturbed by ``args.perturb``: ``(Vc,
    polys, tjunctions, boundary_loops)`` (``boundary_loops``: the mesh's boundary loop count)."""
    from layoutopt.layout.init import perturb_cage
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh, normalize=False)
    Vc, polys, *rest = METHODS[args.method](args, mesh)
    if args.perturb > 0:
        Vc = perturb_cage(Vc, polys, args.perturb, args.seed)
    return Vc, polys, rest[0] if rest else {}, mesh.boundary_loops


def run(args: argparse.Namespace) -> int:
    from layoutopt.errors import LayoutError
    from layoutopt.io import write_cage_json
    from layoutopt.layout.cage import check_cage, save_cage
    from layoutopt.layout.layout import Layout

    as_json = args.out.lower().endswith(".json")
    if args.motorcycle and args.method != "from_quads":
        raise LayoutError("--motorcycle applies to --method from_quads")
    if args.motorcycle and not as_json:
        raise LayoutError(
            f"{args.out}: a motorcycle layout has T-junctions, which only a cage JSON holds; "
            "give --out a .json name"
        )
    Vc, polys, tjunctions, loops = make_cage(args)
    counts = check_cage(Vc, polys, name=args.out, boundary_loops=loops or None)
    if as_json:
        # the T-junction list is valid
        Layout(len(Vc), polys, allow_boundary=loops > 0, tjunctions=tjunctions)
        write_cage_json(args.out, Vc, polys, tjunctions)
    else:
        save_cage(args.out, Vc, polys)
    tj = f" ({len(tjunctions)} T-junctions)" if tjunctions else ""
    print(
        f"wrote {args.out}: {counts['corners']} corners{tj}, {counts['arcs']} arcs, "
        f"{counts['faces']} patches, genus {counts['genus']}"
    )
    return 0
