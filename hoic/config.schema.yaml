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
  env:
    type: object
    description: imitation environment (hoic/sim/env.py, Sec. 3.1)
    additionalProperties: false
    default: {}
    properties:
      future_frames: {type: integer, minimum: 1, default: 5, description: "N future reference frames in the state (Eq. 2)"}
      root_rotation: {type: string, enum: [gravity, world_6d], default: gravity, description: "root rotation in the state: gravity direction in the root frame (yaw-invariant) or 6-D world rotation"}
      compensation: {type: boolean, default: true, description: "compensation force/torque on the object in the action (false = ablation)"}
      max_episode_steps: {type: integer, minimum: 1, default: 300, description: time-out length in policy steps}
      max_contacts: {type: integer, minimum: 1, default: 32, description: object contacts kept per env and step}
      num_threads: {type: integer, minimum: 0, default: 0, description: "stepping threads (0 = one per CPU core)"}
      max_qvel: {type: number, exclusiveMinimum: 0, default: 200.0, description: "|qvel| (m/s, rad/s) beyond which the simulation counts as diverged"}
      action:
        type: object
        description: scales of the [-1, 1] action
        additionalProperties: false
        default: {}
        properties:
          root_position: {type: number, minimum: 0, default: 0.1, description: "m, root position residual"}
          root_rotation: {type: number, minimum: 0, default: 0.3, description: "rad, root rotation residual"}
          finger: {type: number, minimum: 0, default: 1.2, description: "x half joint range, finger residual"}
          force: {type: number, minimum: 0, default: 2.5, description: "N, compensation force scale"}
          torque: {type: number, minimum: 0, default: 0.125, description: "N m, compensation torque scale"}
      termination:
        type: object
        description: early-termination deviation thresholds
        additionalProperties: false
        default: {}
        properties:
          object_position: {type: number, exclusiveMinimum: 0, default: 0.1, description: "m, object position error"}
          object_rotation: {type: number, exclusiveMinimum: 0, default: 1.0, description: "rad, object rotation error"}
          hand_joint: {type: number, exclusiveMinimum: 0, default: 0.1, description: "m, mean hand point error"}
  package:
    type: object
    description: reference dataset stage (hoic/dataset.py)
    additionalProperties: false
    default: {}
    properties:
      source: {type: string, enum: [ground_truth, kinematic], default: ground_truth, description: "references from synthetic ground truth or from the kinematic tracker"}
      table_height: {type: [number, "null"], default: 0.0, description: "world z of the table top (m), null = no table"}
      min_clip_frames: {type: integer, minimum: 2, default: 30, description: shortest clip kept between lost frames}
  train:
    type: object
    description: PPO training stage (hoic/train.py, rsl-rl OnPolicyRunner)
    additionalProperties: false
    default: {}
    properties:
      profile: {type: string, default: demo, description: "training profile (a key of profiles)"}
      profiles:
        type: object
        description: "sample budgets: name -> num_envs, num_steps_per_env, samples"
        default:
          demo: {num_envs: 64, num_steps_per_env: 24, samples: 1000000}
          paper: {num_envs: 512, num_steps_per_env: 32, samples: 200000000}
        additionalProperties:
          type: object
          additionalProperties: false
          required: [num_envs, num_steps_per_env, samples]
          properties:
            num_envs: {type: integer, minimum: 1, description: parallel simulations}
            num_steps_per_env: {type: integer, minimum: 1, description: rollout length per iteration}
            samples: {type: integer, minimum: 1, description: total environment steps}
      save_interval: {type: integer, minimum: 1, default: 50, description: iterations between checkpoints}
      torch_threads: {type: integer, minimum: 0, default: 0, description: "torch threads (0 = one per core)"}
      network:
        type: object
        description: actor and critic MLPs (rsl_rl.models.MLPModel)
        additionalProperties: false
        default: {}
        properties:
          actor_hidden_dims: {type: array, items: {type: integer, minimum: 1}, default: [512, 256, 128], description: actor hidden layers}
          critic_hidden_dims: {type: array, items: {type: integer, minimum: 1}, default: [512, 256, 128], description: critic hidden layers}
          activation: {type: string, default: elu, description: activation (rsl-rl name)}
          init_std: {type: number, exclusiveMinimum: 0, default: 0.3, description: initial Gaussian action std of the hand dims}
          init_std_compensation: {type: number, exclusiveMinimum: 0, default: 0.05, description: initial action std of the compensation force/torque dims}
          obs_normalization: {type: boolean, default: true, description: running observation normalisation (kept in checkpoints and export)}
      ppo:
        type: object
        description: rsl_rl.algorithms.PPO arguments
        additionalProperties: false
        default: {}
        properties:
          learning_rate: {type: number, exclusiveMinimum: 0, default: 0.0003, description: Adam learning rate (initial when adaptive)}
          schedule: {type: string, enum: [adaptive, fixed], default: adaptive, description: learning-rate schedule}
          desired_kl: {type: number, exclusiveMinimum: 0, default: 0.01, description: KL target of the adaptive schedule}
          num_learning_epochs: {type: integer, minimum: 1, default: 5, description: epochs per iteration}
          num_mini_batches: {type: integer, minimum: 1, default: 4, description: mini-batches per epoch}
          clip_param: {type: number, exclusiveMinimum: 0, default: 0.2, description: PPO clip range}
          gamma: {type: number, minimum: 0, maximum: 1, default: 0.95, description: discount}
          lam: {type: number, minimum: 0, maximum: 1, default: 0.95, description: GAE lambda}
          value_loss_coef: {type: number, minimum: 0, default: 1.0, description: value loss weight}
          entropy_coef: {type: number, minimum: 0, default: 0.0, description: entropy bonus weight}
          max_grad_norm: {type: number, exclusiveMinimum: 0, default: 1.0, description: gradient clipping}
  metrics:
    type: object
    description: evaluation stage, the paper's metrics (Sec. 4.2); hoic.evaluate.evaluate_trajectory keywords
    additionalProperties: false
    default: {}
    properties:
      phys_threshold: {type: number, exclusiveMinimum: 0, default: 0.01, description: "(||f_res|| + ||tau_res||) / m below this is physically plausible"}
      contact_margin_mm: {type: number, minimum: 0, default: 2.0, description: "collision-model distance (mm) still counted as contact; exceed object_model.shrink_mm"}
      rest_speed: {type: number, minimum: 0, default: 0.02, description: "COM speed (m/s) above which the object moves; motion without contact is implausible"}
      rest_angular_speed: {type: number, minimum: 0, default: 0.2, description: "angular speed (rad/s) above which the object moves"}
      support_contacts: {type: boolean, default: true, description: "object-table contacts join the contact QP (false: hand-object contacts only, as the paper)"}
      table_height: {type: [number, "null"], default: 0.0, description: "world z of the table top (m), null = no table"}
      iou_scale: {type: number, exclusiveMinimum: 0, maximum: 1, default: 1.0, description: "render resolution / capture resolution of the IoU masks"}
      sdf_rays: {type: integer, minimum: 1, default: 3, description: "rays voting on the sign of the penetration SDF (odd)"}
  record:
    type: object
    description: rerun recordings results/<obj>/<cap>.rrd; hoic.record.write_recording keywords
    additionalProperties: false
    default: {}
    properties:
      point_stride: {type: integer, minimum: 1, default: 8, description: "keep every n-th depth pixel in each direction for the point cloud"}
      max_depth: {type: number, exclusiveMinimum: 0, default: 1.5, description: "depth (m) beyond which points are left out"}
      jpeg_quality: {type: integer, minimum: 1, maximum: 100, default: 80, description: "JPEG quality of the stored colour images"}
      frame_stride: {type: integer, minimum: 1, default: 1, description: "log images and point clouds every n-th frame"}
      force_scale: {type: number, exclusiveMinimum: 0, default: 0.1, description: "arrow length per newton (m/N)"}
      torque_scale: {type: number, exclusiveMinimum: 0, default: 2.0, description: "arrow length per newton metre (m/(N m))"}
