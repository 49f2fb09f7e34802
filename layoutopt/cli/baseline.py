"""``layoutopt baseline``: layouts to compare optimized ones with (paper, Section 7.5).

``baseline laplacian`` relocates the corners of a layout by tangential Laplacian smoothing over
its corner graph, the post-processing of Lyon et al. 2021
(:func:`layoutopt.quads.baselines.laplacian_smoothed`), and writes the smoothed embedding
(``laplacian.json``, ``laplacian.obj``) and ``laplacian_report.json`` into ``--out``; extract its
quads with ``layoutopt quads --embedding DIR/laplacian.json``.

``baseline quadriflow`` is the peer a user would otherwise pick: a QuadriFlow quad mesh of the
surface at a quad count (within 5%; ``--like Q.obj`` takes the count of another quad mesh),
written as OBJ in the surface file's coordinates with a JSON report beside it.
"""

from __future__ import annotations

import argparse

from layoutopt.cli.options import (
    BOUNDS,
    FEATURES_ON,
    add_deprecated,
    add_features,
    add_max_memory,
    add_mesh_layout,
    add_threads,
    feature_curves,
    number,
)


def register(sub) -> None:
    b = sub.add_parser("baseline", help="baseline layouts for comparisons (Laplacian smoothing)")
    kinds = b.add_subparsers(dest="baseline", required=True)
    lap = kinds.add_parser(
        "laplacian", help="corners smoothed towards their arc neighbours (Lyon et al. 2021)"
    )
    add_mesh_layout(lap)
    lap.add_argument("--out", required=True, help="output folder")
    lap.add_argument(
        "--rounds",
        type=BOUNDS["rounds"].parser(),
        help=f"smoothing rounds, {BOUNDS['rounds'].text()} (default 10; it stops earlier once "
        "converged or when no step keeps the arcs apart)",
    )
    lap.add_argument(
        "--step",
        type=number(float, 0, strict=True, high=1.0),
        help="fraction of the way to the neighbours' mean per round, in (0, 1] (default 0.5)",
    )
    lap.set_defaults(func=run_laplacian)
    qf = kinds.add_parser("quadriflow", help="a QuadriFlow quad mesh at a given quad count")
    qf.add_argument("--mesh", required=True, help="triangle mesh (OBJ, OFF, PLY)")
    count = qf.add_mutually_exclusive_group(required=True)
    count.add_argument("--quads", type=number(int, 1), help="target quad count")
    count.add_argument("--like", help="a quad mesh OBJ whose quad count to match")
    qf.add_argument("--out", required=True, help="output quad mesh OBJ")
    qf.add_argument("--seed", type=number(int, 0), default=0)
    add_features(
        qf,
        "QuadriFlow's preserve-sharp flag is on when the surface has creases (its edges follow "
        "them: the peer of a crease-constrained optimize); ",
    )
    add_deprecated(qf, "--sharp", FEATURES_ON)
    add_max_memory(qf)
    add_threads(qf)
    qf.set_defaults(func=run_quadriflow)


#: The files of a ``baseline laplacian`` folder; the report, written last, is its manifest.
LAPLACIAN_REPORT = "laplacian_report.json"
LAPLACIAN_FILES = ("laplacian.json", "laplacian.obj")


def run_laplacian(args: argparse.Namespace) -> int:
    from layoutopt.cli.options import load_inputs
    from layoutopt.files import StagedResult, check_output_folder
    from layoutopt.optimize.run import write_results
    from layoutopt.quads.baselines import laplacian_smoothed

    out = check_output_folder(args.out)
    _, _, emb = load_inputs(args)
    given = {k: getattr(args, k) for k in ("rounds", "step") if getattr(args, k) is not None}
    sm = laplacian_smoothed(emb, **given)
    with StagedResult(out, LAPLACIAN_REPORT, owned=LAPLACIAN_FILES) as result:
        files = write_results(sm.embedding, result.staging, "laplacian")
        result.commit(sm.report())
    stop = f"; stopped early: {sm.stopped}" if sm.stopped else ""
    kept = "; arc samples kept (as single geodesics the arcs cross)" if sm.kept_samples else ""
    print(f"{sm.rounds} smoothing rounds{kept}{stop}")
    print(f"wrote {', '.join(str(out / f) for f in [*files, LAPLACIAN_REPORT])}")
    return 0


def run_quadriflow(args: argparse.Namespace) -> int:
    from pathlib import Path

    from layoutopt.errors import MeshError
    from layoutopt.files import StagedResult, check_output_file
    from layoutopt.io import read_obj_polygons, write_mesh
    from layoutopt.limits import QUADRIFLOW_QUAD_BYTES, check_memory

    out = check_output_file(args.out)
    report = check_output_file(Path(args.out).with_suffix(".quadriflow.json"))
    quads = args.quads
    if quads is None:
        quads = len(read_obj_polygons(args.like, MeshError, "quad mesh")[1])
    # Before the imports below (torch among them: seconds), so a request that cannot fit is
    # refused at once.
    check_memory(f"QuadriFlow at {quads} quads", quads * QUADRIFLOW_QUAD_BYTES, args.max_memory)
    from layoutopt.embedding.embedding import mesh_fingerprint
    from layoutopt.quads.baselines import quadriflow_at_count
    from layoutopt.surface.mesh import load_mesh

    mesh = load_mesh(args.mesh)
    curves = feature_curves(args, mesh)
    sharp = curves is not None and curves.num_edges > 0
    Vq, Q, info = quadriflow_at_count(mesh, quads, seed=args.seed, sharp=sharp)
    # The report, written last, is the manifest: evaluate checks the mesh fingerprint with it.
    with StagedResult(out.parent, report.name, owned=(out.name,)) as result:
        write_mesh(result.path(out.name), mesh.transform.invert(Vq), Q)
        fingerprint = mesh_fingerprint(mesh)
        result.commit({"target": quads, "mesh_fingerprint": fingerprint, "sharp": sharp, **info})
    kept = "; preserve-sharp on (the surface has creases)" if sharp else ""
    print(f"wrote {out}: {len(Q)} quads for a target of {quads}{kept}")
    return 0
