"""``layoutopt correspond`` and ``layoutopt transfer``: one layout on two surfaces, the map
between them, and data carried across it (paper, Section 7.6).

``correspond`` writes to ``--out``: ``embedding_a.json``, ``embedding_b.json`` (optimized) and
``initial_b.json`` (B's start), ``maps.npz`` (:func:`~layoutopt.correspond.map.save_map_pair`),
the co-segmentation (``labels_a.npy``, ``labels_b.npy``, ``segmentation_a.ply``,
``segmentation_b.ply``, ``segmentation.png``) and ``summary.json``. ``transfer`` carries a
per-vertex or per-face ``.npy`` field across a folder's ``maps.npz``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from layoutopt.cli.options import add_threads, add_w_align, number

#: File names in a ``correspond`` folder.
MAPS_FILE = "maps.npz"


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
    c.add_argument(
        "--segments",
        type=number(int, 1),
        help="k of the co-segmentation (k-means of A's face normals; default 8)",
    )
    c.add_argument("--no-picture", action="store_true", help="skip segmentation.png")
    add_threads(c)
    c.set_defaults(func=run_correspond)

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
    from layoutopt.cli.options import config_from
    from layoutopt.correspond.common import check_pair, common_layout
    from layoutopt.correspond.map import map_pair, save_map_pair
    from layoutopt.correspond.transfer import co_segmentation, label_colors, write_labeled_ply
    from layoutopt.embedding.embedding import load_layout
    from layoutopt.io import atomic_write_json
    from layoutopt.surface.mesh import load_mesh

    mesh_a, mesh_b = load_mesh(args.mesh_a), load_mesh(args.mesh_b)
    check_pair(mesh_a, mesh_b)
    landmarks = None if args.landmarks is None else read_landmarks(args.landmarks)
    _, emb_a = load_layout(args.layout, mesh_a)
    cfg = config_from(args)
    alignment = None
    if args.keep_orientation and landmarks is None:
        import numpy as np

        from layoutopt.correspond.align import align_surfaces

        alignment = align_surfaces(mesh_a, mesh_b, rotation=np.eye(3))
    pair = common_layout(emb_a, mesh_b, landmarks, cfg, cfg, alignment)
    for line in pair.notes:
        print(line)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pair.a.save(out / "embedding_a.json")
    pair.b.save(out / "embedding_b.json")
    pair.initial_b.save(out / "initial_b.json")
    maps = map_pair(pair.a, pair.b)
    save_map_pair(out / MAPS_FILE, maps)
    k = {} if args.segments is None else {"k": args.segments}
    labels_a, labels_b = co_segmentation(maps, mesh_a, **k)
    save_npy(out / "labels_a.npy", labels_a)
    save_npy(out / "labels_b.npy", labels_b)
    write_labeled_ply(out / "segmentation_a.ply", mesh_a, labels_a)
    write_labeled_ply(out / "segmentation_b.ply", mesh_b, labels_b)
    if not args.no_picture:
        from layoutopt.render import render_side_by_side

        Vb = pair.alignment.apply(mesh_b.V)  # B in A's frame, so both face the camera alike
        render_side_by_side(
            [
                (mesh_a.V, mesh_a.F, label_colors(labels_a)),
                (Vb, mesh_b.F, label_colors(labels_b)),
            ],
            out / "segmentation.png",
        )
    al = pair.alignment
    atomic_write_json(
        out / "summary.json",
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
        },
    )
    print(f"wrote {out}: embeddings, {MAPS_FILE}, co-segmentation of {labels_a.max() + 1} parts")
    return 0


def read_landmarks(path: str):
    """``(k, 2)`` int64 vertex pairs from a CSV file (``#`` comments allowed)."""
    import numpy as np

    from layoutopt.errors import LayoutoptError

    p = Path(path)
    if not p.is_file():
        raise LayoutoptError(f"{p}: landmark file not found")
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

    from layoutopt.io import atomic_write_bytes

    buf = io.BytesIO()
    np.save(buf, array)
    atomic_write_bytes(path, buf.getvalue())


def run_transfer(args: argparse.Namespace) -> int:
    import numpy as np

    from layoutopt.correspond.map import load_map_pair
    from layoutopt.correspond.transfer import transfer_field
    from layoutopt.errors import LayoutoptError

    path = Path(args.map)
    maps = load_map_pair(path / MAPS_FILE if path.is_dir() else path)
    fp = Path(args.field)
    if not fp.is_file():
        raise LayoutoptError(f"{fp}: field file not found")
    try:
        field = np.load(fp, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise LayoutoptError(f"{fp}: not a .npy array ({exc})") from None
    labels = True if args.labels else False if args.scalars else None
    out = transfer_field(maps, field, "ba" if args.reverse else "ab", labels, args.on)
    save_npy(args.out, out)
    print(f"wrote {args.out}: {out.shape} {out.dtype}")
    return 0
