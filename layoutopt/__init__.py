"""layoutopt: embedding optimization of layouts on triangle meshes via distortion minimization.

The package follows the method's data flow, one subpackage per stage (``docs/architecture.md``):
``surface`` -> ``layout`` -> ``embedding`` -> ``overlay`` -> ``start`` -> ``energy`` ->
``optimize`` -> ``quads`` / ``correspond``. The main verbs are exported here and imported on
first use, so ``import layoutopt`` stays cheap. They take and return the mesh's own coordinates
(a :class:`~layoutopt.start.cage.Cage` says which frame it is in); only file reading and writing
converts from and to the file's (``docs/architecture.md``, "Frames").

Examples
--------
>>> import layoutopt
>>> mesh = layoutopt.load_mesh("bunny.obj")
>>> start = layoutopt.initial_embedding(mesh, layoutopt.make_layout(mesh, "auto"))
>>> opt = layoutopt.Optimizer(start.valid_embedding(), layoutopt.OptimizerConfig(iterations=100))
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
    "Cage": "layoutopt.start.cage",
    "read_cage": "layoutopt.start.cage",
    "make_layout": "layoutopt.start.methods",
    "initial_embedding": "layoutopt.start.initial",
    "transfer_valid": "layoutopt.start.transfer",
    "Objective": "layoutopt.energy.objective",
    "ObjectiveWeights": "layoutopt.energy.objective",
    "Optimizer": "layoutopt.optimize.optimizer",
    "OptimizerConfig": "layoutopt.optimize.optimizer",
    "optimize_run": "layoutopt.optimize.run",
    "embedded_arc_lengths": "layoutopt.quads.sizes",
    "sizes_for_quad_count": "layoutopt.quads.sizes",
    "extract_quads": "layoutopt.quads.extract",
    "evaluate_quads": "layoutopt.quads.quality",
    "quality_summary": "layoutopt.quads.quality",
    # not "correspond": a function of that name would shadow the subpackage layoutopt.correspond
    "common_layout": "layoutopt.correspond.common",
    "set_threads": "layoutopt.threads",
}

__all__ = [
    "Cage",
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
    "common_layout",
    "embed_cage",
    "embedded_arc_lengths",
    "evaluate_quads",
    "extract_quads",
    "initial_embedding",
    "load_layout",
    "load_mesh",
    "locate",
    "make_layout",
    "optimize_run",
    "quality_summary",
    "read_cage",
    "set_threads",
    "sizes_for_quad_count",
    "transfer_valid",
]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'layoutopt' has no attribute {name!r}")
