# Default pipeline run on built-in data (generated shapes and pymeshlab's bundled bunny).
# Each shape: a mesh source (builtin:<name> or a file path), the remeshing target, and how the
# initial layout is made. Outputs go to <results>/<shape>/.
results: results
# Optimizer options for every shape (iterations, w_align, sample_spacing; a shape's own
# `optimize:` entry overrides them). Unset keys keep layoutopt's defaults; 150 iterations keep
# the default run to about a minute on 2 cores.
optimize: {iterations: 150}

shapes:
  bunny:
    source: builtin:bunny
    faces: 6000
    layout: {method: quadriflow, patches: 150, seed: 0}
  sphere:
    source: builtin:sphere
    faces: 3000
    layout: {method: cube, k: 1, perturb: 0.25, seed: 1}
    # A sphere has no principal directions: the curvature field the alignment term follows is
    # arbitrary, so the distortion alone decides (and puts the corners on an inscribed cube).
    optimize: {w_align: 0}
  torus:
    source: builtin:torus
    faces: 3000
    layout: {method: torus_grid, k: 6, seed: 0}
