"""A generated family of non-isometric pairs with a known correspondence (issue 23).

Four closed shapes A (genus 0: a sphere-like blob, pymeshlab's bunny remeshed, a rounded cube;
genus 1: a torus), each with five smooth deformations B:

* ``stretch``: 1.5x along x;
* ``bend``: the issue's pair, 1.3x along x, bent by a sine of 15 % of the size along y, 0.85x
  along z;
* ``twist``: :func:`evaluation.compatible_quads.twisted` about z, +-29 degrees at the ends;
* ``bulges``: three Gaussian bumps along the normals (height 12 %, width 25 % of the size);
* ``remeshed``: A remeshed isotropically to 1.6x its faces (other connectivity and resolution),
  then 1.2x along y.

All deformations act on A in a frame of its own (centre of the bounding box at the origin, the
largest extent 1), so they mean the same on every shape. The blob, the cube and the torus carry
three small bumps of different heights (:data:`RELIEF`): without them they have symmetries
(the torus about its axis) that give correspondences as good as the known one. The known
correspondence of A's vertex ``i``: B's vertex ``i`` (the first four share A's faces); for
``remeshed`` the closest point of A's vertex on the remeshed surface (it lies on A: pymeshlab
reprojects), its face and barycentrics carried to the stretched copy.

Each A gets an automatic layout (``--method auto`` with ``--patches``, seed 0; 100 to 250
patches), each pair :func:`~layoutopt.correspond.common.common_layout` (B aligned by the
identity of the normalized frames, see :func:`run_pair`; then the warp and the projection) and
:func:`~layoutopt.correspond.map.map_pair` (what ``layoutopt correspond`` runs). Measured per
pair: whether B started (the notes), whether both were optimized, whether both embeddings are
valid overlays and every image of A's vertices finite, and the map's error: ``|image of A's
vertex i on B - its true image|`` relative to the square root of B's area (Euclidean, both in
B's normalized frame, as ``correspond``'s ``summary.json`` ``truth``), mean, p95 and max.

Usage::

    python -m evaluation.deformed_pairs --out DIR [--shapes blob,bunny,cube,torus]
        [--deformations stretch,bend,twist,bulges,remeshed] [--patches 150] [--iterations 200]
        [--threads 1]
    python -m evaluation.deformed_pairs --out DIR --issue   # the issue's bent pair, 17k faces
    python -m evaluation.deformed_pairs --out DIR --warp-only   # the warp alone, no layouts

Writes ``DIR/deformed_pairs.json`` (after every pair, so an interrupted run keeps what it had;
a rerun skips the pairs it has) and ``DIR/deformed_pairs.md`` (the table). ``--warp-only``
measures the warp alone, a few CPU seconds a pair: the closest points on B of A's warped
vertices against their true images (the start B's projection gets), in
``DIR/warp_only.json`` and ``DIR/warp_only.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from evaluation.compatible_quads import twisted
from evaluation.correspondence import make_layout
from layoutopt.correspond.align import Alignment
from layoutopt.correspond.common import common_layout
from layoutopt.correspond.map import map_pair
from layoutopt.correspond.quads import error_stats
from layoutopt.correspond.warp import fit_warp
from layoutopt.errors import LayoutoptError
from layoutopt.files import atomic_write_json, atomic_write_text
from layoutopt.io import write_mesh
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.points import locate
from layoutopt.surface.remesh import isotropic_remesh
from layoutopt.threads import set_threads

#: p95 of the map error (relative to the square root of B's area) the issue asks for.
TARGET_P95 = 0.05


def blob(subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A sphere-like blob: an icosphere with a smooth radial relief of up to about 25 %."""
    V, F = shapes.icosphere(subdivisions)
    x, y, z = V.T
    r = 1.0 + 0.15 * x * y + 0.12 * np.cos(2.5 * z) + 0.08 * x**3
    return V * r[:, None], F


#: Bumps that break a shape's symmetries: centres (the vertices nearest these points of the
#: unit frame), heights and width. A symmetric shape (the rounded cube, the torus about its axis,
#: the blob nearly) has several correspondences with B as good as the known one, and neither
#: the alignment nor the layout can tell them apart.
RELIEF = (
    np.array([[0.5, 0.25, 0.3], [-0.3, 0.5, -0.2], [0.1, -0.45, 0.4]]),
    np.array([0.08, 0.06, 0.05]),
    0.15,
)


def normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``(n, 3)`` area-weighted unit vertex normals."""
    mesh = TriMesh(V, F, name="normals")
    N = np.zeros_like(mesh.V)
    for k in range(3):
        np.add.at(N, mesh.F[:, k], mesh.face_normals_unnormalized)
    return N / np.linalg.norm(N, axis=1, keepdims=True)


def bumped(V, F, centres: np.ndarray, heights: np.ndarray, width: float) -> np.ndarray:
    """``V`` moved along its normals by Gaussian bumps (standard deviation ``width``) of
    ``heights`` at the vertices ``centres``."""
    h = np.zeros(len(V))
    for c, height in zip(centres, heights):
        h += height * np.exp(-(np.linalg.norm(V - V[c], axis=1) ** 2) / (2 * width**2))
    return V + h[:, None] * normals(V, F)


def asymmetric(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` in :func:`unit_frame` with the :data:`RELIEF` bumps."""
    V = unit_frame(V)
    points, heights, width = RELIEF
    centres = [int(np.argmin(np.linalg.norm(V - p, axis=1))) for p in points]
    return bumped(V, F, np.array(centres), heights, width), F


SHAPES: dict[str, Callable[[], tuple[np.ndarray, np.ndarray]]] = {
    "blob": lambda: asymmetric(*blob()),
    "bunny": lambda: shapes.builtin("bunny", faces=6000),
    "cube": lambda: asymmetric(*shapes.rounded_cube(20)),
    "torus": lambda: asymmetric(*shapes.torus(64, 32)),
}


def unit_frame(V: np.ndarray) -> np.ndarray:
    """``V`` with the centre of its bounding box at the origin and its largest extent 1."""
    lo, hi = V.min(0), V.max(0)
    return (V - (lo + hi) / 2) / float((hi - lo).max())


def stretch(V: np.ndarray, factors=(1.5, 1.0, 1.0)) -> np.ndarray:
    """Scaled by ``factors`` along x, y, z."""
    return V * np.asarray(factors, dtype=np.float64)


def bend(V: np.ndarray) -> np.ndarray:
    """The issue's deformation: 1.3x along x, 0.85x along z, and y moved by 15 % of the size
    times a half sine over x (the middle against the ends: a bend)."""
    lo, hi = V[:, 0].min(), V[:, 0].max()
    t = (V[:, 0] - lo) / (hi - lo)
    X = stretch(V, (1.3, 1.0, 0.85))
    X[:, 1] += 0.15 * np.sin(np.pi * t)
    return X


def twist(V: np.ndarray) -> np.ndarray:
    """:func:`~evaluation.compatible_quads.twisted` by 0.08 of a turn: +-29 degrees at the ends."""
    return twisted(V, turns=0.08)


def bulges(V: np.ndarray, F: np.ndarray, count: int = 3) -> np.ndarray:
    """``count`` Gaussian bumps along the area-weighted vertex normals, height 0.12 and width
    (standard deviation) 0.25, centred at farthest-point vertices (from vertex 0)."""
    centres = [0]
    d = np.linalg.norm(V - V[0], axis=1)
    for _ in range(count):
        centres.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(V - V[centres[-1]], axis=1))
    return bumped(V, F, np.array(centres[1:]), np.full(count, 0.12), 0.25)


def remeshed(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A remeshed to 1.6x its faces and stretched 1.2x along y; and the true image of every
    vertex of A on it, ``(n_A, 3)``."""
    Vr, Fr = isotropic_remesh(V, F, target_faces=int(1.6 * len(F)), name="remeshed")
    points, _ = locate(TriMesh(Vr, Fr, name="remeshed"), V, eps=0.0)
    Vb = stretch(Vr, (1.0, 1.2, 1.0))
    truth = np.einsum("kj,kjd->kd", points.bary, Vb[Fr[points.face]])
    return Vb, Fr, truth


DEFORMATIONS = ("stretch", "bend", "twist", "bulges", "remeshed")


def deformed(name: str, V: np.ndarray, F: np.ndarray):
    """``(V_B, F_B, truth)``: the deformation ``name`` of A (in :func:`unit_frame`) and the true
    image of each of A's vertices, in B's file coordinates."""
    if name == "remeshed":
        return remeshed(V, F)
    if name == "bulges":
        Vb = bulges(V, F)
    else:
        Vb = {"stretch": stretch, "bend": bend, "twist": twist}[name](V)
    return Vb, F, Vb


def run_pair(
    mesh_a: TriMesh, emb_a, path_b: Path, truth: np.ndarray, cfg, principal_axes: bool = False
) -> dict:
    """``common_layout`` and ``map_pair`` of one pair, and its measurements. Every B is a
    deformation of A in place, so B's alignment is the identity of the two normalized frames
    and the warp (:func:`~layoutopt.correspond.warp.fit_warp`, affine first) fits the rest;
    ``principal_axes``: ``correspond``'s default alignment instead. A similarity ICP from the
    identity (``--keep-orientation``) turns a near-symmetric A stretched 1.5x by about 19
    degrees to spread the stretch, which the warp cannot take back."""
    mesh_b = load_mesh(path_b)
    t0 = time.process_time()
    row: dict = {"faces_b": mesh_b.num_faces}
    al = None if principal_axes else Alignment(np.eye(3), 1.0, np.zeros(3), 0.0, "identity")
    try:
        pair = common_layout(emb_a, mesh_b, config_a=cfg, config_b=cfg, alignment=al)
    except LayoutoptError as exc:
        row.update(started=False, error=str(exc), cpu_seconds=time.process_time() - t0)
        return row
    maps = map_pair(pair.a, pair.b)
    row["cpu_seconds"] = time.process_time() - t0
    X = maps.vertices_ab.X
    # Both in B's normalized frame, as correspond's summary measures it.
    err = np.linalg.norm(X - mesh_b.transform.apply(truth), axis=1) / np.sqrt(mesh_b.total_area)
    valid = [build_overlay(e).is_valid for e in (pair.a, pair.b)]
    row.update(
        started=True,
        notes=pair.notes,
        alignment_error=pair.alignment.error,
        iterations=[len(pair.history_a), len(pair.history_b)],
        optimized=bool(pair.history_a) and bool(pair.history_b),
        valid=all(valid) and bool(np.isfinite(X).all()),
        error=error_stats(err),
    )
    return row


def warp_pair(mesh_a: TriMesh, mesh_b: TriMesh, truth: np.ndarray) -> dict:
    """The warp of one pair alone (B aligned by the identity, as :func:`run_pair`): the error of
    the closest points on B of A's warped vertices against their true images ``truth`` (``(n_A,
    3)``, B's file coordinates), relative to the square root of B's area, its residual and its
    CPU seconds."""
    t0 = time.process_time()
    warp = fit_warp(mesh_a, mesh_b, Alignment(np.eye(3), 1.0, np.zeros(3), 0.0, "identity"))
    cpu = time.process_time() - t0
    points, _ = locate(mesh_b, warp.apply(mesh_a.V))
    err = np.linalg.norm(points.positions(mesh_b) - mesh_b.transform.apply(truth), axis=1)
    return {
        "error": error_stats(err / np.sqrt(mesh_b.total_area)),
        "residual": warp.error,
        "cpu_seconds": cpu,
        "loadavg": os.getloadavg(),
    }


def run_warps(args) -> dict:
    """:func:`warp_pair` on every pair of the family."""
    out = Path(args.out)
    result: dict = {"pairs": {}}
    for shape in args.shapes.split(","):
        V, F = SHAPES[shape]()
        V = unit_frame(V)
        write_mesh(out / f"{shape}.obj", V, F)
        mesh_a = load_mesh(out / f"{shape}.obj")
        for d in args.deformations.split(","):
            Vb, Fb, truth = deformed(d, V, F)
            write_mesh(out / f"{shape}_{d}.obj", Vb, Fb)
            row = warp_pair(mesh_a, load_mesh(out / f"{shape}_{d}.obj"), truth)
            result["pairs"][f"{shape}/{d}"] = row
            print(shape, d, json.dumps(row["error"]))
    atomic_write_json(out / "warp_only.json", result)
    lines = ["| A | B | mean | p95 | max | residual | CPU s |", "|---|---|---|---|---|---|---|"]
    for key, r in result["pairs"].items():
        e = r["error"]
        lines.append(
            f"| {key.replace('/', ' | ')} | {e['mean']:.4f} | {e['p95']:.4f} | {e['max']:.4f} "
            f"| {r['residual']:.4f} | {r['cpu_seconds']:.1f} |"
        )
    atomic_write_text(out / "warp_only.md", "\n".join(lines) + "\n")
    return result


def run_family(args) -> dict:
    out = Path(args.out)
    result_file = out / "deformed_pairs.json"
    result = json.loads(result_file.read_text()) if result_file.exists() else {}
    result.update(
        threads=args.threads,
        iterations=args.iterations,
        patches=args.patches,
        alignment="principal axes + ICP" if args.principal_axes else "identity",
    )
    result.setdefault("pairs", {})
    cfg = OptimizerConfig(iterations=args.iterations)
    for shape in args.shapes.split(","):
        todo = [d for d in args.deformations.split(",") if f"{shape}/{d}" not in result["pairs"]]
        if not todo:
            continue
        V, F = SHAPES[shape]()
        V = unit_frame(V)
        path_a = out / f"{shape}.obj"
        write_mesh(path_a, V, F)
        mesh_a = load_mesh(path_a)
        t0 = time.process_time()
        layout, emb_a = make_layout(mesh_a, "auto", args.patches, seed=0)
        t_layout = time.process_time() - t0
        for d in todo:
            Vb, Fb, truth = deformed(d, V, F)
            path_b = out / f"{shape}_{d}.obj"
            write_mesh(path_b, Vb, Fb)
            row = run_pair(mesh_a, emb_a, path_b, truth, cfg, args.principal_axes)
            row.update(faces_a=mesh_a.num_faces, patches=layout.num_patches)
            row["layout_cpu_seconds"] = t_layout
            row["loadavg"] = os.getloadavg()
            result["pairs"][f"{shape}/{d}"] = row
            atomic_write_json(result_file, result)
            print(shape, d, json.dumps({k: row.get(k) for k in ("started", "valid", "error")}))
    atomic_write_text(out / "deformed_pairs.md", table(result) + "\n")
    return result


def run_issue(args) -> dict:
    """The issue's pair: the bunny remeshed to 17k faces, :func:`bend`, a layout of about 200
    patches."""
    out = Path(args.out)
    V, F = shapes.builtin("bunny", faces=17000)
    V = unit_frame(V)
    path_a, path_b = out / "issue_a.obj", out / "issue_b.obj"
    write_mesh(path_a, V, F)
    write_mesh(path_b, bend(V), F)
    mesh_a = load_mesh(path_a)
    layout, emb_a = make_layout(mesh_a, "auto", args.issue_patches, seed=0)
    cfg = OptimizerConfig(iterations=args.iterations)
    row = run_pair(mesh_a, emb_a, path_b, bend(V), cfg, args.principal_axes)
    row.update(faces_a=mesh_a.num_faces, patches=layout.num_patches, loadavg=os.getloadavg())
    atomic_write_json(out / "issue_pair.json", row)
    print("issue pair", json.dumps(row, indent=1))
    return row


def table(result: dict) -> str:
    """The Markdown table of the family."""
    lines = [
        "| A | B | faces A / B | patches | start | optimized | valid | mean | p95 | max | "
        f"p95 <= {TARGET_P95} | CPU s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in result["pairs"].items():
        shape, d = key.split("/")
        yes = {True: "yes", False: "**no**"}
        if not r["started"]:
            lines.append(
                f"| {shape} | {d} | {r['faces_a']} / {r['faces_b']} | {r['patches']} | **no** "
                f"| - | - | - | - | - | - | {r['cpu_seconds']:.0f} |"
            )
            continue
        e = r["error"]
        lines.append(
            f"| {shape} | {d} | {r['faces_a']} / {r['faces_b']} | {r['patches']} | yes | "
            f"{yes[r['optimized']]} | {yes[r['valid']]} | {e['mean']:.4f} | {e['p95']:.4f} | "
            f"{e['max']:.4f} | {yes[e['p95'] <= TARGET_P95]} | {r['cpu_seconds']:.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--shapes", default=",".join(SHAPES))
    p.add_argument("--deformations", default=",".join(DEFORMATIONS))
    p.add_argument("--patches", type=int, default=150)
    p.add_argument("--iterations", type=int, default=OptimizerConfig().iterations)
    p.add_argument("--issue", action="store_true", help="only the issue's 17k-face bent pair")
    p.add_argument("--issue-patches", type=int, default=206)
    p.add_argument("--warp-only", action="store_true", help="measure the warp alone, no layouts")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--principal-axes",
        action="store_true",
        help="align by principal axes + ICP (correspond's default) instead of the identity",
    )
    args = p.parse_args(argv)
    set_threads(args.threads)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    if args.issue:
        run_issue(args)
    elif args.warp_only:
        run_warps(args)
    else:
        print(table(run_family(args)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
