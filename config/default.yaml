# Default pipeline run on built-in data (generated shapes and pymeshlab's bundled bunny).
# Keys are described in config/schema.yaml. Each shape: a mesh source (builtin:<name> or a file
# path), the remeshing target, and how the initial layout is made; outputs go to
# <results>/<shape>/, the tables to <results>/report.md.
results: results
# Optimizer options for every shape (a shape's own `optimize:` entry overrides them). Unset keys
# keep layoutopt's defaults; 150 iterations keep the default run to a few minutes on 2 cores.
optimize: {iterations: 150}
# Quad extraction: about this many quads per shape; QuadriFlow at the same count as a peer.
quads: {quads: 3000, quadriflow: true}
# Sharp features are on by default (creases above 35 degrees, folds left out; none on these
# smooth shapes): `features: false` turns them off, `features: {angle: 40}` sets the angle, here
# or per shape.

shapes:
  bunny:
    source: builtin:bunny
    faces: 6000
    # the automatic feature-following layout (150 patches; no feature inside one patch)
    layout: {method: auto, patches: 150, seed: 0}
    # coarse-to-fine: optimize on a 2,000-face remesh first, then refine on the 6,000 faces
    optimize: {coarse_faces: 2000, refine_iterations: 60}
  sphere:
    source: builtin:sphere
    faces: 3000
    layout: {method: cube, k: 1, perturb: 0.25, seed: 1}
    # A sphere has no principal directions: the curvature field the alignment term follows is
    # arbitrary, so the distortion alone decides (and puts the corners on an inscribed cube).
    optimize: {w_align: 0}
    quads: {quads: 600}
  cube:
    source: builtin:rounded_cube
    faces: 3000
    layout: {method: cube, k: 1, perturb: 0.25, seed: 2}
    quads: {quads: 600}
  torus:
    source: builtin:torus
    faces: 3000
    layout: {method: torus_grid, k: 6, seed: 0}
    quads: {quads: 1200}

# Co-segmentation (paper, Section 7.6): the sphere's cube layout embedded on the rounded cube too,
# optimized on both, the map between them patch by patch; the sphere's face normals in k clusters
# carried to the cube (results/pairs/<pair>/).
pairs:
  # no alignment term: the sphere's curvature directions are arbitrary (see its shape above)
  sphere_cube: {a: sphere, b: cube, k: 6, w_align: 0}
# Each pair also gets compatible quad meshes (quads_a.obj, quads_b.obj: one set of chord integers,
# quad vertex i of one is quad vertex i of the other), at the count of shape a's quads setting or
# the pair's own `quads`.

# Compatible quad meshes of several shapes (none by default; results/collections/<name>/), e.g.
# collections:
#   genus0: {reference: sphere, shapes: [cube, bunny], quads: 600}
