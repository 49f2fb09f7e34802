"""Inter-surface maps against ground truth and against functional maps (paper Section 7.6).

``human_man`` and ``human_woman`` (SMPL) share one face list, so vertex ``i`` of the man is
vertex ``i`` of the woman. A layout made on the man (QuadriFlow, ``--patches``; or
``--method auto``) is embedded on both (:func:`layoutopt.correspond.common.common_layout`:
principal axes and ICP, projection, repair where needed) and the map man -> woman is measured
for the initial embeddings and the optimized ones: for every vertex ``i`` of the man, the exact
geodesic distance on the woman (libigl, :func:`geodesic_errors`) between its image and vertex
``i``, relative to the square root of the woman's area (1: both surfaces are normalized). The
peer is functional maps (``pyfmaps``: WKS descriptors, 35 eigenfunctions, ZoomOut refinement),
a vertex-to-vertex map, on the same pair.

Also measured: the label-transfer agreement (k-means of the man's face normals carried to the
woman; the share of the woman's faces, and of her vertices, that get the label of their
ground-truth face or vertex), the time of the map, and the co-segmentation pictures of the
human pair and of teddy/koala (``docs/figures/``).

Usage::

    python -m evaluation.correspondence --out DIR [--patches 150] [--method auto|quadriflow]
        [--iterations 150] [--segments 8] [--figures docs/figures] [--independent] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from layoutopt.correspond.align import align_surfaces
from layoutopt.correspond.common import common_layout
from layoutopt.correspond.map import map_pair, vertex_points
from layoutopt.correspond.transfer import (
    label_colors,
    normal_clusters,
    transfer_field,
)
from layoutopt.embedding.embedding import embed_cage
from layoutopt.files import atomic_write_json
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.render import render_side_by_side
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.points import SurfacePoints
from layoutopt.threads import set_threads

MESHES = Path(os.environ.get("LAYOUTOPT_MESHES", "/work/shared/data/meshes"))
#: Error above which an image counts as *far* (a flipped or misplaced region), relative to the
#: square root of the area; a human arm is about 0.3 long at unit area.
FAR = 0.1


def geodesic_errors(mesh: TriMesh, points: SurfacePoints, targets: np.ndarray) -> np.ndarray:
    """Exact geodesic distance on ``mesh`` between each point and its target vertex.

    Each distance is computed by libigl's exact algorithm on the faces near the target: all
    faces whose centroid lies within ``R + r`` of it (``r`` the largest centroid-to-corner
    distance), the point's face split at the point. A path of length ``d <= R`` stays in the
    Euclidean ball of radius ``R``, whose faces are all in that set, so a result ``d <= R`` is
    the exact distance on the whole surface; otherwise ``R`` doubles and the point is tried again.

    Parameters
    ----------
    mesh : TriMesh
    points : SurfacePoints
        ``k`` points of ``mesh``.
    targets : (k,) int
        Vertex of ``mesh`` for each point.

    Returns
    -------
    (k,) float64
    """
    import igl

    V, F = mesh.V, mesh.F
    C = mesh.face_centroids
    r = float(np.linalg.norm(V[F] - C[:, None], axis=2).max())
    tree = cKDTree(C)
    bary = np.clip(points.bary, 1e-6, None)
    bary /= bary.sum(1, keepdims=True)
    out = np.empty(len(points))
    h = mesh.mean_edge_length
    for i, (f, t) in enumerate(zip(points.face.tolist(), np.asarray(targets).tolist())):
        corner = int(np.argmax(points.bary[i]))
        at_vertex = points.bary[i, corner] > 1.0 - 1e-12
        x = V[F[f, corner]] if at_vertex else bary[i] @ V[F[f]]
        R = 2.0 * float(np.linalg.norm(x - V[t])) + 4.0 * h
        while True:
            near = np.union1d(tree.query_ball_point(V[t], R + r), [f]).astype(np.int64)
            Vs, Fs, s, tl = _local_mesh(V, F, near, f, None if at_vertex else x, corner, t)
            d = float(igl.exact_geodesic(Vs, Fs, VS=np.array([s]), VT=np.array([tl]))[0])
            if d <= R or len(near) == len(F):
                break
            R *= 2.0
        out[i] = d
    return out


def _local_mesh(V, F, near, f, x, corner, t):
    """The faces ``near`` as a mesh of their own; face ``f`` split at ``x`` (or, when ``x`` is
    None, the source is ``f``'s corner ``corner``). Returns ``(Vs, Fs, source, target)``."""
    keep, Fs = np.unique(F[near], return_inverse=True)
    Fs = Fs.reshape(-1, 3)
    j = int(np.flatnonzero(near == f)[0])
    tl = int(np.searchsorted(keep, t))
    if x is None:
        return V[keep], Fs, int(Fs[j, corner]), tl
    s = len(keep)
    a, b, c = Fs[j]
    Fs = np.vstack([np.delete(Fs, j, axis=0), [[a, b, s], [b, c, s], [c, a, s]]])
    return np.vstack([V[keep], x]), Fs, s, tl


def stats(err: np.ndarray) -> dict:
    """Mean, median, 95th percentile, max, and the share of far images."""
    return {
        "mean": float(err.mean()),
        "median": float(np.median(err)),
        "p95": float(np.percentile(err, 95)),
        "max": float(err.max()),
        "far": float((err > FAR).mean()),
    }


def fmap_peer(man: TriMesh, woman: TriMesh) -> tuple[np.ndarray, np.ndarray, float]:
    """Functional maps with ZoomOut (``pyfmaps``): vertex of the woman for every vertex of the
    man, and back (a second fit), and the seconds of the first.

    Settings of pyfmaps' own example: 35 eigenfunctions each way, WKS descriptors subsampled
    every 5th, the descriptor, Laplacian-commutativity and descriptor-commutativity terms, then
    ZoomOut to 35 + 15 eigenfunctions.
    """
    t0 = time.perf_counter()
    man_to_woman = _fmap(woman, man)
    seconds = time.perf_counter() - t0
    return man_to_woman, _fmap(man, woman), seconds


def _fmap(target: TriMesh, source: TriMesh) -> np.ndarray:
    """Vertex of ``target`` for every vertex of ``source`` (pyFM's ``p2p_21``: mesh2 -> mesh1)."""
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh as FMesh

    model = FunctionalMapping(FMesh(target.V, target.F), FMesh(source.V, source.F))
    model.preprocess(n_descr=100, subsample_step=5, descr_type="WKS", verbose=False)
    model.fit(K=(35, 35), w_descr=1e0, w_lap=1e-2, w_dcomm=1e-1, w_orient=0, verbose=False)
    model.zoomout_refine(nit=15, step=1, verbose=False)
    return np.asarray(model.get_p2p(n_jobs=1), dtype=np.int64)


def vertex_points_of(mesh: TriMesh, vertices: np.ndarray) -> SurfacePoints:
    """Vertices as surface points (one incident face each)."""
    return vertex_points(mesh)[np.asarray(vertices, dtype=np.int64)]


def vertex_labels(mesh: TriMesh, face_labels: np.ndarray) -> np.ndarray:
    """(n,) the most common label among each vertex's faces."""
    k = int(face_labels.max()) + 1
    counts = np.zeros((mesh.num_vertices, k), dtype=np.int64)
    np.add.at(counts, (mesh.F.ravel(), np.repeat(face_labels, 3)), 1)
    return counts.argmax(1)


def make_layout(mesh: TriMesh, method: str, patches: int, seed: int = 0):
    """The layout on ``mesh`` and its initial embedding."""
    if method == "auto":
        auto = auto_layout(mesh.V, mesh.F, patches, seed=seed, name=mesh.name)
        Vc, polys = auto.Vc, auto.polygons
    else:
        Vc, polys = quadriflow_cage(mesh.V, mesh.F, patches, seed=seed, name=mesh.name)
    return embed_cage(mesh, Vc, polys, transform=False)


def pair_picture(pair, labels_a, labels_b, out: Path, zoom: float = 1.0) -> None:
    a, b = pair.a.mesh, pair.b.mesh
    render_side_by_side(
        [
            (a.V, a.F, label_colors(labels_a)),
            (pair.alignment.apply(b.V), b.F, label_colors(labels_b)),
        ],
        out,
        zoom=zoom,
    )


def human_pair(args) -> dict:
    man = load_mesh(MESHES / "human_man.obj")
    woman = load_mesh(MESHES / "human_woman.obj")
    t0 = time.perf_counter()
    layout, emb = make_layout(man, args.method, args.patches, args.seed)
    t_layout = time.perf_counter() - t0
    cfg = OptimizerConfig(iterations=args.iterations)
    t0 = time.perf_counter()
    pair = common_layout(emb, woman, config_a=cfg, config_b=cfg)
    t_pair = time.perf_counter() - t0
    for line in pair.notes:
        print(line)
    for name, e in (("initial_a", pair.initial_a), ("initial_b", pair.initial_b)):
        e.save(Path(args.out) / f"{name}.json")
    pair.a.save(Path(args.out) / "embedding_a.json")
    pair.b.save(Path(args.out) / "embedding_b.json")
    print(f"{layout.num_patches} patches; layout {t_layout:.1f} s, common layout {t_pair:.1f} s")
    rows = {}
    labels_man = normal_clusters(man, args.segments, args.seed)
    vlabels_man = vertex_labels(man, labels_man)
    truth = np.arange(man.num_vertices)
    runs = {"initial": (pair.initial_a, pair.initial_b), "optimized": (pair.a, pair.b)}
    if args.independent:
        # B optimized from the projection of A's *initial* embedding: each surface drifts to
        # its own nearby minimum (what common_layout avoids by starting B from A's result)
        t0 = time.perf_counter()
        opt = Optimizer(pair.initial_b, cfg)
        opt.run()
        runs["optimized independently"] = (pair.a, opt.result.embedding)
        print(f"independent B: {time.perf_counter() - t0:.1f} s")
    for name, (ea, eb) in runs.items():
        t0 = time.perf_counter()
        maps = map_pair(ea, eb)
        t_map = time.perf_counter() - t0
        err = geodesic_errors(woman, maps.vertices_ab.points, truth)
        lab_b = transfer_field(maps, labels_man, "ab", labels=True, on="faces")
        vlab_b = transfer_field(maps, vlabels_man, "ab", labels=True, on="vertices")
        rows[name] = {
            **stats(err),
            "label_faces": float((lab_b == labels_man).mean()),
            "label_vertices": float((vlab_b == vlabels_man).mean()),
            "map_seconds": t_map,
        }
        print(name, rows[name])
        if name == "optimized" and args.figures:
            pair_picture(pair, labels_man, lab_b, Path(args.figures) / "correspond_human.png", 1.9)
    m2w, w2m, t_fm = fmap_peer(man, woman)
    err = geodesic_errors(woman, vertex_points_of(woman, m2w), truth)
    rows["functional maps + ZoomOut"] = {
        **stats(err),
        "label_faces": None,
        "label_vertices": float((vlabels_man[w2m] == vlabels_man).mean()),
        "map_seconds": t_fm,
    }
    print("fmaps", rows["functional maps + ZoomOut"])
    return {
        "patches": layout.num_patches,
        "iterations": args.iterations,
        "notes": pair.notes,
        "alignment_error": pair.alignment.error,
        "seconds": {"layout": t_layout, "common_layout": t_pair},
        "rows": rows,
    }


def teddy_koala(args) -> dict:
    teddy = load_mesh(MESHES / "teddy.obj")
    koala = load_mesh(MESHES / "koala.obj")
    layout, emb = make_layout(teddy, args.method, args.toy_patches, args.seed)
    cfg = OptimizerConfig(iterations=args.iterations)
    # Both files stand upright and face +z; the best-fitting principal-axes rotation turns the
    # koala (on all fours) a quarter turn against the sitting teddy.
    al = align_surfaces(teddy, koala, rotation=np.eye(3))
    pair = common_layout(emb, koala, config_a=cfg, config_b=cfg, alignment=al)
    for line in pair.notes:
        print(line)
    maps = map_pair(pair.a, pair.b)
    labels = normal_clusters(teddy, args.segments, args.seed)
    lab_b = transfer_field(maps, labels, "ab", labels=True, on="faces")
    if args.figures:
        pair_picture(pair, labels, lab_b, Path(args.figures) / "correspond_teddy_koala.png", 1.5)
    return {"patches": layout.num_patches, "notes": pair.notes}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--patches", type=int, default=150)
    p.add_argument("--toy-patches", type=int, default=60)
    p.add_argument("--method", choices=("quadriflow", "auto"), default="auto")
    p.add_argument("--iterations", type=int, default=150)
    p.add_argument("--segments", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--figures", default="docs/figures")
    p.add_argument(
        "--pairs", default="human,toys", help="which pairs: human (man/woman), toys (teddy/koala)"
    )
    p.add_argument(
        "--independent",
        action="store_true",
        help="also the map when B is optimized from the projection of A's initial embedding",
    )
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    set_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = args.pairs.split(",")
    result = {"threads": args.threads, "loadavg": os.getloadavg()}
    if "human" in pairs:
        result["human"] = human_pair(args)
        atomic_write_json(out / "correspondence.json", result)
        print(table(result["human"]))
    if "toys" in pairs:
        result["teddy_koala"] = teddy_koala(args)
        atomic_write_json(out / "correspondence.json", result)
    return 0


def table(human: dict) -> str:
    """The Markdown table of the human pair."""
    lines = [
        "| map man -> woman | mean | median | p95 | max | far (> 0.1) | labels (faces) | "
        "labels (vertices) | seconds |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in human["rows"].items():
        lf = "-" if r["label_faces"] is None else f"{r['label_faces']:.3f}"
        lines.append(
            f"| {name} | {r['mean']:.4f} | {r['median']:.4f} | {r['p95']:.4f} | {r['max']:.4f} "
            f"| {100 * r['far']:.1f}% | {lf} | {r['label_vertices']:.3f} | "
            f"{r['map_seconds']:.2f} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
