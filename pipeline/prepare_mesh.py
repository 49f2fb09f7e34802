"""Rule ``mesh``: a built-in shape or a mesh file, isotropically remeshed, written as OBJ.

The output stays in the source's own coordinates; every consumer normalizes on load (unit area,
area centroid at the origin), so cages made for the original coordinates keep fitting.
"""

from __future__ import annotations

import argparse
import sys

from layoutopt.cli.options import BOUNDS
from layoutopt.io import write_mesh
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.remesh import isotropic_remesh
from pipeline import run_script


def prepare(source: str, faces: int | None, noise: float, seed: int):
    """``source`` is ``builtin:<name>`` or a mesh file path."""
    if source.startswith("builtin:"):
        return shapes.builtin(source.removeprefix("builtin:"), faces=faces, seed=seed)
    mesh = load_mesh(source, normalize=False)
    V, F = mesh.V, mesh.F
    if faces:
        V, F = isotropic_remesh(V, F, target_faces=faces, name=source)
    if noise > 0:
        V, F = shapes.noisy(V, F, noise, seed)
    return V, F


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--source", required=True, help="builtin:<name> or a mesh file")
    p.add_argument(
        "--faces",
        type=BOUNDS["faces"].parser(),
        default=None,
        help=f"remesh to about this many faces, {BOUNDS['faces'].text()}",
    )
    p.add_argument("--noise", type=float, default=0.0, help="normal noise (times mean edge length)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)

    def body() -> None:
        V, F = prepare(a.source, a.faces, a.noise, a.seed)
        TriMesh(V, F, name=a.source)  # validate before writing
        write_mesh(a.out, V, F)

    return run_script("prepare_mesh", body)


if __name__ == "__main__":
    sys.exit(main())
