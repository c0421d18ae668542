$schema: "https://json-schema.org/draft/2020-12/schema"
description: HOIC pipeline configuration (config.yaml). Unknown keys are errors.
type: object
additionalProperties: false
properties:
  seed:
    type: integer
    description: master seed; every stage derives its random streams from it
    default: 0
  synth:
    type: object
    description: demo objects made by the synthetic capture generator
    additionalProperties: false
    default: {}
    properties:
      objects:
        type: object
        description: demo object name -> procedural shape
        default: {}
        additionalProperties:
          type: object
          additionalProperties: false
          required: [shape, extents_mm]
          properties:
            shape: {type: string, enum: [box, bottle, banana], description: procedural generator}
            extents_mm:
              type: array
              items: {type: number, exclusiveMinimum: 0}
              minItems: 3
              maxItems: 3
              description: bounding-box size x y z in millimetres
      captures:
        type: object
        description: capture name -> duration in seconds, made for every demo object
        default: {}
        additionalProperties: {type: number, exclusiveMinimum: 0}
  object_model:
    type: object
    description: object model stage (CoACD collision parts)
    additionalProperties: false
    default: {}
    properties:
      coacd_threshold: {type: number, exclusiveMinimum: 0, default: 0.02, description: "CoACD concavity threshold (0.02 keeps parts inside the mesh after the inward offset)"}
      max_convex_hull: {type: integer, minimum: 1, default: 16, description: cap on the number of convex parts}
      max_ch_vertex: {type: integer, minimum: 8, default: 48, description: cap on vertices per convex part}
      shrink_mm: {type: number, minimum: 0, default: 1.5, description: inward offset of every part (mm)}
