"""layoutopt: embedding optimization of layouts on triangle meshes via distortion minimization."""

from layoutopt.embedding.embedding import Embedding, load_layout
from layoutopt.errors import EmbeddingError, LayoutError, LayoutoptError, MeshError
from layoutopt.layout.layout import Layout
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.points import SurfacePoints, locate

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
