"""The map between two embeddings of one layout (paper Section 7.6): time for ~7k vertices.

The case is the human pair of :mod:`evaluation.correspondence`: ``human_man`` and
``human_woman`` (6,890 vertices each), a QuadriFlow layout of about ``--patches`` patches on the
man carried to the woman and optimized on both for ``--iterations`` iterations
(:func:`~layoutopt.correspond.common.common_layout`), or the two embeddings a ``layoutopt
correspond`` run wrote (``--embeddings DIR``: its ``embedding_a.json`` and ``embedding_b.json``).
Timed, median of ``--repeats``:

* ``coordinates``: :class:`~layoutopt.correspond.map.PatchCoordinates` of both embeddings
  (overlay, patch system, the unit-square harmonic maps, the uv grid);
* ``map``: the images on the woman of all the man's vertices, given the coordinates;
* ``map_pair``: everything ``correspond`` saves (both coordinates, vertices and face centroids,
  both ways).

Usage::

    python benchmarks/bench_correspond.py [--patches 150] [--iterations 100] [--embeddings DIR]
        [--repeats 5] [--out benchmarks/results/correspond.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from common import RESULTS, machine, timed, write_json

from evaluation.correspondence import MESHES, make_layout
from layoutopt.correspond.common import common_layout
from layoutopt.correspond.map import PatchCoordinates, map_pair, map_points, vertex_points
from layoutopt.embedding.embedding import load_layout
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.surface.mesh import load_mesh
from layoutopt.threads import set_threads


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--patches", type=int, default=150)
    p.add_argument("--iterations", type=int, default=100)
    p.add_argument("--embeddings", help="folder with embedding_a.json and embedding_b.json")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(RESULTS / "correspond.json"))
    args = p.parse_args()
    set_threads(args.threads)
    man = load_mesh(MESHES / "human_man.obj")
    woman = load_mesh(MESHES / "human_woman.obj")
    if args.embeddings:
        _, emb_a = load_layout(Path(args.embeddings) / "embedding_a.json", man)
        _, emb_b = load_layout(Path(args.embeddings) / "embedding_b.json", woman)
    else:
        _, emb = make_layout(man, "quadriflow", args.patches)
        cfg = OptimizerConfig(iterations=args.iterations)
        pair = common_layout(emb, woman, config_a=cfg, config_b=cfg)
        emb_a, emb_b = pair.a, pair.b
    coords, (ca, cb) = timed(
        lambda: (PatchCoordinates(emb_a), PatchCoordinates(emb_b)), args.repeats
    )
    points = vertex_points(man)
    mapped, _ = timed(lambda: map_points(ca, cb, points), args.repeats)
    full, _ = timed(lambda: map_pair(emb_a, emb_b), args.repeats)
    result = {
        "machine": machine(),
        "vertices": man.num_vertices,
        "patches": emb_a.layout.num_patches,
        "overlay_faces": [len(ca.F), len(cb.F)],
        "seconds": {"coordinates": coords, "map": mapped, "map_pair": full},
    }
    m = result["machine"]
    print(
        f"{man.num_vertices} vertices, {emb_a.layout.num_patches} patches, overlays "
        f"{len(ca.F)} / {len(cb.F)} faces; {m['torch_threads']} thread(s), load average "
        f"{m['load_average'][0]:.2f}"
    )
    for name, s in result["seconds"].items():
        print(f"{name:12s} median {s['median']:.3f} s (min {s['min']:.3f}, max {s['max']:.3f})")
    write_json(Path(args.out), result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
