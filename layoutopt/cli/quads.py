"""``layoutopt quads``: the integer-grid quad mesh of an embedded quad layout (paper, Section 7.5).

One integer per chord from ``--edge-length`` or ``--quads``, or the grid sizes of the quad mesh
the layout was read from (``--sizes-from``, which reproduces its resolution); the quads are
written in the mesh file's coordinates, the chord integers and each quad's patch in a sidecar
``<out>.quads.json``.
"""

from __future__ import annotations

import argparse

from layoutopt.cli.options import add_threads, add_tjunctions, number


def register(sub) -> None:
    q = sub.add_parser("quads", help="extract a quad mesh from an embedded quad layout")
    q.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    q.add_argument(
        "--embedding", required=True, help="embedding JSON (or a polygon-cage OBJ to embed)"
    )
    q.add_argument(
        "--out",
        required=True,
        help="output quad mesh OBJ (the mesh file's coordinates); chord integers and patch ids "
        "go to the sidecar <out stem>.quads.json",
    )
    size = q.add_mutually_exclusive_group(required=True)
    size.add_argument(
        "--edge-length",
        type=number(float, 0, strict=True),
        help="target quad edge length on the unit-area surface",
    )
    size.add_argument("--quads", type=number(int, 1), help="target quad count")
    size.add_argument(
        "--sizes-from",
        help="the quad mesh OBJ the layout was read from (layoutopt layout --method from_quads, "
        "its motorcycle graph for a layout with T-junctions): reproduce its grid sizes",
    )
    size.add_argument(
        "--same-grids-as",
        help="a quad mesh this command extracted from another embedding of the same layout: "
        "the same chord integers (read from its .quads.json sidecar), for fair comparisons",
    )
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    add_tjunctions(q)
    add_threads(q)
    q.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from layoutopt.embedding.embedding import load_layout
    from layoutopt.layout.tjunctions import parse_tjunctions
    from layoutopt.quads.extract import extract_quads
    from layoutopt.quads.sizes import embedded_arc_lengths
    from layoutopt.surface.mesh import load_mesh

    # The bar shows up only when the run takes more than a second (large meshes).
    with tqdm(total=4, delay=1.0, disable=args.quiet, leave=False, unit="step") as bar:
        bar.set_description("loading", refresh=False)
        mesh = load_mesh(args.mesh)
        _, emb = load_layout(args.embedding, mesh, parse_tjunctions(args.tjunctions))
        lengths = embedded_arc_lengths(emb)
        bar.update()
        bar.set_description("chord sizes", refresh=False)
        sizes = _sizes(args, emb.layout, lengths)
        bar.update()
        bar.set_description("extracting", refresh=False)
        quads = extract_quads(emb, sizes)
        bar.update()
        bar.set_description("writing", refresh=False)
        sidecar = quads.save(args.out)
        bar.update()
    s = quads.stats
    valence = ", ".join(f"{k} of valence {v}" for v, k in s["irregular_valence"].items())
    fallback = quads.fallback_patches.tolist()
    print(f"chords: {sizes.summary()}")
    print(
        f"wrote {args.out}: {s['quads']} quads, {s['vertices']} vertices, Euler characteristic "
        f"{s['euler']}, irregular vertices: {valence or 'none'}; patches mapped with uniform "
        f"weights (cotangent map flipped): {fallback or 'none'}"
    )
    print(f"wrote {sidecar}")
    return 0


def _sizes(args: argparse.Namespace, layout, lengths):
    """The chord integers of whichever of ``--edge-length``, ``--quads``, ``--sizes-from`` or
    ``--same-grids-as`` was given."""
    from layoutopt.quads.sizes import (
        sizes_for_quad_count,
        sizes_from_edge_length,
        sizes_from_patch_grids,
        sizes_from_quad_layout,
    )

    if args.edge_length is not None:
        return sizes_from_edge_length(layout, lengths, args.edge_length)
    if args.quads is not None:
        return sizes_for_quad_count(layout, lengths, args.quads)
    if args.same_grids_as is not None:
        from layoutopt.errors import LayoutError
        from layoutopt.io import read_json
        from layoutopt.quads.extract import sidecar_path

        side = read_json(sidecar_path(args.same_grids_as), "quad sidecar", LayoutError)
        try:
            grids = side["chords"]["patch_size"]
        except (KeyError, TypeError):
            raise LayoutError(
                f"{sidecar_path(args.same_grids_as)}: no patch grids (not written by layoutopt quads)"
            ) from None
        return sizes_from_patch_grids(layout, grids, source=f"same grids as {args.same_grids_as}")
    from layoutopt.errors import MeshError
    from layoutopt.io import read_obj_polygons
    from layoutopt.layout.init import layout_from_motorcycle, layout_from_quad_mesh

    V, polys = read_obj_polygons(args.sizes_from, MeshError, "quad mesh")
    if layout.tjunctions:  # a layout with T-junctions comes from the motorcycle graph
        ql = layout_from_motorcycle(V, polys, name=args.sizes_from)
    else:
        # The embedding's layout is given; its quad mesh's base complex is only read for its
        # grid sizes, so a degenerate one (many patches per irregular vertex) is fine here.
        ql = layout_from_quad_mesh(V, polys, max_patches_per_irregular=None, name=args.sizes_from)
    return sizes_from_quad_layout(layout, ql, lengths)
