"""``layoutopt correspond`` and ``layoutopt transfer``: one layout on two surfaces, the map
between them, and data carried across it (paper, Section 7.6).

``correspond`` writes to ``--out``: ``embedding_a.json``, ``embedding_b.json`` (optimized) and
``initial_b.json`` (B's start), ``maps.npz`` (:func:`~layoutopt.correspond.map.save_map_pair`),
the co-segmentation (``labels_a.npy``, ``labels_b.npy``, ``segmentation_a.ply``,
``segmentation_b.ply``, ``segmentation.png``) and ``summary.json``; with a size option
(``--quads N``, ``--edge-length``, ``--sizes-from``, ``--same-grids-as``, those of
``layoutopt quads``) also the compatible quad meshes ``quads_a.obj`` and ``quads_b.obj`` with
their sidecars (:mod:`layoutopt.correspond.quads`: one set of chord integers, vertex ``i`` of
one is vertex ``i`` of the other). Where A and B share their face list (a known
correspondence), the summary's ``truth`` holds the map's and the quad vertices' errors.
``collection`` does the same for one reference and several other surfaces (quads only).
``transfer`` carries a per-vertex or per-face ``.npy`` field across a folder's ``maps.npz``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from layoutopt.cli.options import BOUNDS, add_max_memory, add_threads, add_w_align, number
from layoutopt.cli.quads import add_size_options

#: File names in a ``correspond`` folder; the summary, written last, is its manifest
#: (:class:`~layoutopt.files.StagedResult`).
MAPS_FILE = "maps.npz"
SUMMARY_FILE = "summary.json"
PICTURE_FILE = "segmentation.png"
#: The compatible quad meshes of ``--quads`` and their sidecars, per surface.
QUAD_FILES = ("quads_a.obj", "quads_a.quads.json", "quads_b.obj", "quads_b.quads.json")
RESULT_FILES = (
    *QUAD_FILES,
    "embedding_a.json",
    "embedding_b.json",
    "initial_b.json",
    MAPS_FILE,
    "labels_a.npy",
    "labels_b.npy",
    "segmentation_a.ply",
    "segmentation_b.ply",
    PICTURE_FILE,
)


def add_hold(p) -> None:
    """``--hold``: the weight of the hold of B's corners (:mod:`layoutopt.energy.hold`)."""
    from layoutopt.correspond.common import HOLD

    p.add_argument(
        "--hold",
        type=number(float, 0),
        default=HOLD,
        help="weight of the hold of each B's corners near the warped images of A's optimized "
        f"corners (0: B optimized for its own distortion alone; default {HOLD:g})",
    )


def register(sub) -> None:
    c = sub.add_parser(
        "correspond", help="embed one layout on two surfaces; write the map between them"
    )
    c.add_argument("--mesh-a", required=True, help="surface A (OBJ, OFF, PLY)")
    c.add_argument("--mesh-b", required=True, help="surface B, the same genus")
    c.add_argument(
        "--layout", required=True, help="polygon-cage OBJ or embedding JSON of the layout on A"
    )
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument(
        "--landmarks",
        help="CSV of vertex pairs 'index on A, index on B' (0-based, at least 3) for the "
        "alignment; default principal axes and ICP",
    )
    c.add_argument(
        "--keep-orientation",
        action="store_true",
        help="the files share their up and forward directions: align by ICP from the identity "
        "rather than by the best of the principal-axes rotations",
    )
    c.add_argument(
        "--iterations",
        type=number(int, 0),
        help="optimizer iterations on each surface (0: map the initial embeddings; default 200)",
    )
    add_w_align(c)
    add_hold(c)
    c.add_argument(
        "--segments",
        type=BOUNDS["segments"].parser(),
        help=f"k of the co-segmentation (k-means of A's face normals), {BOUNDS['segments'].text()}"
        " (default 8)",
    )
    c.add_argument("--no-picture", action="store_true", help="skip segmentation.png")
    # The size options of `layoutopt quads`, optional here: given, the compatible quad meshes
    # quads_a.obj and quads_b.obj are written too (--sizes-from and --same-grids-as refer to A).
    add_size_options(c, required=False)
    add_max_memory(c)
    add_threads(c)
    c.set_defaults(func=run_correspond)

    k = sub.add_parser(
        "collection",
        help="embed one layout on a reference and several other surfaces; write their "
        "compatible quad meshes",
    )
    k.add_argument("--mesh-a", required=True, help="the reference surface (OBJ, OFF, PLY)")
    k.add_argument(
        "--mesh-b", required=True, nargs="+", help="the other surfaces, each of A's genus"
    )
    k.add_argument(
        "--layout", required=True, help="polygon-cage OBJ or embedding JSON of the layout on A"
    )
    k.add_argument("--out", required=True, help="output folder")
    k.add_argument(
        "--keep-orientation",
        action="store_true",
        help="the files share their up and forward directions (as for correspond)",
    )
    k.add_argument(
        "--iterations",
        type=number(int, 0),
        help="optimizer iterations on each surface (0: the initial embeddings; default 200)",
    )
    add_w_align(k)
    add_hold(k)
    add_size_options(k, required=True)
    add_max_memory(k)
    add_threads(k)
    k.set_defaults(func=run_collection)

    t = sub.add_parser("transfer", help="carry a per-vertex or per-face field across a map")
    t.add_argument(
        "--map", required=True, help=f"folder written by correspond (or its {MAPS_FILE})"
    )
    t.add_argument("--field", required=True, help=".npy array on A's vertices or faces")
    t.add_argument("--out", required=True, help=".npy array on B's vertices or faces")
    t.add_argument("--reverse", action="store_true", help="the field lives on B and goes to A")
    kind = t.add_mutually_exclusive_group()
    kind.add_argument("--labels", action="store_true", help="nearest value (default for integers)")
    kind.add_argument(
        "--scalars", action="store_true", help="barycentric interpolation (default for floats)"
    )
    t.add_argument(
        "--on",
        choices=("vertices", "faces"),
        help="where the field lives (needed only when the counts of vertices and faces agree)",
    )
    add_threads(t)
    t.set_defaults(func=run_transfer)


def run_correspond(args: argparse.Namespace) -> int:
    from layoutopt.files import check_output_folder
    from layoutopt.surface.mesh import load_mesh

    out = check_output_folder(args.out)
    with_quads = wants_quads(args)
    if with_quads:
        from layoutopt.cli.quads import check_requested_quads

        check_requested_quads(args)
    mesh_a = load_mesh(args.mesh_a)
    # Before the imports below (torch among them: seconds), so a k-means that cannot fit is
    # refused at once.
    k = _check_segments(args.segments, len(mesh_a.F), args.max_memory)

    from layoutopt.cli.options import config_from
    from layoutopt.correspond.common import check_pair, common_layout
    from layoutopt.correspond.map import map_pair, save_map_pair
    from layoutopt.correspond.transfer import co_segmentation, label_colors, write_labeled_ply
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.files import StagedResult
    from layoutopt.lock import FolderLock

    mesh_b = load_mesh(args.mesh_b)
    check_pair(mesh_a, mesh_b)
    landmarks = None if args.landmarks is None else read_landmarks(args.landmarks)
    _, emb_a = load_layout(args.layout, mesh_a)
    given = early_sizes(args, emb_a) if with_quads else None
    cfg = config_from(args)
    # One writer per folder (layoutopt.lock): a second correspond into it refuses in one line.
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot create folder {out}: {exc.strerror}") from None
    with FolderLock(out, "correspond"):
        alignment = None
        if args.keep_orientation and landmarks is None:
            import numpy as np

            from layoutopt.correspond.align import align_surfaces

            alignment = align_surfaces(mesh_a, mesh_b, rotation=np.eye(3))
        pair = common_layout(emb_a, mesh_b, landmarks, cfg, cfg, alignment, hold=args.hold)
        for line in pair.notes:
            print(line)
        maps = map_pair(pair.a, pair.b)
        labels_a, labels_b = co_segmentation(maps, mesh_a, **k)
        extracted = compatible(args, [pair.a, pair.b], given) if with_quads else None
        truth = pair_truth(mesh_a, mesh_b, maps, extracted)
        # Every file into a staging folder, moved into place together, the summary last: an
        # interruption leaves the previous complete folder (a --no-picture rerun drops its picture).
        with StagedResult(out, SUMMARY_FILE, owned=RESULT_FILES) as result:
            pair.a.save(result.path("embedding_a.json"))
            pair.b.save(result.path("embedding_b.json"))
            pair.initial_b.save(result.path("initial_b.json"))
            save_map_pair(result.path(MAPS_FILE), maps)
            save_npy(result.path("labels_a.npy"), labels_a)
            save_npy(result.path("labels_b.npy"), labels_b)
            write_labeled_ply(result.path("segmentation_a.ply"), mesh_a, labels_a)
            write_labeled_ply(result.path("segmentation_b.ply"), mesh_b, labels_b)
            quads = None
            if extracted is not None:
                quads = write_compatible(result, extracted, ("a", "b"), [mesh_a, mesh_b])
            if not args.no_picture:
                from layoutopt.render import render_side_by_side

                Vb = pair.alignment.apply(mesh_b.V)  # B in A's frame, so both face the camera alike
                render_side_by_side(
                    [
                        (mesh_a.V, mesh_a.F, label_colors(labels_a)),
                        (Vb, mesh_b.F, label_colors(labels_b)),
                    ],
                    result.path(PICTURE_FILE),
                )
            al = pair.alignment
            result.commit(
                {
                    "mesh_a": str(args.mesh_a),
                    "mesh_b": str(args.mesh_b),
                    "notes": pair.notes,
                    "alignment": {
                        "method": al.method,
                        "R": al.R,
                        "scale": al.scale,
                        "shift": al.shift,
                        "error": al.error,
                    },
                    "iterations": [len(pair.history_a), len(pair.history_b)],
                    "segments": int(labels_a.max()) + 1,
                    "quads": quads,
                    "truth": truth,
                }
            )
    print(f"wrote {out}: embeddings, {MAPS_FILE}, co-segmentation of {labels_a.max() + 1} parts")
    if extracted is not None:
        print_compatible(quads, ("a", "b"))
    print_truth(truth)
    return 0


def wants_quads(args: argparse.Namespace) -> bool:
    """Whether a size option of ``layoutopt quads`` was given."""
    return any(
        getattr(args, k, None) is not None
        for k in ("quads", "edge_length", "sizes_from", "same_grids_as")
    )


def early_sizes(args: argparse.Namespace, emb_a):
    """Before the optimizations, what can be refused then: a layout without chords (not a quad
    layout) and, for ``--sizes-from`` and ``--same-grids-as``, whose integers do not depend on the
    embeddings, the integers themselves (a sidecar of another mesh or layout), returned for
    :func:`compatible`; None for ``--quads`` and ``--edge-length``."""
    from layoutopt.cli.quads import sizes_from_args
    from layoutopt.layout.chords import arc_chords
    from layoutopt.quads.sizes import embedded_arc_lengths

    arc_chords(emb_a.layout)
    if args.sizes_from is None and args.same_grids_as is None:
        return None
    return sizes_from_args(args, emb_a, embedded_arc_lengths(emb_a), prog=args.command)


def compatible(args: argparse.Namespace, embeddings: list, sizes=None) -> tuple:
    """``(sizes, quad meshes)``: one set of chord integers for all ``embeddings`` (of one layout,
    the reference first), from the size option given, fitted to the embeddings' mean arc
    lengths (:func:`~layoutopt.correspond.quads.mean_arc_lengths`), or ``sizes`` when
    :func:`early_sizes` had them; and the quad meshes with it, their connectivity checked
    identical."""
    from layoutopt.cli.quads import sizes_from_args
    from layoutopt.correspond.quads import carry_sizes, compatible_quads, mean_arc_lengths
    from layoutopt.limits import QUAD_BYTES, check_memory

    ref = embeddings[0]
    if sizes is None:
        sizes = sizes_from_args(args, ref, mean_arc_lengths(embeddings), prog=args.command)
    else:
        sizes = carry_sizes(sizes, ref.layout)
    count = sum(int(n) * int(m) for n, m in sizes.patch_size.tolist())
    check_memory(
        f"{count} quads on {len(embeddings)} surfaces",
        count * QUAD_BYTES * len(embeddings),
        args.max_memory,
    )
    return sizes, compatible_quads(embeddings, sizes)


def write_compatible(result, extracted: tuple, names, meshes) -> dict:
    """Write ``quads_<name>.obj`` and its sidecar (``<...>.quads.json``, as ``layoutopt quads``
    writes it, so ``quads --same-grids-as`` and ``evaluate`` read it) for every quad mesh into
    the staged ``result``; the summary's ``quads`` entry: the chord integers once, each mesh's
    checks (:func:`~layoutopt.correspond.quads.quad_checks`), and the identical connectivity."""
    from layoutopt.correspond.quads import quad_checks
    from layoutopt.files import MANIFEST_FILES, atomic_write_json, file_sha256

    sizes, quads = extracted
    checks = {}
    for name, q, mesh in zip(names, quads, meshes):
        obj = f"quads_{name}.obj"
        q.write_mesh(result.path(obj))
        side = {
            **q.sidecar(),
            "compatible_with": [f"quads_{n}.obj" for n in names if n != name],
            MANIFEST_FILES: {obj: file_sha256(result.path(obj))},
        }
        atomic_write_json(result.path(f"quads_{name}.quads.json"), side)
        checks[name] = quad_checks(q, mesh)
    return {
        "chords": sizes.summary(),
        "sizes_fitted_to": "the mean arc lengths over all surfaces",
        "num_quads": quads[0].num_quads,
        "num_vertices": quads[0].num_vertices,
        "identical_connectivity": True,  # compatible_quads refuses anything else
        "checks": checks,
    }


def print_compatible(report: dict, names) -> None:
    c = report["checks"]
    bad = {n: (c[n]["inverted"], c[n]["flipped"]) for n in names}
    print(
        f"compatible quads: {report['num_quads']} quads, {report['num_vertices']} vertices on "
        f"each of {len(names)} surfaces, identical connectivity; chords: {report['chords']}; "
        "inverted / flipped quads: " + ", ".join(f"{n} {i} / {f}" for n, (i, f) in bad.items())
    )


def pair_truth(mesh_a, mesh_b, maps, extracted) -> dict | None:
    """Errors against ground truth where A and B share their faces (vertex ``i`` is vertex
    ``i``): the map's images of A's vertices, and the quad vertices of B against the true images
    of A's; mean, p95, max relative to the square root of B's area. None without ground truth."""
    import numpy as np

    from layoutopt.correspond.quads import error_stats, same_connectivity, truth_errors

    if not same_connectivity(mesh_a, mesh_b):
        return None
    err = np.linalg.norm(maps.vertices_ab.X - mesh_b.V, axis=1) / np.sqrt(mesh_b.total_area)
    truth = {"kind": "same connectivity", "map_vertices": error_stats(err)}
    if extracted is not None:
        qa, qb = extracted[1]
        truth["quad_vertices"] = error_stats(truth_errors(qa, qb, mesh_a, mesh_b))
    return truth


def print_truth(truth: dict | None, name: str = "b") -> None:
    if truth is None:
        return
    for key in ("map_vertices", "quad_vertices"):
        if key in truth:
            s = truth[key]
            print(
                f"against ground truth ({name}, {key.replace('_', ' ')}): mean {s['mean']:.4f}, "
                f"p95 {s['p95']:.4f}, max {s['max']:.4f} of sqrt(area)"
            )


def run_collection(args: argparse.Namespace) -> int:
    """One layout on the reference A and on every B (each B optimized from the projection of
    A's optimized embedding, as ``correspond`` does), and their compatible quad meshes."""
    from layoutopt.cli.options import config_from
    from layoutopt.cli.quads import check_requested_quads
    from layoutopt.correspond.common import check_pair, common_collection
    from layoutopt.correspond.quads import error_stats, same_connectivity, truth_errors
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.errors import LayoutoptError
    from layoutopt.files import StagedResult, check_output_folder
    from layoutopt.lock import FolderLock
    from layoutopt.surface.mesh import load_mesh

    out = check_output_folder(args.out)
    check_requested_quads(args)
    if len(set(args.mesh_b)) != len(args.mesh_b) or args.mesh_a in args.mesh_b:
        raise LayoutoptError("--mesh-b: a surface is given twice (or is the reference)")
    mesh_a = load_mesh(args.mesh_a)
    meshes_b = [load_mesh(m) for m in args.mesh_b]
    for mesh_b in meshes_b:  # every surface checked before the first optimization
        check_pair(mesh_a, mesh_b)
    _, emb_a = load_layout(args.layout, mesh_a)
    given = early_sizes(args, emb_a)
    cfg = config_from(args)
    names = ["a", *(f"b{i}" for i in range(1, len(meshes_b) + 1))]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot create folder {out}: {exc.strerror}") from None
    with FolderLock(out, "collection"):
        pairs = common_collection(emb_a, meshes_b, cfg, cfg, args.keep_orientation, args.hold)
        for p in pairs:
            for line in p.notes:
                print(line)
        embeddings = [pairs[0].a, *(p.b for p in pairs)]
        extracted = compatible(args, embeddings, given)
        qa = extracted[1][0]
        # As a pair's summary has it (pair_truth), per surface that shares A's faces.
        truth = {
            name: {
                "kind": "same connectivity",
                "quad_vertices": error_stats(truth_errors(qa, q, mesh_a, mb)),
            }
            for name, q, mb in zip(names[1:], extracted[1][1:], meshes_b)
            if same_connectivity(mesh_a, mb)
        }
        owned = {
            f.name
            for pattern in ("embedding_b*.json", "quads_b*.obj", "quads_b*.quads.json")
            for f in out.glob(pattern)
        }
        with StagedResult(out, SUMMARY_FILE, owned=sorted(owned)) as result:
            for name, e in zip(names, embeddings):
                e.save(result.path(f"embedding_{name}.json"))
            quads = write_compatible(result, extracted, names, [mesh_a, *meshes_b])
            result.commit(
                {
                    "collection": True,
                    "mesh_a": str(args.mesh_a),
                    "mesh_b": [str(m) for m in args.mesh_b],
                    "names": names,
                    "notes": [line for p in pairs for line in p.notes],
                    "alignment": [
                        {"method": p.alignment.method, "error": p.alignment.error} for p in pairs
                    ],
                    "iterations": [len(pairs[0].history_a), *(len(p.history_b) for p in pairs)],
                    "quads": quads,
                    "truth": truth,
                }
            )
    print(f"wrote {out}: {len(names)} embeddings and compatible quad meshes")
    print_compatible(quads, names)
    for name, t in truth.items():
        print_truth(t, name)
    return 0


def _check_segments(segments: int | None, faces: int, max_memory: int | None) -> dict:
    """``co_segmentation``'s keyword for ``--segments``, refused before the work when A has
    fewer faces than clusters or the k-means cannot fit in memory."""
    from layoutopt.errors import LayoutoptError
    from layoutopt.limits import KMEANS_BYTES_PER_PAIR, check_memory

    if segments is None:
        return {}
    if segments > faces:
        raise LayoutoptError(
            f"--segments {segments}: more clusters than surface A has faces ({faces})"
        )
    check_memory(
        f"--segments {segments} over {faces} faces",
        segments * faces * KMEANS_BYTES_PER_PAIR,
        max_memory,
    )
    return {"k": segments}


def read_landmarks(path: str):
    """``(k, 2)`` int64 vertex pairs from a CSV file (``#`` comments allowed)."""
    import numpy as np

    from layoutopt.errors import LayoutoptError
    from layoutopt.files import check_input_file

    p = check_input_file(path, "landmark", LayoutoptError)
    try:
        L = np.loadtxt(p, delimiter=",", comments="#", ndmin=2)
    except ValueError as exc:
        raise LayoutoptError(f"{p}: not a CSV of vertex index pairs ({exc})") from None
    if L.ndim != 2 or L.shape[1] != 2 or (L != np.round(L)).any():
        raise LayoutoptError(f"{p}: expected rows 'index on A, index on B' of integers")
    return L.astype(np.int64)


def save_npy(path, array) -> None:
    """``np.save``, atomically."""
    import io

    import numpy as np

    from layoutopt.files import atomic_write_bytes

    buf = io.BytesIO()
    np.save(buf, array)
    atomic_write_bytes(path, buf.getvalue())


def run_transfer(args: argparse.Namespace) -> int:
    from layoutopt.correspond.map import load_map_pair
    from layoutopt.correspond.transfer import transfer_field
    from layoutopt.files import check_output_file

    check_output_file(args.out)
    maps = load_map_pair(_checked_maps_file(Path(args.map)))
    field = read_field(args.field)
    labels = True if args.labels else False if args.scalars else None
    out = transfer_field(maps, field, "ba" if args.reverse else "ab", labels, args.on)
    save_npy(args.out, out)
    print(f"wrote {args.out}: {out.shape} {out.dtype}")
    return 0


def _checked_maps_file(path: Path) -> Path:
    """The ``maps.npz`` of ``--map`` (a ``correspond`` folder or the file), checked against its
    folder's summary (the manifest of :class:`~layoutopt.files.StagedResult`) when it has one."""
    from layoutopt.errors import LayoutoptError
    from layoutopt.files import verify_result
    from layoutopt.io import read_json

    maps = path / MAPS_FILE if path.is_dir() else path
    summary = maps.parent / SUMMARY_FILE
    if path.is_dir() and not summary.exists():
        raise LayoutoptError(
            f"{path}: no {SUMMARY_FILE} (not a complete correspond folder: rerun correspond)"
        )
    if summary.exists():
        verify_result(summary, read_json(summary, "summary"), [maps.name], LayoutoptError)
    return maps


#: First bytes of a ``.npy`` file and of a ``.npz`` (zip) archive.
_NPY_MAGIC, _ZIP_MAGIC = b"\x93NUMPY", b"PK\x03\x04"


def read_field(path: str):
    """The array of a ``.npy`` field file; anything else (a ``.npz`` archive, a text file, a
    pickled object array) is refused in one line that says what the file is."""
    import numpy as np

    from layoutopt.errors import LayoutoptError
    from layoutopt.files import check_input_file
    from layoutopt.io import NUMPY_READ_ERRORS

    p = check_input_file(path, "field", LayoutoptError)
    with open(p, "rb") as fh:
        head = fh.read(1024)
    if head.startswith(_ZIP_MAGIC):
        raise LayoutoptError(
            f"{p}: a .npz archive, not a .npy array (save one field with numpy.save)"
        )
    if not head.startswith(_NPY_MAGIC):
        try:
            head.decode()
            kind = "a text file"
        except UnicodeDecodeError:
            kind = "not a .npy file"
        raise LayoutoptError(f"{p}: {kind}, not a .npy array (save the field with numpy.save)")
    try:
        return np.load(p, allow_pickle=False)
    except ValueError as exc:
        reason = "Python objects" if "pickle" in str(exc) else "a damaged array"
        raise LayoutoptError(f"{p}: the .npy file holds {reason}, not numbers") from None
    except NUMPY_READ_ERRORS as exc:
        raise LayoutoptError(f"{p}: cannot read the .npy array ({type(exc).__name__})") from None
