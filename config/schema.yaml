$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  layoutopt pipeline configuration. `snakemake --configfile my.yaml` replaces config/default.yaml
  (the two are not merged); a key that is not listed here, a wrong type or a missing mesh file
  fails before any job runs.
type: object
additionalProperties: false
required: [shapes]
properties:
  results:
    type: string
    description: output folder
    default: results
  skip_missing:
    type: boolean
    default: false
    description: skip (with a message) shapes whose mesh or layout file does not exist, instead of failing
  optimize:
    $ref: "#/$defs/optimize"
  shapes:
    type: object
    minProperties: 1
    description: one entry per model; the key names the output folder results/<shape>/
    additionalProperties:
      type: object
      additionalProperties: false
      required: [source]
      properties:
        source:
          type: string
          description: "builtin:<name> (sphere, rounded_cube, torus, genus2, bunny, noisy_<name>) or a mesh file"
        faces:
          type: integer
          minimum: 100
          description: isotropic remeshing target (face count); omitted keeps the source
        noise:
          type: number
          minimum: 0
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
              enum: [quadriflow, cube, torus_grid, file]
            patches: {type: integer, minimum: 1}
            k: {type: integer, minimum: 1}
            perturb: {type: number, minimum: 0}
            seed: {type: integer, minimum: 0}
            path:
              type: string
              description: "method file: a polygon-cage OBJ in the mesh file's coordinates"
        optimize:
          $ref: "#/$defs/optimize"
$defs:
  optimize:
    type: object
    additionalProperties: false
    description: optimizer options; unset keys keep layoutopt's defaults
    properties:
      iterations: {type: integer, minimum: 1}
      w_align: {type: number, minimum: 0}
      sample_spacing: {type: number, exclusiveMinimum: 0}
