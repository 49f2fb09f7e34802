"""layoutopt: embedding optimization of layouts on triangle meshes via distortion minimization."""

from .errors import EmbeddingError, LayoutError, LayoutoptError, MeshError
from .mesh import TriMesh, load_mesh
from .surface_point import SurfacePoints, locate

__all__ = [
    "EmbeddingError",
    "LayoutError",
    "LayoutoptError",
    "MeshError",
    "SurfacePoints",
    "TriMesh",
    "load_mesh",
    "locate",
]
__version__ = "0.1.0"
