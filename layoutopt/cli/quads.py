"""``layoutopt quads``: the integer-grid quad mesh of an embedded quad layout (paper, Section 7.5).

One integer per chord from ``--edge-length`` or ``--quads``, or the grid sizes of the quad mesh
the layout was read from (``--sizes-from``, which reproduces its resolution); the quads are
written in the mesh file's coordinates, the chord integers and each quad's patch in a sidecar
``<out>.quads.json``.
"""

from __future__ import annotations

import argparse
import sys

from layoutopt.cli.options import (
    add_features,
    add_max_memory,
    add_threads,
    add_tjunctions,
    feature_curves,
    number,
)


def register(sub) -> None:
    q = sub.add_parser("quads", help="extract a quad mesh from an embedded quad layout")
    q.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    q.add_argument(
        "--embedding", required=True, help="embedding JSON (or a polygon-cage OBJ to embed)"
    )
    q.add_argument(
        "--out",
        required=True,
        help="output quad mesh (the mesh file's coordinates), its suffix the format: .obj "
        "(g patch_<id> groups), .ply (patch id face property), .vtk or .vtu (patch id and quad "
        "quality as cell data); chord integers and patch ids go to <out stem>.quads.json",
    )
    add_size_options(q, required=True)
    q.add_argument(
        "--quantize",
        action="store_true",
        help="after the chord integers are fixed, optimize the embedding again with each patch's "
        "domain fixed to its grid of square cells, and extract from that; the re-optimized "
        "embedding goes to <out stem>.quantized.json, the stage's energies to the sidecar",
    )
    q.add_argument(
        "--quantize-iterations",
        type=number(int, 1),
        help="iterations of the quantized stage (default: layoutopt.quads.quantize.ITERATIONS)",
    )
    q.add_argument(
        "--quantize-cell",
        choices=("patch", "common"),
        default="patch",
        help="square cells that keep each patch's area (patch, the default) or one size for "
        "all (common)",
    )
    q.add_argument(
        "--quantize-blend",
        type=number(float, 0, high=1),
        help="weight of the grid domains against the free rectangles, 0 to 1 (default: "
        "layoutopt.quads.quantize.BLEND)",
    )
    q.add_argument(
        "--relax",
        type=number(int, 0, high=1000),
        help="rounds of guarded tangential relaxation of the quad mesh on the surface, 0 to 1000 "
        "(default: layoutopt.quads.relax.ROUNDS; connectivity and chord integers unchanged; "
        "correspond --quads does not relax, its meshes must keep corresponding vertices)",
    )
    add_features(
        q, "report the share of the creases on quad edges when the surface has some; ", edges=True
    )
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    add_max_memory(q)
    add_tjunctions(q)
    add_threads(q)
    q.set_defaults(func=run)


def add_size_options(parser, required: bool) -> None:
    """The chord-integer options (``--edge-length``, ``--quads``, ``--sizes-from``,
    ``--same-grids-as``), one of which picks the grid sizes; :func:`sizes_from_args` reads them.
    ``quads`` requires one; ``correspond`` and ``collection`` extract quads only when one is
    given."""
    size = parser.add_mutually_exclusive_group(required=required)
    size.add_argument(
        "--edge-length",
        type=number(float, 0, strict=True),
        help="target quad edge length on the unit-area surface",
    )
    size.add_argument(
        "--quads",
        type=number(int, 1),
        help="target quad count: the chord integers that best fit the patches' sides with a "
        "count within 2%% of it (where the chords cannot, one line names the nearest counts and "
        "the nearer is used)",
    )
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


def run(args: argparse.Namespace) -> int:
    # Before the imports below (torch among them: seconds), so a request that cannot fit is
    # refused at once.
    check_requested_quads(args)
    from tqdm import tqdm

    from layoutopt.embedding.embedding import load_layout
    from layoutopt.files import check_output_file
    from layoutopt.formats import polygon_mesh_format
    from layoutopt.layout.tjunctions import parse_tjunctions
    from layoutopt.limits import QUAD_BYTES, check_memory
    from layoutopt.quads.extract import extract_quads, sidecar_path
    from layoutopt.quads.quantize import BLEND, ITERATIONS, quantized_path, quantized_stage
    from layoutopt.quads.relax import ROUNDS, relax_quads
    from layoutopt.quads.sizes import embedded_arc_lengths
    from layoutopt.surface.mesh import load_mesh

    polygon_mesh_format(args.out, "quad mesh")  # an unknown suffix is refused before any work
    check_output_file(args.out)
    check_output_file(sidecar_path(args.out))
    if args.quantize:
        check_output_file(quantized_path(args.out))
    # The bar shows up only when the run takes more than a second (large meshes).
    with tqdm(total=4, delay=1.0, disable=args.quiet, leave=False, unit="step") as bar:
        bar.set_description("loading", refresh=False)
        mesh = load_mesh(args.mesh)
        _, emb = load_layout(args.embedding, mesh, parse_tjunctions(args.tjunctions))
        curves = feature_curves(args, mesh)  # a bad --features list is refused before any work
        lengths = embedded_arc_lengths(emb)
        bar.update()
        bar.set_description("chord sizes", refresh=False)
        sizes = sizes_from_args(args, emb, lengths)
        # The exact count of any size source (--sizes-from, --same-grids-as too), in Python
        # integers: a sidecar's grids may be absurd, and int64 products would wrap.
        count = sum(int(n) * int(m) for n, m in sizes.patch_size.tolist())
        check_memory(f"{count} quads", count * QUAD_BYTES, args.max_memory)
        bar.update()
        stage = None
        if args.quantize:
            bar.set_description("quantized stage", refresh=False)
            iterations = args.quantize_iterations or ITERATIONS
            blend = BLEND if args.quantize_blend is None else args.quantize_blend
            stage = quantized_stage(emb, sizes, iterations, args.quantize_cell, blend)
            emb, sizes = stage.embedding, stage.sizes
        bar.set_description("extracting", refresh=False)
        quads = extract_quads(emb, sizes)
        rounds = ROUNDS if args.relax is None else args.relax
        quads.stats["relax"] = {"rounds": 0}
        if rounds:
            bar.set_description("relaxing", refresh=False)
            relaxed = relax_quads(quads.V, quads.Q, emb.mesh, rounds)
            quads.V = relaxed.V
            quads.stats["relax"] = relaxed.report()
        creases = crease_check(quads, mesh, curves)
        if creases is not None:
            quads.stats["creases"] = creases
        bar.update()
        bar.set_description("writing", refresh=False)
        # The re-optimized embedding is part of the result: one commit with the quads and the
        # sidecar, and a rerun without --quantize removes an earlier one.
        quantized = quantized_path(args.out).name
        extra = {}
        if stage is not None:
            quads.stats["quantized_stage"] = stage.report()
            extra[quantized] = emb.save
        sidecar = quads.save(args.out, extra=extra, owned=(quantized,))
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
    if creases is not None:
        print(
            f"creases: {creases['coverage']:.1%} of their length on quad edges, "
            f"{creases['straddling']} quad(s) straddling one"
        )
    if rounds:
        moved = quads.stats["relax"]["moved"]
        print(f"relaxed: {rounds} round(s), vertices moved per round {min(moved)} to {max(moved)}")
    if stage is not None:
        r = stage.report()
        print(
            f"quantized stage: {r['iterations']} iterations, energy {r['energy_before']:.6g} -> "
            f"{r['energy_after']:.6g} (free rectangles {r['free_energy_before']:.6g} -> "
            f"{r['free_energy_after']:.6g}), {r['seconds']:.1f} s; wrote {quantized_path(args.out)}"
        )
    print(f"wrote {sidecar}")
    return 0


def crease_check(quads, mesh, curves) -> dict | None:
    """The share of the length of the feature curves ``curves`` of ``mesh`` on quad edges and the number of
    quads a crease runs through (:func:`~layoutopt.quads.features.feature_summary`); None
    without curves (``--no-features``, or a surface without creases)."""
    from layoutopt.quads.features import feature_summary

    if curves is None:
        return None
    s = feature_summary(quads.V, quads.Q, mesh.V, curves)
    if s["feature_coverage"] is None:
        return None
    return {"coverage": s["feature_coverage"], "straddling": s["straddling"]}


def check_requested_quads(args: argparse.Namespace) -> None:
    """Refuse a ``--quads`` or ``--edge-length`` whose quads cannot fit in memory, before any
    work: on the unit-area surface an edge length ``h`` makes about ``1 / h^2`` quads."""
    from layoutopt.limits import QUAD_BYTES, check_memory

    if args.quads is not None:
        check_memory(f"--quads {args.quads}", args.quads * QUAD_BYTES, args.max_memory)
    if args.edge_length is not None:
        quads = 1.0 / args.edge_length**2
        check_memory(
            f"--edge-length {args.edge_length:g} (about {quads:.3g} quads)",
            quads * QUAD_BYTES,
            args.max_memory,
        )


def sizes_from_args(args: argparse.Namespace, emb, lengths, prog: str = "quads"):
    """The chord integers of whichever of ``--edge-length``, ``--quads``, ``--sizes-from`` or
    ``--same-grids-as`` was given (:func:`add_size_options`), for the layout of ``emb``, fitted to
    the arc lengths ``lengths`` (``correspond`` and ``collection`` pass the mean over their
    surfaces); ``prog`` names the command in the line printed when ``--quads`` falls back to the
    nearest count."""
    from layoutopt.quads.sizes import (
        QuadCountError,
        sizes_fitted_to_quad_count,
        sizes_from_edge_length,
        sizes_from_quad_layout,
    )

    layout = emb.layout
    if args.edge_length is not None:
        return sizes_from_edge_length(layout, lengths, args.edge_length)
    if args.quads is not None:
        try:
            return sizes_fitted_to_quad_count(layout, lengths, args.quads)
        except QuadCountError as exc:
            # Say so in one line and go on with the nearer count: a pipeline keeps running.
            print(f"layoutopt {prog}: {exc}; using {exc.nearest.num_quads}", file=sys.stderr)
            return exc.nearest
    if args.same_grids_as is not None:
        from layoutopt.embedding.embedding import mesh_fingerprint
        from layoutopt.quads.sidecar import sidecar_sizes

        return sidecar_sizes(args.same_grids_as, layout, mesh_fingerprint(emb.mesh))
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
