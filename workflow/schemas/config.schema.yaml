$schema: "https://json-schema.org/draft/2020-12/schema"
description: config/config.yaml of the SMPLX-Lite pipeline (every key is documented in config/README.md)
type: object
additionalProperties: false
properties:
  captures:
    type: string
    default: config/captures.tsv
    description: sheet of captures, one row per (subject, action)
  frames_per_job:
    type: integer
    minimum: 1
    default: 1
    description: frames per job of per-frame stages (1 for small captures, tens at paper scale)
  seed:
    type: integer
    minimum: 0
    default: 0
    description: base seed of every random choice
  device:
    enum: [auto, cpu, cuda]
    default: auto
    description: torch device of fitting, rendering and training (auto takes CUDA when present)
  capture_check:
    type: object
    default: {}
    additionalProperties: false
    properties:
      decode:
        type: boolean
        default: false
        description: decode every image when checking a capture (slow; default reads headers and file ends)
  body_model:
    type: object
    default: {}
    additionalProperties: false
    properties:
      name:
        enum: [anny, smplx]
        default: anny
        description: the body model the stages use
      anny:
        type: object
        default: {}
        additionalProperties: false
        properties:
          phenotype_range:
            type: object
            default: {}
            additionalProperties: false
            description: "{phenotype: [low, high]} of the bodies the shape space is built for (others keep the defaults of config/README.md)"
            patternProperties:
              "^(gender|age|muscle|weight|height|proportions)$":
                type: array
                items: {type: number, minimum: 0, maximum: 1}
                minItems: 2
                maxItems: 2
          shape_phenotypes:
            type: integer
            minimum: 20
            default: 200
            description: random phenotypes the shape space is fitted on (as many again are held out to measure its error)
          residual_shape_components:
            type: integer
            minimum: 0
            default: 10
            description: principal components of what the 6 linear phenotype components miss, added after them
          regressor_phenotypes:
            type: integer
            minimum: 10
            default: 100
            description: random phenotypes over anny's whole range the joint regressor is fitted on
          held_out_phenotypes:
            type: integer
            minimum: 1
            default: 20
            description: random phenotypes, drawn apart from the fit, on which the joint regressor error is reported
          regressor_support:
            type: integer
            minimum: 50
            default: 1200
            description: vertices nearest to a bone head that may carry its regressor weights
          regressor_locality:
            type: number
            exclusiveMinimum: 0
            default: 0.05
            description: metres beyond the nearest vertex over which a vertex's regressor weight cost doubles
          regressor_ridge:
            type: number
            exclusiveMinimum: 0
            default: 1.0e-9
            description: ridge weight of the regressor fit, relative to the mean squared vertex coordinate
          max_expressions:
            type: integer
            minimum: 0
            default: 52
            description: most of anny's facial actions kept as expression components
          visibility_directions:
            type: integer
            minimum: 16
            default: 256
            description: ray directions of the visibility that labels nostrils, toe seams and hidden vertices
      smplx:
        type: object
        default: {}
        additionalProperties: false
        properties:
          path:
            type: [string, "null"]
            default: null
            description: the user's SMPLX_NEUTRAL.npz (or other gender); needed when name is smplx
          regions:
            type: [string, "null"]
            default: null
            description: "JSON {region: [vertex ids]} of eyeballs, mouth cavity, ...; null labels the vertices hidden from every direction"
          num_expression:
            type: [integer, "null"]
            minimum: 0
            default: null
            description: "expression components at the end of shapedirs (null: 100 for v1.1 files, 10 for v1.0)"
          hidden_directions:
            type: integer
            minimum: 6
            default: 128
            description: ray directions used to find vertices hidden from every direction
