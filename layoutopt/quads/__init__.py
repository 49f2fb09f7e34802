"""Quad meshes from embedded quad layouts (paper, Section 7.5): chord integers
(:mod:`~layoutopt.quads.sizes`) and integer-grid extraction (:mod:`~layoutopt.quads.extract`)."""
