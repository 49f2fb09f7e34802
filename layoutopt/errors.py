"""Project errors: every bad input raises one of these with a one-line message."""


class LayoutoptError(Exception):
    """Base class; the message is a single line that names the problem and where it is."""


class MeshError(LayoutoptError):
    """The surface mesh is unreadable or unusable (non-manifold, degenerate, ...)."""


class LayoutError(LayoutoptError):
    """The layout is not a valid cell complex or does not fit the surface."""


class EmbeddingError(LayoutoptError):
    """The embedding of a layout in a surface is invalid."""


class SingularMatrixError(EmbeddingError):
    """A patch system cannot be factored (an exactly singular matrix): the embedding's geometry
    is degenerate."""


class CheckpointError(LayoutoptError):
    """A run's checkpoint is unreadable, or does not belong to the run asked to resume from it."""


class ResourceError(LayoutoptError):
    """A request whose estimated memory exceeds the limit (:mod:`layoutopt.limits`)."""
