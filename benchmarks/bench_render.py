"""Pictures of a 300,000-face surface in seconds: the before/after and layout pictures drawn on a
decimated copy of the surface (:func:`layoutopt.render.screen_surface`), the layout exact.

Case: pymeshlab's bundled bunny (56k faces) subdivided twice (midpoints) and decimated back to
``--faces`` (default 300,000), unit area; a QuadriFlow layout of ``--patches`` patches made on the
bundled bunny and embedded on the dense one (closest points, shortened sleeves). Timed, each
``--repeats`` times (medians), at 1 thread:

* ``overlay``: :func:`~layoutopt.overlay.overlay.build_overlay` (the optimizer has it already when
  it draws ``before.png`` / ``after.png``; ``layoutopt render`` builds it);
* ``patches``: the picture of ``before.png`` / ``after.png`` (front and side, patches tinted,
  arcs and nodes), :func:`layoutopt.optimize.run.render`;
* ``layout``: the picture without patch colours (``initial.png``);
* with ``--exact``, once, ``patches`` drawing every face (no decimation), the former way.

Wall and CPU seconds are both recorded: on the shared machine the process's CPU time is the
better estimate of a quiet machine's wall time (everything runs on one thread).

Issue 25 asks for every picture in at most 10 s on a 300k mesh.

Usage::

    python benchmarks/bench_render.py [--faces 300000] [--patches 150] [--repeats 3] [--exact]
        [--out benchmarks/results/bench_render.json]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import common
import numpy as np
import pymeshlab

from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.layout.init import quadriflow_cage
from layoutopt.optimize.run import render
from layoutopt.overlay.overlay import build_overlay
from layoutopt.render import render_embedding, screen_face_count
from layoutopt.surface.shapes import bundled_bunny_path


def cpu_timed(fn, repeats: int) -> tuple[dict, object]:
    """:func:`common.timed` with the process's CPU seconds too (``cpu_median``): on a shared,
    loaded machine the CPU time is what the wall time is on a quiet one (one thread)."""
    cpu = []

    def counted():
        t = time.process_time()
        out = fn()
        cpu.append(time.process_time() - t)
        return out

    stats, out = common.timed(counted, repeats, warmup=0)
    return {**stats, "cpu_median": float(np.median(cpu))}, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--faces", type=int, default=300_000)
    p.add_argument("--patches", type=int, default=150)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--exact", action="store_true", help="also time one picture without decimation")
    p.add_argument("--out", type=Path, default=common.RESULTS / "bench_render.json")
    a = p.parse_args()
    common.set_threads(1)

    t = time.perf_counter()
    V, F = common.dense_bunny(a.faces)
    mesh = TriMesh(V, F, name="dense bunny").normalized()
    src = pymeshlab.MeshSet()
    src.load_new_mesh(bundled_bunny_path())
    Vb = mesh.transform.apply(src.current_mesh().vertex_matrix())
    Fb = src.current_mesh().face_matrix()
    Vc, polys = quadriflow_cage(Vb, Fb, a.patches, name="bunny")
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    emb.paths  # noqa: B018  (the sleeves, shortened: part of the set-up)
    setup = time.perf_counter() - t
    print(f"set-up: {mesh.num_faces:,} faces, {emb.layout.num_patches} patches in {setup:.1f} s")

    ov_stats, ov = cpu_timed(lambda: build_overlay(emb), a.repeats)
    print(f"overlay: {ov_stats['median']:.2f} s ({ov.num_faces:,} faces, valid {ov.is_valid})")
    result = {"machine": common.machine(), "faces": mesh.num_faces, "setup_s": setup}
    result["patches_in_layout"] = emb.layout.num_patches
    result["overlay"] = ov_stats
    with tempfile.TemporaryDirectory() as tmp:
        pictures = {
            "patches": lambda: render(emb, Path(tmp) / "after.png", ov),
            "layout": lambda: render(emb, Path(tmp) / "initial.png"),
        }
        for name, fn in pictures.items():
            stats, _ = cpu_timed(fn, a.repeats)
            result[name] = stats
            print(
                f"picture {name}: {stats['median']:.2f} s wall, {stats['cpu_median']:.2f} s CPU "
                f"(medians of {a.repeats})"
            )
        if a.exact:
            stats, _ = cpu_timed(
                lambda: render_embedding(emb, Path(tmp) / "exact.png", ov, max_faces=10**9), 1
            )
            result["patches_exact"] = stats
            print(
                f"picture patches, every face drawn: {stats['median']:.2f} s wall, "
                f"{stats['cpu_median']:.2f} s CPU"
            )
    result["drawn_faces"] = screen_face_count((1600, 800))
    common.write_json(a.out, result)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
