"""Time :func:`layoutopt.overlay.build` on a realistic case; print the median and write JSON.

Cases:

* ``bunny`` (default): pymeshlab's bunny remeshed to about ``--faces`` faces and normalized, a
  QuadriFlow layout of about ``--patches`` quads, embedded with geodesic paths and resampled
  at ``--spacing`` (unit-area units), the state the optimizer rebuilds the overlay from (vertex
  passages snapped, as :attr:`Embedding.overlay` does).
* ``synthetic`` (no geodesic engine): an icosphere and a cube-sphere grid layout, ``6 n^2``
  quads whose arcs are central projections of a rotated cube's grid lines, i.e. cuts of the
  mesh by planes through its centre (straight pieces in every face).

Usage::

    python benchmarks/bench_overlay.py [--case bunny|synthetic] [--repeats 20]
        [--faces 6000] [--patches 150] [--spacing 0.01]       # bunny
        [--subdiv 4] [--grid 5] [--samples 10]                # synthetic
        [--out benchmarks/results/overlay.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from layoutopt.layout.layout import Layout
from layoutopt.overlay import overlay
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints


def cube_grid_polygons(n: int) -> tuple[np.ndarray, list[list[int]]]:
    """Corner points (on the cube ``[-1, 1]^3``) and quads of an ``n x n`` grid on each face."""
    ids: dict[tuple[int, int, int], int] = {}
    polys = []
    for axis in range(3):
        for sign in (-1, 1):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u, v = v, u  # keep the quads counter-clockwise seen from outside
            for i in range(n):
                for j in range(n):
                    quad = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = [0, 0, 0]
                        p[axis] = n if sign > 0 else 0
                        p[u], p[v] = i + di, j + dj
                        quad.append(ids.setdefault(tuple(p), len(ids)))
                    polys.append(quad)
    pts = np.array(sorted(ids, key=ids.get), dtype=np.float64) * (2.0 / n) - 1.0
    return pts, polys


def sampled(polys: list[list[int]], pts: np.ndarray, k: int) -> tuple[np.ndarray, list[list[int]]]:
    """Insert ``k - 1`` samples on every side (linear on the cube, i.e. on the projected arc)."""
    pos = list(pts)
    chains: dict[tuple[int, int], list[int]] = {}

    def chain(a: int, b: int) -> list[int]:
        if (b, a) in chains:
            return chains[(b, a)][::-1]
        if (a, b) not in chains:
            ids = [a]
            for s in range(1, k):
                pos.append(pts[a] + s / k * (pts[b] - pts[a]))
                ids.append(len(pos) - 1)
            chains[(a, b)] = ids + [b]
        return chains[(a, b)]

    out = []
    for poly in polys:
        nodes: list[int] = []
        for a, b in zip(poly, poly[1:] + poly[:1]):
            nodes += chain(a, b)[:-1]
        out.append(nodes)
    return np.array(pos), out


def ray_hits(mesh: TriMesh, dirs: np.ndarray) -> SurfacePoints:
    """Where rays from the origin along ``dirs`` leave a star-shaped mesh."""
    P = mesh.V[mesh.F]
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    nrm = np.cross(e1, e2)
    faces, barys = [], []
    for d in dirs:
        # ray x = lam d hits the plane of face f at lam = (n . p0) / (n . d)
        den = nrm @ d
        lam = np.einsum("ij,ij->i", nrm, P[:, 0]) / np.where(den > 0, den, np.inf)
        X = lam[:, None] * d
        w = X - P[:, 0]
        c1 = np.einsum("ij,ij->i", np.cross(w, e2), nrm)
        c2 = np.einsum("ij,ij->i", np.cross(e1, w), nrm)
        nn = np.einsum("ij,ij->i", nrm, nrm)
        u, v = c1 / nn, c2 / nn
        ok = (den > 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
        f = int(np.flatnonzero(ok)[0])
        faces.append(f)
        barys.append([1 - u[f] - v[f], u[f], v[f]])
    return SurfacePoints(faces, np.array(barys)).pushed_inside()


def cut_paths(mesh: TriMesh, segments: np.ndarray, nodes: SurfacePoints):
    """Crossings of the short plane cut through the origin between each segment's nodes."""
    X = nodes.positions(mesh)
    V, E, EF, FE = mesh.V, mesh.E, mesh.EF, mesh.FE
    offsets, edges, ts = [0], [], []
    for x, y in segments:
        pa, pb = X[x], X[y]
        s = V @ np.cross(pa, pb)
        tan = pb - pa * (pa @ pb) / (pa @ pa)
        f, fb, entry = int(nodes.face[x]), int(nodes.face[y]), -1
        while f != fb:
            for e in FE[f]:
                e0, e1 = E[e]
                if e == entry or (s[e0] > 0) == (s[e1] > 0):
                    continue
                tt = s[e0] / (s[e0] - s[e1])
                if entry < 0 and ((1 - tt) * V[e0] + tt * V[e1] - pa) @ tan <= 0:
                    continue
                break
            edges.append(e)
            ts.append(tt)
            f = int(EF[e, 0] if EF[e, 1] == f else EF[e, 1])
            entry = e
        offsets.append(len(edges))
    return np.array(offsets), np.array(edges, np.int64), np.array(ts)


def synthetic_case(subdiv: int, grid: int, samples: int, seed: int = 1):
    mesh = TriMesh(*shapes.icosphere(subdiv))
    pts, polys = cube_grid_polygons(grid)
    pos, polys = sampled(polys, pts, samples)
    layout = Layout(len(pos), polys)
    dirs = pos @ Rotation.random(random_state=seed).as_matrix().T
    nodes = ray_hits(mesh, dirs / np.linalg.norm(dirs, axis=1, keepdims=True))
    return mesh, layout, nodes, (*cut_paths(mesh, layout.segments, nodes), None)


def bunny_case(faces: int, patches: int, spacing: float):
    from layoutopt.embedding.embedding import embed_cage
    from layoutopt.embedding.resample import resample
    from layoutopt.layout.init import quadriflow_cage

    mesh = TriMesh(*shapes.builtin("bunny", faces=faces), name="bunny")
    mesh = mesh.normalized()
    Vc, polys = quadriflow_cage(mesh.V, mesh.F, patches, name="bunny")
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    emb = resample(emb, spacing)
    p = emb.paths
    return mesh, emb.layout, emb.nodes, (p.offsets, p.edges, p.t, p.vertex)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=("bunny", "synthetic"), default="bunny")
    ap.add_argument("--faces", type=int, default=6000, help="bunny: target face count")
    ap.add_argument("--patches", type=int, default=150, help="bunny: target patch count")
    ap.add_argument("--spacing", type=float, default=0.01, help="bunny: arc sample spacing")
    ap.add_argument("--subdiv", type=int, default=4, help="icosphere subdivisions (4: 5120 faces)")
    ap.add_argument("--grid", type=int, default=5, help="synthetic: cells per cube side")
    ap.add_argument("--samples", type=int, default=10, help="synthetic: segments per arc")
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/overlay.json"))
    args = ap.parse_args()

    t0 = time.perf_counter()
    if args.case == "bunny":
        mesh, layout, nodes, (offsets, edges, t, vertex) = bunny_case(
            args.faces, args.patches, args.spacing
        )
        case = "bunny, QuadriFlow layout, geodesic paths, resampled"
    else:
        mesh, layout, nodes, (offsets, edges, t, vertex) = synthetic_case(
            args.subdiv, args.grid, args.samples
        )
        case = "icosphere, cube-sphere grid layout, plane-cut arcs"
    setup = time.perf_counter() - t0
    # compile / load the numba cache
    ov = overlay.build(mesh, layout, nodes, offsets, edges, t, vertex=vertex)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        ov = overlay.build(mesh, layout, nodes, offsets, edges, t, vertex=vertex)
        times.append(time.perf_counter() - t0)
    med = float(np.median(times))
    result = {
        "case": case,
        "mesh_faces": mesh.num_faces,
        "patches": layout.num_patches,
        "segments": int(len(layout.segments)),
        "crossings": int(len(edges)),
        "vertex_passages_flagged": 0 if vertex is None else int((vertex >= 0).sum()),
        "overlay_faces": ov.num_faces,
        "valid": ov.is_valid,
        "reason": ov.reason,
        "stats": ov.stats,
        "repeats": args.repeats,
        "median_s": med,
        "min_s": float(np.min(times)),
        "setup_s": setup,
        "python": platform.python_version(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    times_ms = ", ".join(f"{x * 1e3:.2f}" for x in sorted(times)[:3])
    print(f"fastest runs (ms): {times_ms}")
    print(
        f"overlay.build: median {med * 1e3:.2f} ms over {args.repeats} runs "
        f"({mesh.num_faces} faces, {layout.num_patches} patches, {len(layout.segments)} segments, "
        f"{len(edges)} crossings -> {ov.num_faces} overlay faces, valid={ov.is_valid})"
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
