"""Stage 3, the embedding: nodes as surface points, arcs as piecewise geodesics in fixed homotopy
classes, node moves by straightest geodesics, resampling."""

from layoutopt.embedding.embedding import Embedding, embed_cage, load_layout

__all__ = ["Embedding", "embed_cage", "load_layout"]
