"""``layoutopt layout``: make an initial layout cage for a mesh.

The methods are the library's (:func:`layoutopt.start.methods.make_layout`), their options
added in :func:`register`. The mesh is read in its file's own coordinates, so the cage comes and
is written in them, as published layouts come, and its counts are printed. A ``.json``
``--out`` writes the cage JSON (:func:`layoutopt.io.write_cage_json`), the only form that holds
T-junctions (``--method from_quads --motorcycle``, ``--method auto --local-chords``).
"""

from __future__ import annotations

import argparse

from layoutopt.cli.options import (
    BOUNDS,
    FEATURES_ON,
    add_deprecated,
    add_features,
    add_threads,
    number,
)
from layoutopt.start.methods import METHODS, method_options


def register(sub) -> None:
    p = sub.add_parser("layout", help="make an initial layout cage for a mesh")
    p.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    p.add_argument(
        "--out",
        required=True,
        help="output cage (the mesh file's coordinates), its suffix the format: .obj or .json "
        "(read back by --layout), .ply, .vtk or .vtu (patch id per face, for viewers)",
    )
    p.add_argument("--method", default="auto", choices=sorted(METHODS))
    p.add_argument(
        "--patches",
        type=BOUNDS["patches"].parser(),
        help=f"auto, quadriflow: target patch count, {BOUNDS['patches'].text()} (default 150)",
    )
    p.add_argument(
        "--max-deviation",
        type=number(float),
        help="auto: largest surface-to-cage distance relative to the bounding-box diagonal "
        "(default 0.05)",
    )
    p.add_argument(
        "--local-chords",
        action="store_true",
        help="auto: merge pairs of quads into 2 x 1 patches with T-junctions where that splits "
        "the layout's global chords into local ones (more freedom for quads --quads; needs a "
        ".json --out)",
    )
    add_features(
        p,
        "auto: the cage follows the surface's creases (its edges lie on them, every "
        "feature corner is a corner) when it has some; ",
    )
    add_deprecated(p, "--creases", FEATURES_ON)
    p.add_argument(
        "--k",
        type=BOUNDS["k"].parser(),
        default=1,
        help=f"cube: patches per side; torus_grid: n ({BOUNDS['k'].text()})",
    )
    p.add_argument(
        "--perturb",
        type=BOUNDS["perturb"].parser(),
        default=0.0,
        help="random corner displacement relative to the mean arc chord, "
        f"{BOUNDS['perturb'].text()}",
    )
    p.add_argument("--seed", type=number(int, 0), default=0)
    p.add_argument(
        "--from-quads", help="from_quads: a closed pure-quad mesh OBJ whose base complex to take"
    )
    p.add_argument(
        "--cage", help="file: your polygon-cage OBJ or cage JSON (the mesh file's coordinates)"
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


#: Per method with a ``path`` option: the ``args`` attribute that gives it, and the usage
#: shown when it is missing.
PATH_OPTIONS = {
    "from_quads": ("from_quads", "--from-quads Q.obj"),
    "file": ("cage", "--cage C.obj"),
}


#: Flags whose layouts have T-junctions: the ``args`` attribute, the method it applies to, and
#: what the refusal of an OBJ ``--out`` calls the layout.
TJUNCTION_FLAGS = (
    ("motorcycle", "from_quads", "a motorcycle layout"),
    ("local_chords", "auto", "a layout with local chords"),
)


def make_cage(args: argparse.Namespace):
    """The cage of ``args.method`` for ``args.mesh``, perturbed by ``args.perturb``, in the mesh
    file's coordinates, and the mesh's boundary loop count."""
    from layoutopt.errors import LayoutError
    from layoutopt.start.methods import make_layout
    from layoutopt.surface.mesh import load_mesh

    options = {}
    for name in method_options(args.method):
        attr = PATH_OPTIONS[args.method][0] if name == "path" else name
        value = getattr(args, attr)
        if name == "path" and value is None:
            raise LayoutError(f"--method {args.method} needs {PATH_OPTIONS[args.method][1]}")
        if value is not None:
            options[name] = value
    mesh = load_mesh(args.mesh, normalize=False)
    cage = make_layout(mesh, args.method, perturb=args.perturb, seed=args.seed, **options)
    if cage.note:
        print(cage.note)
    return cage, mesh.boundary_loops


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from layoutopt.errors import LayoutError
    from layoutopt.formats import polygon_mesh_format, write_polygon_mesh
    from layoutopt.layout.cage import check_cage
    from layoutopt.layout.layout import Layout
    from layoutopt.start.cage import FILE_FRAME

    # an unknown suffix is refused before any work
    fmt = polygon_mesh_format(args.out, "layout", also=(".json",))
    as_json = fmt == ".json"
    for flag, method, what in TJUNCTION_FLAGS:
        if getattr(args, flag) and args.method != method:
            raise LayoutError(f"--{flag.replace('_', '-')} applies to --method {method}")
        if getattr(args, flag) and not as_json:
            raise LayoutError(
                f"{args.out}: {what} has T-junctions, which only a cage JSON holds; give --out a "
                ".json name"
            )
    cage, loops = make_cage(args)
    Vc, polys, tjunctions = cage.vertices, cage.polygons, cage.tjunctions
    counts = check_cage(Vc, polys, name=args.out, boundary_loops=loops or None)
    if as_json:
        # the T-junction list is valid
        Layout(len(Vc), polys, allow_boundary=loops > 0, tjunctions=tjunctions)
    if fmt in (".json", ".obj"):
        cage.save(args.out)
    else:  # for viewers: the patch id per face
        write_polygon_mesh(args.out, cage.in_frame(FILE_FRAME), polys, patch=np.arange(len(polys)))
    tj = f" ({len(tjunctions)} T-junctions)" if tjunctions else ""
    print(
        f"wrote {args.out}: {counts['corners']} corners{tj}, {counts['arcs']} arcs, "
        f"{counts['faces']} patches, genus {counts['genus']}"
    )
    return 0
