"""Stage 1, the surface: validated triangle meshes, points on them, remeshing, built-in shapes and
the 4-RoSy direction field."""

from layoutopt.surface.mesh import Similarity, TriMesh, load_mesh
from layoutopt.surface.points import SurfacePoints, locate

__all__ = ["Similarity", "SurfacePoints", "TriMesh", "load_mesh", "locate"]
