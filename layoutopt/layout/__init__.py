"""Stage 2, the layout: the combinatorial cell complex (corners, sampled arcs, patches, rotation
system), polygon cages, and layout initialization."""

from layoutopt.layout.layout import Layout

__all__ = ["Layout"]
