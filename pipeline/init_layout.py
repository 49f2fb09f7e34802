"""Rule ``layout``: an initial layout cage for a mesh (procedural cube/torus grid, or QuadriFlow).

The cage is written in the mesh file's own coordinates, as published layouts come.
"""

from __future__ import annotations

import argparse
import sys

from layoutopt.errors import LayoutoptError
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage, torus_grid_cage
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.surface.mesh import load_mesh
from pipeline import run_script


def make_cage(mesh_path: str, method: str, patches: int, k: int, perturb: float, seed: int):
    mesh = load_mesh(mesh_path, normalize=False)
    if method == "quadriflow":
        return quadriflow_cage(mesh.V, mesh.F, patches, seed=seed, name=mesh_path)
    if method == "cube":
        Vc, polys = cube_cage(k=k, fit_to=mesh.V)
    elif method == "torus_grid":
        Vc, polys = torus_grid_cage(k, max(3, k // 2), samples_per_arc=1)
    else:
        raise LayoutoptError(f"unknown layout method {method!r} (quadriflow, cube, torus_grid)")
    if perturb > 0:
        Vc = perturb_cage(Vc, polys, perturb, seed)
    return Vc, polys


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mesh", required=True)
    p.add_argument("--method", default="quadriflow", choices=["quadriflow", "cube", "torus_grid"])
    p.add_argument("--patches", type=int, default=150, help="QuadriFlow target patch count")
    p.add_argument("--k", type=int, default=1, help="cube: patches per side; torus_grid: n")
    p.add_argument("--perturb", type=float, default=0.0, help="random corner displacement")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    return run_script(
        "init_layout",
        lambda: save_cage(a.out, *make_cage(a.mesh, a.method, a.patches, a.k, a.perturb, a.seed)),
    )


if __name__ == "__main__":
    sys.exit(main())
