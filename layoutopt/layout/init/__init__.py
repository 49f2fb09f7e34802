"""Layout initialization: procedural cages, QuadriFlow coarse quad cages, automatic layouts that
keep features (a fine QuadriFlow mesh simplified, :mod:`~layoutopt.layout.init.auto`), and layouts
read from an existing quad mesh (its base complex; its motorcycle graph, with T-junctions).

Every initializer returns a polygon cage ``(Vc (k, 3) float64, polygons: list[list[int]])`` in the
coordinates of the mesh it was given (the format and the checks: :mod:`layoutopt.layout.cage`;
:func:`layout_from_quad_mesh` returns it inside a :class:`QuadLayout` with each patch's grid);
:func:`layoutopt.embedding.embed_cage` turns a cage into a layout and an initial embedding.
"""

from layoutopt.layout.init.auto import AutoLayout, auto_layout
from layoutopt.layout.init.base_complex import QuadLayout, layout_from_quad_mesh
from layoutopt.layout.init.motorcycle import (
    MotorcycleGraph,
    layout_from_motorcycle,
    motorcycle_graph,
)
from layoutopt.layout.init.procedural import (
    cube_cage,
    cut_corner,
    hemisphere_grid_cage,
    perturb_cage,
    split_into_triangles,
    split_with_tjunctions,
    torus_grid_cage,
    tube_grid_cage,
)
from layoutopt.layout.init.quadriflow import quadriflow_cage

__all__ = [
    "AutoLayout",
    "MotorcycleGraph",
    "QuadLayout",
    "auto_layout",
    "cube_cage",
    "cut_corner",
    "hemisphere_grid_cage",
    "layout_from_motorcycle",
    "layout_from_quad_mesh",
    "motorcycle_graph",
    "perturb_cage",
    "quadriflow_cage",
    "split_into_triangles",
    "split_with_tjunctions",
    "torus_grid_cage",
    "tube_grid_cage",
]
