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
  contact_model:
    type: object
    description: surface contact model behind the physics reward (hoic/sim/contact_model.py)
    additionalProperties: false
    default: {}
    properties:
      mode: {type: string, enum: [scm, pcm, none], default: scm, description: "scm = surface contact model (5 points per contact), pcm = point contact model, none = w/o CM ablation (residual = compensation wrench)"}
      point_offset: {type: number, exclusiveMinimum: 0, default: 0.0025, description: "distance (m) of the 4 extra extended points from each contact, along +-t1 and +-t2"}
      support_contacts: {type: boolean, default: true, description: "let object-environment (table) contacts explain the object's wrench too"}
      rel_weight: {type: number, minimum: 0, default: 1.0, description: "weight of E_rel (friction along the sliding costs) in the QP"}
  rewards:
    type: object
    description: mimic and physics reward weights, k's and curriculum (hoic/sim/rewards.py)
    additionalProperties: false
    default: {}
    properties:
      weights:
        type: object
        description: "weights of r_hand (pose, joint, orient, vel) and r_object (opos, orot, ovel); each group is normalised to sum 1"
        additionalProperties: false
        default: {}
        properties:
          pose: {type: number, minimum: 0, default: 0.25, description: finger-angle term}
          joint: {type: number, minimum: 0, default: 0.45, description: 3-D hand point term}
          orient: {type: number, minimum: 0, default: 0.2, description: per-bone rotation term}
          vel: {type: number, minimum: 0, default: 0.1, description: hand velocity term}
          opos: {type: number, minimum: 0, default: 0.2, description: object position part of r_opose}
          orot: {type: number, minimum: 0, default: 0.4, description: object rotation part of r_opose}
          ovel: {type: number, minimum: 0, default: 0.1, description: object linear + angular velocity term}
      k:
        type: object
        description: "constant sharpness k of r = exp(-k error) for the terms without curriculum"
        additionalProperties: false
        default: {}
        properties:
          orient: {type: number, minimum: 0, default: 1.0, description: "per rad of summed bone angle error"}
          vel: {type: number, minimum: 0, default: 0.05, description: "per unit of hand velocity error"}
          opos: {type: number, minimum: 0, default: 10.0, description: "per m of object position error"}
          orot: {type: number, minimum: 0, default: 1.0, description: "per rad of object rotation error"}
          ovel: {type: number, minimum: 0, default: 0.05, description: "per unit of object velocity error"}
      curriculum:
        type: object
        description: "k's that change linearly from start (iteration 0) to end (from iteration `iterations` on)"
        additionalProperties: false
        default: {}
        properties:
          iterations: {type: integer, minimum: 0, default: 3000, description: PPO iterations of the schedule}
          pose:
            type: object
            description: "finger-angle k (per rad), loosened"
            additionalProperties: false
            default: {start: 6.0, end: 1.3}
            required: [start, end]
            properties:
              start: {type: number, minimum: 0, description: k at iteration 0}
              end: {type: number, minimum: 0, description: k from the last curriculum iteration on}
          joint:
            type: object
            description: "3-D hand point k (per m), loosened"
            additionalProperties: false
            default: {start: 12.0, end: 2.7}
            required: [start, end]
            properties:
              start: {type: number, minimum: 0, description: k at iteration 0}
              end: {type: number, minimum: 0, description: k from the last curriculum iteration on}
          phys:
            type: object
            description: "physics reward k (per N of residual), sharpened"
            additionalProperties: false
            default: {start: 0.1, end: 1.1}
            required: [start, end]
            properties:
              start: {type: number, minimum: 0, description: k at iteration 0}
              end: {type: number, minimum: 0, description: k from the last curriculum iteration on}
      torque_weight: {type: number, minimum: 0, default: 10.0, description: "w_torque of r_phys (N per N m of residual torque)"}
