"""Rule ``figures``: per shape, the quality histograms of its quad meshes (ours, Laplacian,
unoptimized, QuadriFlow) with the energy curve, and their renders side by side from one camera."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from evaluation.plots import quality_figure, render_side_by_side, view_camera
from layoutopt.errors import MeshError
from layoutopt.io import read_json, read_obj_polygons
from layoutopt.quads.quality import quad_quality
from pipeline import run_script


def figures(
    names: list[str], quads: list[Path], history: Path, title: str, out_hist: Path, out_render: Path
) -> None:
    meshes, qualities = {}, {}
    for name, path in zip(names, quads, strict=True):
        V, Q = read_obj_polygons(path, MeshError, "quad mesh")
        Q = np.asarray(Q, dtype=np.int64)
        qualities[name] = quad_quality(V, Q)
        meshes[name] = (V, Q, qualities[name].scaled_jacobian)
    energy = [r["energy"] for r in read_json(history, "history")["records"]]
    quality_figure(qualities, out_hist, energy=energy, title=title)
    V0 = meshes[names[0]][0]
    render_side_by_side(meshes, out_render, view_camera(V0, (0.35, 0.25, 1.0)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--names", nargs="+", required=True, help="method of each quad mesh")
    p.add_argument("--quads", nargs="+", required=True, type=Path, help="quad mesh OBJ per method")
    p.add_argument("--history", required=True, type=Path)
    p.add_argument("--title", default="")
    p.add_argument("--histograms", required=True, type=Path, help="output PNG")
    p.add_argument("--renders", required=True, type=Path, help="output PNG")
    a = p.parse_args(argv)
    return run_script(
        "figures",
        lambda: figures(a.names, a.quads, a.history, a.title, a.histograms, a.renders),
    )


if __name__ == "__main__":
    sys.exit(main())
