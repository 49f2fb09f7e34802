"""Layout initialization: procedural cages and QuadriFlow coarse quad cages.

Every initializer returns a polygon cage ``(Vc (k, 3) float64, polys: list[list[int]])`` in the
coordinates of the mesh it was given (the format and the checks: :mod:`layoutopt.layout.cage`);
:func:`layoutopt.embedding.embed_cage` turns a cage into a layout and an initial embedding.
"""

from layoutopt.layout.init.procedural import cube_cage, perturb_cage, torus_grid_cage
from layoutopt.layout.init.quadriflow import quadriflow_cage

__all__ = [
    "cube_cage",
    "perturb_cage",
    "quadriflow_cage",
    "torus_grid_cage",
]
