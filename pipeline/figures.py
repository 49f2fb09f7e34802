"""Rule ``figures``: per shape, the quality histograms of its quad meshes (ours, Laplacian,
unoptimized, QuadriFlow) with the energy curve, and their renders, one panel per method with its
key figures: from the shape's front and side cameras, and a close-up of each method's worst quad."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from layoutopt.errors import MeshError
from layoutopt.io import read_json, read_obj_polygons
from layoutopt.quads.quality import quad_quality
from pipeline import run_script
from pipeline.plots import quad_panels, quality_figure


def figures(
    names: list[str],
    quads: list[Path],
    history: Path,
    title: str,
    out_hist: Path,
    out_renders: dict[str, Path],
) -> None:
    """``out_renders`` maps a view (``front``, ``side``, ``worst``) to its picture."""
    meshes, qualities = {}, {}
    for name, path in zip(names, quads, strict=True):
        V, Q = read_obj_polygons(path, MeshError, "quad mesh")
        Q = np.asarray(Q, dtype=np.int64)
        qualities[name] = quad_quality(V, Q)
        meshes[name] = (V, Q, qualities[name])
    energy = [r["energy"] for r in read_json(history, "history")["records"]]
    quality_figure(qualities, out_hist, energy=energy, title=title)
    for view, out in out_renders.items():
        quad_panels(meshes, out, view=view)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--names", nargs="+", required=True, help="method of each quad mesh")
    p.add_argument("--quads", nargs="+", required=True, type=Path, help="quad mesh OBJ per method")
    p.add_argument("--history", required=True, type=Path)
    p.add_argument("--title", default="")
    p.add_argument("--histograms", required=True, type=Path, help="output PNG")
    p.add_argument("--renders", required=True, type=Path, help="output PNG, front view")
    p.add_argument("--renders-side", required=True, type=Path, help="output PNG, side view")
    p.add_argument("--renders-worst", required=True, type=Path, help="output PNG, worst quads")
    a = p.parse_args(argv)
    renders = {"front": a.renders, "side": a.renders_side, "worst": a.renders_worst}
    return run_script(
        "figures",
        lambda: figures(a.names, a.quads, a.history, a.title, a.histograms, renders),
    )


if __name__ == "__main__":
    sys.exit(main())
