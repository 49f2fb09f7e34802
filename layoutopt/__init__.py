"""layoutopt: embedding optimization of layouts on triangle meshes via distortion minimization."""

from .embedding import Embedding, load_layout
from .errors import EmbeddingError, LayoutError, LayoutoptError, MeshError
from .layout import Layout
from .mesh import TriMesh, load_mesh
from .surface_point import SurfacePoints, locate

__all__ = [
    "Embedding",
    "EmbeddingError",
    "Layout",
    "LayoutError",
    "LayoutoptError",
    "MeshError",
    "SurfacePoints",
    "TriMesh",
    "load_layout",
    "load_mesh",
    "locate",
]
__version__ = "0.1.0"
