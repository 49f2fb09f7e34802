"""Compatible quad meshes (issue 23) measured: one layout on several surfaces, quads with one set
of chord integers, vertex ``i`` of each quad mesh the same point.

Cases (each runs the command line in-process, as a user would):

* ``smpl_pair``: ``human_man`` and ``human_woman`` (SMPL, one face list: ground truth), the
  automatic layout on the man (``layoutopt layout --method auto --patches 150``), then
  ``layoutopt correspond --quads N``. The error of quad vertex ``i`` of the woman: its distance on
  her surface to the true image of quad vertex ``i`` of the man (that vertex's face and
  barycentrics on the man, put on the woman), relative to the square root of her area; both the
  Euclidean distance ``correspond`` reports and the exact geodesic one (libigl, as
  :func:`evaluation.correspondence.geodesic_errors`).
* ``smpl_collection``: ``layoutopt collection`` of the man (reference), the woman, and the woman
  swayed sideways and back (:func:`swayed`, written to the output folder: the same face list, so
  ground truth for all).
* ``generated``: a rounded cube and two smooth deformations of it (a twist, a bulge), the
  cube layout with 2 x 2 patches per side: ``layoutopt collection``.

For every quad mesh: identical connectivity (checked by the command, and here again on the
written OBJ files), closed, manifold, inverted quads (Verdict's scaled Jacobian <= 0) and
flipped quads (normal against the surface's).

Usage::

    python -m evaluation.compatible_quads --out DIR [--cases smpl_pair,smpl_collection,generated]
        [--patches 150] [--iterations 150] [--quads 3000] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from layoutopt.cli import main as cli
from layoutopt.correspond.quads import error_stats, quad_checks
from layoutopt.errors import LayoutError
from layoutopt.files import atomic_write_json
from layoutopt.io import read_mesh, read_obj_polygons, write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.points import locate

MESHES = Path(os.environ.get("LAYOUTOPT_MESHES", "/work/shared/data/meshes"))


def swayed(V: np.ndarray) -> np.ndarray:
    """A smooth deformation of a standing body (y up): swayed sideways by up to 6 % of its height
    at mid-height, forwards and back by 3 %."""
    lo, hi = V.min(0), V.max(0)
    h = hi[1] - lo[1]
    t = (V[:, 1] - lo[1]) / h
    X = V.copy()
    X[:, 0] += 0.06 * h * np.sin(np.pi * t)
    X[:, 2] += 0.03 * h * np.sin(2 * np.pi * t)
    return X


def twisted(V: np.ndarray, turns: float = 0.15) -> np.ndarray:
    """A twist about z by ``turns`` of a full turn from bottom to top."""
    a = 2 * np.pi * turns * V[:, 2] / np.abs(V[:, 2]).max()
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * V[:, 0] - s * V[:, 1], s * V[:, 0] + c * V[:, 1], V[:, 2]], axis=1)


def bulged(V: np.ndarray, amount: float = 0.3) -> np.ndarray:
    """Stretched along x by ``1 + amount`` and bulged at the equator."""
    z = V[:, 2] / np.abs(V[:, 2]).max()
    r = 1 + amount * (1 - z**2)
    return V * np.stack([(1 + amount) * r, r, np.ones_like(r)], axis=1)


def read_quads(path: Path, mesh: TriMesh) -> tuple[np.ndarray, np.ndarray]:
    """A quad OBJ's vertices in ``mesh``'s normalized frame, and its quads."""
    V, polys = read_obj_polygons(path, LayoutError, "quad mesh")
    return mesh.transform.apply(V), np.asarray(polys, dtype=np.int64)


def point_geodesics(mesh: TriMesh, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Exact geodesic distance on ``mesh`` between surface points ``X[i]`` and ``Y[i]``.

    As :func:`evaluation.correspondence.geodesic_errors`, on the faces within ``R + r`` of ``Y``
    (``r`` the largest centroid-to-corner distance), ``R`` doubled until the distance is at most
    ``R``; both points' faces are split at them.
    """
    import igl

    V, F = mesh.V, mesh.F
    C = mesh.face_centroids
    r = float(np.linalg.norm(V[F] - C[:, None], axis=2).max())
    tree = cKDTree(C)
    px, _ = locate(mesh, X, eps=1e-6)
    py, _ = locate(mesh, Y, eps=1e-6)
    out = np.empty(len(X))
    h = mesh.mean_edge_length
    for i in range(len(X)):
        fx, fy = int(px.face[i]), int(py.face[i])
        x, y = px.bary[i] @ V[F[fx]], py.bary[i] @ V[F[fy]]
        R = 2.0 * float(np.linalg.norm(x - y)) + 4.0 * h
        while True:
            near = np.union1d(tree.query_ball_point(y, R + r), [fx, fy]).astype(np.int64)
            keep, Fs = np.unique(F[near], return_inverse=True)
            Vs, Fs = V[keep], Fs.reshape(-1, 3)
            Vs, Fs, s = _split(Vs, Fs, int(np.searchsorted(near, fx)), x)
            jy = int(np.searchsorted(near, fy))
            if fy == fx:  # y lies in one of the three pieces of x's face
                pieces = [jy, len(Fs) - 2, len(Fs) - 1]
                jy = max(pieces, key=lambda j: _bary(Vs[Fs[j]], y).min())
            Vs, Fs, t = _split(Vs, Fs, jy, y)
            d = float(igl.exact_geodesic(Vs, Fs, VS=np.array([s]), VT=np.array([t]))[0])
            if d <= R or len(near) == len(F):
                break
            R *= 2.0
        out[i] = d
    return out


def _split(V: np.ndarray, F: np.ndarray, j: int, x: np.ndarray):
    """Face ``j`` split at ``x`` into three (the first in place, two appended)."""
    s = len(V)
    a, b, c = F[j]
    F = np.vstack([F, [[b, c, s], [c, a, s]]])
    F[j] = [a, b, s]
    return np.vstack([V, x]), F, s


def _bary(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Barycentrics of ``p`` (projected) in the triangle ``T``."""
    e1, e2, d = T[1] - T[0], T[2] - T[0], p - T[0]
    G = np.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
    u, v = np.linalg.solve(G, [d @ e1, d @ e2])
    return np.array([1 - u - v, u, v])


def measure(folder: Path, names: list[str], meshes: list[TriMesh], geodesic: bool) -> dict:
    """Connectivity and validity of the quad meshes in ``folder``, and each non-reference one's
    errors against ground truth where it shares the reference's faces."""
    quads = [read_quads(folder / f"quads_{n}.obj", m) for n, m in zip(names, meshes)]
    identical = all(np.array_equal(Q, quads[0][1]) for _, Q in quads)
    row = {"identical_connectivity": identical, "checks": {}, "truth": {}}
    for n, (V, Q), m in zip(names, quads, meshes):
        q = argparse.Namespace(V=V, Q=Q)
        row["checks"][n] = quad_checks(q, m)
    ref, (Va, _) = meshes[0], quads[0]
    pa, _ = locate(ref, Va, eps=0.0)
    for n, (V, _), m in zip(names[1:], quads[1:], meshes[1:]):
        if not np.array_equal(m.F, ref.F):
            continue
        truth = np.einsum("kj,kjd->kd", pa.bary, m.V[m.F[pa.face]])
        scale = np.sqrt(m.total_area)
        t = {"euclidean": error_stats(np.linalg.norm(V - truth, axis=1) / scale)}
        if geodesic:
            t["geodesic"] = error_stats(point_geodesics(m, V, truth) / scale)
        row["truth"][n] = t
    return row


def run(argv: list[str]) -> None:
    code = cli([str(a) for a in argv])
    if code != 0:
        raise SystemExit(f"layoutopt {argv[0]} failed with status {code}")


def smpl_layout(args, out: Path) -> Path:
    layout = out / "man_layout.obj"
    if not layout.exists():
        run(["layout", "--mesh", MESHES / "human_man.obj", "--out", layout, "--method", "auto"]
            + ["--patches", args.patches, "--seed", 0, "--threads", args.threads])  # fmt: skip
    return layout


def common(args) -> list:
    return ["--iterations", args.iterations, "--quads", args.quads, "--threads", args.threads]


def smpl_pair(args, out: Path) -> dict:
    layout = smpl_layout(args, out)
    man, woman = MESHES / "human_man.obj", MESHES / "human_woman.obj"
    folder = out / "smpl_pair"
    run(["correspond", "--mesh-a", man, "--mesh-b", woman, "--layout", layout, "--out", folder]
        + ["--no-picture", *common(args)])  # fmt: skip
    summary = json.loads((folder / "summary.json").read_text())
    row = measure(folder, ["a", "b"], [load_mesh(man), load_mesh(woman)], True)
    row["summary_truth"] = summary["truth"]
    row["chords"] = summary["quads"]["chords"]
    row["notes"] = summary["notes"]
    return row


def smpl_collection(args, out: Path) -> dict:
    layout = smpl_layout(args, out)
    V, F = read_mesh(MESHES / "human_woman.obj")
    third = out / "human_woman_swayed.obj"
    write_mesh(third, swayed(V), F)
    paths = [MESHES / "human_man.obj", MESHES / "human_woman.obj", third]
    folder = out / "smpl_collection"
    run(["collection", "--mesh-a", paths[0], "--mesh-b", *paths[1:], "--layout", layout]
        + ["--out", folder, *common(args)])  # fmt: skip
    summary = json.loads((folder / "summary.json").read_text())
    row = measure(folder, ["a", "b1", "b2"], [load_mesh(p) for p in paths], True)
    row["chords"] = summary["quads"]["chords"]
    row["notes"] = summary["notes"]
    return row


def generated(args, out: Path) -> dict:
    V, F = shapes.rounded_cube()
    paths = [out / f"cube_{n}.obj" for n in ("plain", "twisted", "bulged")]
    for p, X in zip(paths, (V, twisted(V), bulged(V))):
        write_mesh(p, X, F)
    cage = out / "cube_cage.obj"
    save_cage(cage, *cube_cage(k=2, samples_per_arc=1, fit_to=V))
    folder = out / "generated"
    run(["collection", "--mesh-a", paths[0], "--mesh-b", *paths[1:], "--layout", cage]
        + ["--out", folder, "--keep-orientation", *common(args)])  # fmt: skip
    summary = json.loads((folder / "summary.json").read_text())
    row = measure(folder, ["a", "b1", "b2"], [load_mesh(p) for p in paths], True)
    row["chords"] = summary["quads"]["chords"]
    row["notes"] = summary["notes"]
    return row


CASES = {"smpl_pair": smpl_pair, "smpl_collection": smpl_collection, "generated": generated}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--patches", type=int, default=150)
    p.add_argument("--iterations", type=int, default=150)
    p.add_argument("--quads", type=int, default=3000)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    result_file = args.out / "compatible_quads.json"
    result = json.loads(result_file.read_text()) if result_file.exists() else {}
    for case in args.cases.split(","):
        result[case] = {
            "iterations": args.iterations,
            "quads": args.quads,
            **CASES[case](args, args.out),
        }
        atomic_write_json(result_file, result)
        print(case, json.dumps(result[case], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
