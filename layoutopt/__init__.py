"""layoutopt: embedding optimization of layouts on triangle meshes via distortion minimization.

The package follows the method's data flow, one subpackage per stage (``docs/architecture.md``):
``surface`` -> ``layout`` -> ``embedding`` -> ``overlay`` -> ``energy`` -> ``optimize``. The main
verbs are exported here and imported on first use, so ``import layoutopt`` stays cheap.

Examples
--------
>>> import layoutopt
>>> mesh = layoutopt.load_mesh("bunny.obj")
>>> layout, emb = layoutopt.load_layout("cage.obj", mesh)
>>> opt = layoutopt.Optimizer(emb, layoutopt.OptimizerConfig(iterations=100))
>>> history = opt.run()
"""

__version__ = "0.1.0"

from layoutopt.errors import EmbeddingError, LayoutError, LayoutoptError, MeshError

#: Public name -> module that defines it.
_EXPORTS = {
    "TriMesh": "layoutopt.surface.mesh",
    "load_mesh": "layoutopt.surface.mesh",
    "SurfacePoints": "layoutopt.surface.points",
    "locate": "layoutopt.surface.points",
    "Layout": "layoutopt.layout.layout",
    "Embedding": "layoutopt.embedding.embedding",
    "embed_cage": "layoutopt.embedding.embedding",
    "load_layout": "layoutopt.embedding.embedding",
    "build_overlay": "layoutopt.overlay.overlay",
    "Objective": "layoutopt.energy.objective",
    "ObjectiveWeights": "layoutopt.energy.objective",
    "Optimizer": "layoutopt.optimize.optimizer",
    "OptimizerConfig": "layoutopt.optimize.optimizer",
    "optimize_run": "layoutopt.optimize.run",
    "set_threads": "layoutopt.threads",
}

__all__ = [
    "Embedding",
    "EmbeddingError",
    "Layout",
    "LayoutError",
    "LayoutoptError",
    "MeshError",
    "Objective",
    "ObjectiveWeights",
    "Optimizer",
    "OptimizerConfig",
    "SurfacePoints",
    "TriMesh",
    "build_overlay",
    "embed_cage",
    "load_layout",
    "load_mesh",
    "locate",
    "optimize_run",
    "set_threads",
]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'layoutopt' has no attribute {name!r}")
