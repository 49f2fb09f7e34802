$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  layoutopt pipeline configuration. `snakemake --configfile my.yaml` replaces config/default.yaml
  (the two are not merged); a key that is not listed here, a wrong type or a missing input file
  fails before any job runs, with one line naming the key.
type: object
additionalProperties: false
# Numeric bounds are those of the command line (layoutopt.cli.options.BOUNDS; a test checks
# that the two agree).
$defs:
  # the keys a shape and a folder of shapes share (merged into both below)
  shape_options: &shape_options
    faces:
      type: integer
      minimum: 100
      maximum: 10000000
      description: isotropic remeshing target (face count); omitted keeps the source
    noise:
      type: number
      minimum: 0
      maximum: 1
      description: vertex noise along normals, times the mean edge length (file sources)
    seed:
      type: integer
      minimum: 0
    layout:
      type: object
      additionalProperties: false
      required: [method]
      properties:
        method:
          enum: [auto, quadriflow, cube, torus_grid, file, from_quads]
          description: >
            auto: a feature-following quad layout; quadriflow: a coarse QuadriFlow mesh;
            cube / torus_grid: procedural; file: your polygon cage (path); from_quads: the
            base complex of your quad mesh (path)
        patches: {type: integer, minimum: 1, maximum: 100000}
        max_deviation: {type: number, exclusiveMinimum: 0, maximum: 1}
        k: {type: integer, minimum: 1, maximum: 100}
        perturb: {type: number, minimum: 0, maximum: 1}
        seed: {type: integer, minimum: 0}
        path:
          type: string
          description: "file: a polygon-cage OBJ in the mesh file's coordinates; from_quads: a closed quad mesh OBJ"
    optimize:
      $ref: "#/$defs/optimize"
    quads:
      $ref: "#/$defs/quads"
    features:
      $ref: "#/$defs/features"
  shape:
    type: object
    additionalProperties: false
    required: [source]
    properties:
      <<: *shape_options
      source:
        type: string
        description: "builtin:<name> (sphere, rounded_cube, torus, genus2, bunny, noisy_<name>) or a mesh file"
  optimize:
    type: object
    additionalProperties: false
    description: optimizer options; unset keys keep layoutopt's defaults
    properties:
      iterations: {type: integer, minimum: 1, maximum: 100000}
      w_align: {type: number, minimum: 0, maximum: 1000}
      w_corner: {type: number, minimum: 0, maximum: 1000}
      sample_spacing: {type: number, minimum: 0.001, maximum: 1}
      coarse_faces: {type: integer, minimum: 100, maximum: 10000000, description: optimize on a remesh this coarse first}
      refine_iterations: {type: integer, minimum: 1, maximum: 100000}
  features:
    description: >
      sharp features, on by default (creases above 35 degrees, folds left out): false turns them
      off, {angle: DEG} sets the dihedral angle; a shape's own entry replaces the top-level one.
      Every command of the shape gets the same: layout method auto follows the creases, optimize
      keeps the layout on them, quads and evaluate measure their coverage, and the QuadriFlow
      peer runs preserve-sharp when the surface has creases
    oneOf:
      - type: boolean
      - $ref: "#/$defs/feature_options"
  feature_options:
    type: object
    additionalProperties: false
    properties:
      angle: {type: number, minimum: 0, maximum: 180, description: "dihedral angle in degrees above which a mesh edge is a crease (layoutopt --feature-angle)"}
  quads:
    type: object
    additionalProperties: false
    description: quad extraction; one of quads (a target count) or edge_length
    properties:
      quads: {type: integer, minimum: 6, default: 3000}
      edge_length: {type: number, exclusiveMinimum: 0}
      quadriflow: {type: boolean, default: true, description: extract the QuadriFlow peer at the same quad count}
      quantized: {type: boolean, default: true, description: "also extract ours after the quantized stage (`layoutopt quads --quantize`, same chord integers as ours; needs a layout without T-junctions)"}
properties:
  results:
    type: string
    minLength: 1
    description: output folder (not the file-system root)
    default: results
  skip_missing:
    type: boolean
    default: false
    description: skip (with a message) shapes and pairs whose input files do not exist, instead of failing
  optimize:
    $ref: "#/$defs/optimize"
  quads:
    $ref: "#/$defs/quads"
  features:
    $ref: "#/$defs/features"
  shapes:
    type: object
    minProperties: 1
    description: one entry per model; the key names its output folder results/<shape>/
    propertyNames:
      pattern: "^[A-Za-z0-9_-]+$"
    additionalProperties:
      $ref: "#/$defs/shape"
  shapes_from:
    description: >
      a folder of meshes: every file the glob matches becomes a shape named after the file
      (characters other than letters, digits, _ and - become _), with the other keys of this
      entry; a file that is not a usable mesh is left out and listed in the report
    type: object
    additionalProperties: false
    required: [glob]
    properties:
      <<: *shape_options
      glob: {type: string, minLength: 1, description: "e.g. scans/*.obj (relative to the working folder)"}
  pairs:
    type: object
    description: >
      co-segmentation pairs: one layout on two surfaces (the layout of shape `a` carried to
      shape `b`), the map between them and normal-cluster labels transferred from a to b
    propertyNames:
      pattern: "^[A-Za-z0-9_-]+$"
    additionalProperties:
      type: object
      additionalProperties: false
      required: [a, b]
      properties:
        a: {type: string, description: a shape of `shapes`}
        b: {type: string, description: a shape of `shapes`}
        k: {type: integer, minimum: 1, maximum: 64, default: 8, description: number of normal clusters}
        iterations: {type: integer, minimum: 1, maximum: 100000}
        w_align: {type: number, minimum: 0, maximum: 1000, description: alignment weight of both optimizations}
        hold: {type: number, minimum: 0, maximum: 1000000, description: "weight of the hold of b's corners near the warped images of a's (correspond --hold; default 10)"}
        quads: {type: integer, minimum: 6, description: "compatible quad meshes on a and b at about this count (default: shape a's quads setting)"}
  collections:
    type: object
    description: >
      compatible quad meshes of several shapes: the layout of `reference` carried to each of
      `shapes` (as a pair does), quads with one set of chord integers on all, so that quad vertex
      i is the same point on every shape (results/collections/<name>/)
    propertyNames:
      pattern: "^[A-Za-z0-9_-]+$"
    additionalProperties:
      type: object
      additionalProperties: false
      required: [reference, shapes]
      properties:
        reference: {type: string, description: a shape of `shapes`, the one whose layout is used}
        shapes:
          type: array
          minItems: 1
          uniqueItems: true
          items: {type: string}
          description: the other shapes of `shapes`
        quads: {type: integer, minimum: 6, description: "about this many quads (default: the reference's quads setting)"}
        iterations: {type: integer, minimum: 1, maximum: 100000}
        w_align: {type: number, minimum: 0, maximum: 1000, description: alignment weight of every optimization}
        hold: {type: number, minimum: 0, maximum: 1000000, description: "weight of the hold of each shape's corners near the warped images of the reference's (collection --hold; default 10)"}
