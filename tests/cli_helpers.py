"""Running the command line in-process, and the small inputs its tests share."""

from pathlib import Path

import numpy as np

from layoutopt.cli import main
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.surface import shapes


def cli(capsys, *args) -> tuple[int, str]:
    """Exit status and stderr of ``layoutopt ARGS`` (argparse errors exit through SystemExit)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def write_cube_on_sphere(folder: Path) -> tuple:
    """``sphere.obj`` (an icosphere of radius 2, 320 faces) and ``cube.obj`` (a cube cage fitted
    to it, one sample per arc) in ``folder``; returns the sphere's ``(V, F)``."""
    V, F = shapes.icosphere(2, radius=2.0)
    write_mesh(folder / "sphere.obj", V, F)
    save_cage(folder / "cube.obj", *cube_cage(k=1, samples_per_arc=1, fit_to=V))
    return V, F


def write_sphere_pair(folder: Path) -> tuple:
    """``sphere.obj`` (a unit icosphere, 320 faces), ``ellipsoid.obj`` (the same faces, axes
    1.5, 1, 0.8: a non-isometric pair with a known correspondence) and ``cube.obj`` (a cube cage
    fitted to the sphere, one sample per arc) in ``folder``; returns the sphere's ``(V, F)``."""
    V, F = shapes.icosphere(2)
    write_mesh(folder / "sphere.obj", V, F)
    write_mesh(folder / "ellipsoid.obj", V * np.array([1.5, 1.0, 0.8]), F)
    save_cage(folder / "cube.obj", *cube_cage(k=1, samples_per_arc=1, fit_to=V))
    return V, F
