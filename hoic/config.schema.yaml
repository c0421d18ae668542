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
        description: "object name -> its true mesh: a procedural shape {shape, extents_mm} or a mesh file {mesh, mesh_units} (one of the two; rule demo_mesh writes raw/<name>/mesh.obj)"
        default: {}
        additionalProperties:
          oneOf:
            - type: object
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
            - type: object
              additionalProperties: false
              required: [mesh, mesh_units]
              properties:
                mesh:
                  type: string
                  # relative, inside the object folder (no .. step), not the output mesh.obj itself
                  pattern: "^(?!/)(?!mesh\\.obj$)(?!(.*/)?\\.\\.(/|$)).+\\.(obj|stl|ply|OBJ|STL|PLY)$"
                  description: "mesh file (.obj, .stl, .ply) inside raw/<name>/, e.g. a scan; repaired into a closed mesh (hoic/synth/mesh_input.py), which is the true mesh"
                mesh_units: {type: string, enum: [mm, cm, m], description: "length unit of the mesh file's coordinates"}
      captures:
        type: object
        description: capture name -> duration in seconds, made for every demo object
        default: {}
        additionalProperties: {type: number, exclusiveMinimum: 0}
      camera:
        type: object
        description: "the synthetic captures' fixed RGBD camera"
        additionalProperties: false
        default: {}
        properties:
          width: {type: integer, minimum: 16, default: 640, description: "image width (px)"}
          height: {type: integer, minimum: 16, default: 480, description: "image height (px)"}
          fx: {type: number, exclusiveMinimum: 0, default: 613.3, description: "focal length x (px)"}
          fy: {type: number, exclusiveMinimum: 0, default: 613.3, description: "focal length y (px)"}
          cx: {type: number, default: 314.2, description: "principal point x (px)"}
          cy: {type: number, default: 234.4, description: "principal point y (px)"}
          depth_scale: {type: number, exclusiveMinimum: 0, default: 1000.0, description: "depth png units per metre"}
          eye: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [0.0, 0.56, 0.40], description: "camera position (m, world, table top z = 0)"}
          target: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [0.0, -0.02, 0.12], description: "point on the optical axis (m, world)"}
      fps: {type: number, exclusiveMinimum: 0, default: 30, description: "video frame rate"}
      substeps: {type: integer, minimum: 1, default: 15, description: "physics steps per video frame (450 Hz at 30 FPS)"}
      color_format: {type: string, enum: [jpg, png], default: jpg, description: "colour frame file format"}
      jpeg_quality: {type: integer, minimum: 1, maximum: 100, default: 92, description: "JPEG quality of colour frames"}
      max_attempts: {type: integer, minimum: 1, default: 30, description: "rejected takes are regenerated with the next sub-seed up to this many times"}
      max_penetration_mm: {type: number, exclusiveMinimum: 0, default: 2.0, description: "hand-object or hand-table contact deeper than this rejects a take (mm)"}
      view_margin_px: {type: number, minimum: 0, default: 4, description: "hand and object must stay this far inside the image (px)"}
      coacd_threshold: {type: number, exclusiveMinimum: 0, default: 0.02, description: "CoACD concavity threshold of the simulated object (no inward offset)"}
      gains:
        type: object
        description: "PD gains of the synthetic human's position actuators"
        additionalProperties: false
        default: {}
        properties:
          root_kp: {type: number, exclusiveMinimum: 0, default: 2000.0, description: "root slide stiffness (N/m)"}
          root_kv: {type: number, exclusiveMinimum: 0, default: 60.0, description: "root slide damping (N s/m)"}
          root_force: {type: number, exclusiveMinimum: 0, default: 200.0, description: "root slide force limit (N)"}
          rot_kp: {type: number, exclusiveMinimum: 0, default: 30.0, description: "root rotation stiffness (N m/rad)"}
          rot_kv: {type: number, exclusiveMinimum: 0, default: 0.6, description: "root rotation damping (N m s/rad)"}
          rot_force: {type: number, exclusiveMinimum: 0, default: 20.0, description: "root rotation torque limit (N m)"}
          finger_kp: {type: number, exclusiveMinimum: 0, default: 1.0, description: "finger joint stiffness (N m/rad)"}
          finger_kv: {type: number, exclusiveMinimum: 0, default: 0.05, description: "finger joint damping (N m s/rad)"}
          finger_force: {type: number, exclusiveMinimum: 0, default: 1.0, description: "finger torque limit (N m)"}
      contact:
        type: object
        description: "contact softness of the synthetic scene"
        additionalProperties: false
        default: {}
        properties:
          solref: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.005, 1.0], description: "MuJoCo solref (time constant s, damping ratio) of every geom"}
          solimp: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [0.95, 0.99, 0.001], description: "MuJoCo solimp (dmin, dmax, width m) of every geom"}
          condim: {type: integer, enum: [3, 4, 6], default: 4, description: "contact dimensionality of the object's geoms (4 = with torsional friction)"}
          torsion: {type: number, minimum: 0, default: 0.0025, description: "torsional friction of the object's geoms (m)"}
      skin:
        type: object
        description: "render-only hand skin (hoic/synth/skin.py)"
        additionalProperties: false
        default: {}
        properties:
          radius_mm: {type: number, minimum: 0, default: 0.8, description: "skin capsules thicker than the physical ones (mm)"}
          tip_mm: {type: number, minimum: 0, default: 1.5, description: "distal skin longer (finger pulp, mm)"}
          knuckle_mm: {type: number, minimum: 0, default: 2.0, description: "proximal skin reaching into the palm (mm)"}
          forearm_mm: {type: number, minimum: 0, default: 70.0, description: "length of the rendered dark sleeve behind the wrist (mm, 0 = none)"}
          wrist_deg: {type: number, minimum: 0, default: 25.0, description: "forearm bent towards the back of the hand (deg)"}
      motion:
        type: object
        description: "manipulation programs (hoic/synth/programs.py)"
        additionalProperties: false
        default: {}
        properties:
          reach_speed: {type: number, exclusiveMinimum: 0, default: 0.45, description: "peak speed of reaching and transport moves (m/s)"}
          fine_speed: {type: number, exclusiveMinimum: 0, default: 0.15, description: "peak speed of the final approach and of placing (m/s)"}
          lift_speed: {type: number, exclusiveMinimum: 0, default: 0.3, description: "peak lift speed (m/s)"}
          turn_rate: {type: number, exclusiveMinimum: 0, default: 3.0, description: "peak hand rotation rate (rad/s)"}
          finger_rate: {type: number, exclusiveMinimum: 0, default: 3.0, description: "peak finger joint rate (rad/s)"}
          close_speed: {type: number, exclusiveMinimum: 0, default: 0.03, description: "pad speed into the object while closing until contact (m/s)"}
          close_timeout: {type: number, exclusiveMinimum: 0, default: 1.0, description: "closing gives up after this (s)"}
          grip_safety: {type: number, exclusiveMinimum: 0, default: 2.5, description: "grip force = safety x m (g + accel_max) / (2 mu)"}
          accel_max: {type: number, exclusiveMinimum: 0, default: 6.0, description: "expected peak object acceleration (m/s^2)"}
          approach_mm: {type: number, exclusiveMinimum: 0, default: 50.0, description: "pre-grasp stand-off along the approach direction (mm)"}
          min_squeeze_rad: {type: number, minimum: 0, default: 0.12, description: "a grasping finger's target lies at least this far past its contact angle (rad)"}
          arc_height: {type: number, minimum: 0, default: 0.05, description: "reaches to a grasp curve up by this much mid-way (m)"}
          palm_press_mm: {type: number, minimum: 0, default: 6.0, description: "power grasps: the palm moves this far towards the object while the fingers squeeze (mm)"}
          grasp_candidates: {type: integer, minimum: 1, default: 4, description: "grasps sampled and rehearsed in a copy of the world before a take is rejected"}
          min_visible: {type: number, minimum: 0, maximum: 1, default: 0.0, description: "> 0: a rehearsed grasp that leaves less of the held object's silhouette in the camera's view than this share is re-planned (a capture whose object the hand hides measures the occlusion, not the tracker)"}
          grasp_view: {enum: [reach, across], default: reach, description: "the planner's pad pairs: closing lines along the reach (towards the camera: the fingers on the face it sees) or across the camera's view (the object more in view)"}
          grasps: {enum: [templates, planner], default: templates, description: "the demo shapes' grasp candidates: their hand-written templates (hoic/synth/grasps.py) or the antipodal pad-pair planner of mesh-file objects (hoic/synth/mesh_grasps.py); a mesh-file object always takes the planner"}
          max_ik_error: {type: number, exclusiveMinimum: 0, default: 0.04, description: "a power grasp the IK leaves farther off is re-planned; precision grasps: half (m)"}
          forward_yaw: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [-0.5, 0.8], description: "range of the reach heading (rad, 0 = along +y from the person)"}
          workspace_lo: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [-0.14, -0.10, 0.06], description: "the held object's centre stays above this corner (m)"}
          workspace_hi: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [0.14, 0.08, 0.18], description: "and below this corner (m)"}
      sensor:
        type: object
        description: "RGBD sensor model"
        additionalProperties: false
        default: {}
        properties:
          depth:
            type: object
            description: "depth sensor model (hoic/synth/sensor.py depth_image)"
            additionalProperties: false
            default: {}
            properties:
              sigma_a: {type: number, minimum: 0, default: 0.0012, description: "axial noise a of sigma_z = a + b (z - z0)^2 (m)"}
              sigma_b: {type: number, minimum: 0, default: 0.0019, description: "axial noise b (m/m^2)"}
              sigma_z0: {type: number, minimum: 0, default: 0.4, description: "axial noise z0 (m)"}
              lateral_px: {type: number, minimum: 0, default: 0.8, description: "lateral jitter sigma (px)"}
              edge_jump: {type: number, minimum: 0, default: 0.02, description: "depth discontinuity that counts as an edge (m)"}
              edge_dropout: {type: number, minimum: 0, default: 0.5, description: "probability an edge pixel loses depth"}
              mean_holes: {type: number, minimum: 0, default: 3.0, description: "random holes per frame (Poisson mean)"}
              pixel_dropout: {type: number, minimum: 0, default: 0.002, description: "probability of an isolated missing pixel"}
              dark_dropout: {type: number, minimum: 0, default: 0.7, description: "probability a dark (sleeve) pixel loses depth"}
              min_range: {type: number, minimum: 0, default: 0.2, description: "nearest measurable depth (m)"}
              max_range: {type: number, minimum: 0, default: 1.5, description: "farthest measurable depth (m)"}
              hole_radius_px: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [2.0, 7.0], description: "radius range of the random holes (px)"}
          color:
            type: object
            description: "colour sensor model (hoic/synth/sensor.py color_image)"
            additionalProperties: false
            default: {}
            properties:
              exposure_jitter: {type: number, minimum: 0, default: 0.04, description: "per-frame gain jitter (fraction)"}
              blur_sigma: {type: number, minimum: 0, default: 0.6, description: "optical blur (px)"}
              shot_noise: {type: number, minimum: 0, default: 0.6, description: "shot noise variance per 8-bit unit of signal"}
              read_noise: {type: number, minimum: 0, default: 1.5, description: "read noise sigma (8-bit units)"}
  object_model:
    type: object
    description: object model stage (CoACD collision parts)
    additionalProperties: false
    default: {}
    properties:
      coacd_threshold: {type: number, exclusiveMinimum: 0, default: 0.02, description: "CoACD concavity threshold (0.02 keeps parts inside the mesh after the inward offset)"}
      max_convex_hull: {type: integer, minimum: 1, default: 16, description: cap on the number of convex parts}
      max_ch_vertex: {type: integer, minimum: 8, default: 48, description: cap on vertices per convex part}
      shrink_mm: {type: number, minimum: 0, default: 0.5, description: "inward offset of every part (mm): a hand touching the collision model penetrates the visual mesh by this"}
      voxel_m: {type: number, exclusiveMinimum: 0, default: 0.002, description: "canonical TSDF voxel edge (m)"}
      sdf_trunc_m: {type: number, exclusiveMinimum: 0, default: 0.005, description: "canonical TSDF truncation (m)"}
      max_faces: {type: integer, minimum: 100, default: 4000, description: "decimation budget of the visual mesh (faces)"}
      smooth_iterations: {type: integer, minimum: 0, default: 20, description: "Taubin smoothing iterations of the fused surface"}
      coacd_max_faces: {type: integer, minimum: 100, default: 1000, description: "CoACD runs on a copy of the mesh decimated to this many faces"}
      coacd_threshold_reconstructed: {type: number, exclusiveMinimum: 0, default: 0.05, description: "CoACD concavity threshold for reconstructed meshes (coacd_threshold is for true meshes; lower values split on sensor noise for minutes)"}
      coacd_time_limit_s: {type: number, minimum: 0, default: 30, description: "a CoACD run on a reconstructed mesh taking longer is stopped and retried at twice the threshold (0 = no limit)"}
      convex_volume_ratio: {type: number, minimum: 0, maximum: 1, default: 0.95, description: "a reconstructed closed mesh that fills at least this fraction of its convex hull is modelled by the hull alone (0 = always CoACD)"}
      protrusion_quantile: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95, description: "a part is offset inwards until this quantile of its surface points lies inside the mesh (1 = all)"}
      registration_voxel_m: {type: number, exclusiveMinimum: 0, default: 0.004, description: "voxel of the capture-to-reference registration (m)"}
      min_registration_fitness: {type: number, minimum: 0, maximum: 1, default: 0.85, description: "captures registering worse to the reference are left out of the fusion"}
      reference_candidates: {type: integer, minimum: 1, default: 4, description: "the largest capture surfaces tried as the reference; the one most captures register to wins"}
      keyframe_max_err_m: {type: number, exclusiveMinimum: 0, default: 0.004, description: "key frames whose object points lie farther (median, m) from the first fused surface are left out of the carved fusion"}
      keyframe_max_seen_through: {type: number, minimum: 0, maximum: 1, default: 1.0, description: "key frames that see through more than this share of the carved model's measured surface (its points in their view: a wrong spin puts a mug's handle where the frame saw the table) and more than 3 times the key frames' median share are left out, and the key frames are carved again without them (1 = off)"}
      keyframe_min_measured: {type: integer, minimum: 1, default: 5, description: "the carved model's surface counts as measured (evidence against a key frame that sees through it) where its voxel was measured in at least this many key frames; elsewhere it was closed unseen, and a frame that sees through it is right"}
      support_gap_m: {type: number, minimum: 0, default: 0.0, description: "a key frame whose lowest fused surface point lies within this distance (m) of the table plane rests on it; the carved fusion closes the never-seen underside down to each such plane (the observed surface's convex hull extruded onto it) instead of at the hull (0 = off)"}
      carve_edge_px: {type: integer, minimum: 0, default: 0, description: "non-object pixels within this many pixels (processing resolution) of the object's mask are no evidence of free space in the carved fusion (an edge voxel projects beside the mask about half the time: 0 carves the edges away), and an object pixel is evidence of free space in front of its surface only where no pixel this close is nearer (depth edges inside the mask)"}
  tracking:
    type: object
    description: kinematic estimator (rule track, hoic/tracking/track.py)
    additionalProperties: false
    default: {}
    properties:
      process_width: {type: integer, minimum: 16, default: 320, description: "processing width in pixels (640x480 input -> 320x240)"}
      init_frames: {type: integer, minimum: 1, default: 45, description: "frames in which the capture-protocol start pose is tried"}
      fusion_every: {type: integer, minimum: 1, default: 3, description: "every n-th well-tracked frame is kept for the canonical fusion"}
      log_every: {type: integer, minimum: 1, default: 150, description: "frames between progress lines"}
      max_frames: {type: integer, minimum: 0, default: 0, description: "> 0: track only the first n frames"}
      carry:
        type: object
        description: "hand-object coupling through occlusion (hoic/tracking/track.py FrameTracker._carry, object_tracker.hidden_pose)"
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: true, description: "a frame without an object fit, the object hidden by the tracked hand, takes the pose inferred from the hand (flagged object_hidden; never fused)"}
          reach_mm: {type: number, minimum: 0, default: 120.0, description: "a hidden object is carried only if the palm was within this of it when it was lost from view"}
          min_motion_mm: {type: number, minimum: 0, default: 10.0, description: "... and once that hand has moved this far since (a grasp closes before it lifts; an object left behind would be in view)"}
      segmentation:
        type: object
        description: colour + depth segmentation (hoic/tracking/segmentation.py)
        additionalProperties: false
        default: {}
        properties:
          color_tol: {type: number, exclusiveMinimum: 0, default: 0.06, description: "max normalised-rg distance of a pixel to its colour hint"}
          table_margin_m: {type: number, minimum: 0, default: 0.008, description: "pixels lower than this above the table are table (m)"}
          object_floor_m: {type: number, minimum: 0, default: 0.008, description: "object-coloured pixels between this height (m) and table_margin_m that touch the object mask are the object's base (>= table_margin_m: off)"}
          min_blob_px: {type: integer, minimum: 1, default: 20, description: "connected components smaller than this are dropped"}
          open_px: {type: integer, minimum: 0, default: 0, description: "side (px) of the morphological opening of each class's mask before the blob filter; <= 1 = none (3 removed a mug's handle)"}
          adapt_rate: {type: number, minimum: 0, default: 0.05, description: "per-frame update of the colour models (0 = fixed hints)"}
      hand:
        type: object
        description: capsule-hand LM fit (hoic/tracking/hand_tracker.py)
        additionalProperties: false
        default: {}
        properties:
          num_points: {type: integer, minimum: 16, default: 256, description: "observed hand points per frame (random subset)"}
          iterations: {type: integer, minimum: 1, default: 4, description: "LM iterations per frame, warm-started from the previous frame"}
          init_iterations: {type: integer, minimum: 1, default: 40, description: "LM iterations of each (re-)initialisation hypothesis"}
          huber_m: {type: number, exclusiveMinimum: 0, default: 0.005, description: "Huber threshold of the data and free-space residuals (m)"}
          outlier_m: {type: number, exclusiveMinimum: 0, default: 0.03, description: "observed points farther from the model are ignored (m)"}
          w_data: {type: number, minimum: 0, default: 1.0, description: "weight of the data term (observed points to model surface)"}
          w_free: {type: number, minimum: 0, default: 0.5, description: "weight of the free-space term"}
          free_margin_m: {type: number, minimum: 0, default: 0.01, description: "depth tolerance of the free-space term (m)"}
          w_penetration: {type: number, minimum: 0, default: 2.0, description: "weight of hand-object non-penetration"}
          w_limit: {type: number, minimum: 0, default: 1.0, description: "weight of joint-limit violations"}
          w_temporal_trans: {type: number, minimum: 0, default: 0.04, description: "temporal prior on the root translation (per m^2)"}
          w_temporal_rot: {type: number, minimum: 0, default: 0.0001, description: "temporal prior on the root rotation (per rad^2)"}
          w_temporal_finger: {type: number, minimum: 0, default: 3.0e-06, description: "temporal prior on finger angles (per rad^2)"}
          w_prior: {type: number, minimum: 0, default: 1.0e-08, description: "weak open-hand prior on finger angles (per rad^2)"}
          retry_residual_m: {type: number, exclusiveMinimum: 0, default: 0.0025, description: "median point-to-model distance above which a frame's fit is retried (more iterations, rigid-first restart) (m)"}
          lost_residual_m: {type: number, exclusiveMinimum: 0, default: 0.004, description: "median point-to-model distance above which the fit is lost (m)"}
          lost_inlier_frac: {type: number, minimum: 0, default: 0.7, description: "share of observed points within outlier_m below which the fit is lost"}
          lost_min_points: {type: integer, minimum: 1, default: 60, description: "fewer observed hand points than this: lost"}
      object:
        type: object
        description: object ICP + TSDF (hoic/tracking/object_tracker.py)
        additionalProperties: false
        default: {}
        properties:
          voxel_m: {type: number, exclusiveMinimum: 0, default: 0.002, description: "TSDF voxel edge (m)"}
          sdf_trunc_m: {type: number, exclusiveMinimum: 0, default: 0.005, description: "TSDF truncation distance (m)"}
          num_points: {type: integer, minimum: 16, default: 500, description: "observed object points per frame for ICP"}
          icp_max_dist_m: {type: number, exclusiveMinimum: 0, default: 0.01, description: "ICP correspondence distance (m)"}
          icp_iterations: {type: integer, minimum: 1, default: 10, description: "ICP iterations per frame"}
          tukey_m: {type: number, exclusiveMinimum: 0, default: 0.005, description: "Tukey robust-kernel width of ICP (m)"}
          model_refresh: {type: integer, minimum: 1, default: 3, description: "frames between refreshes of the ICP model from the TSDF"}
          model_voxel_m: {type: number, exclusiveMinimum: 0, default: 0.004, description: "voxel of the ICP model points (m)"}
          min_points: {type: integer, minimum: 1, default: 40, description: "fewer object points than this: object lost in the frame"}
          min_fitness: {type: number, minimum: 0, default: 0.3, description: "ICP fitness below which the frame is lost (not fused)"}
          max_rmse_m: {type: number, exclusiveMinimum: 0, default: 0.005, description: "ICP inlier RMSE above which the frame is lost (m)"}
          max_below_table_m: {type: [number, "null"], minimum: 0, default: null, description: "an ICP fit that puts the object's model deeper than this below the table top (world z = 0) is rejected as a wrong minimum; null = off"}
          reacquire_after: {type: integer, minimum: 0, default: 0, description: "after this many consecutive frames without a fit, ICP also starts from the observed points' centroid (an object set down elsewhere while hidden); 0 = off"}
          degenerate_ratio: {type: number, minimum: 0, maximum: 1, default: 0.0, description: "pose directions whose ICP Gauss-Newton eigenvalue is below this share of the largest (a cylinder sliding along its axis) keep the last pose, moved with a palm within carry.reach_mm (degeneracy-aware ICP); 0 = off"}
          still_tol_m: {type: number, minimum: 0, default: 0.0, description: "a fit whose truncated rms distance to the observed points is not this much (m) better than the last pose's, or than the last pose moved with a near palm, keeps that pose (ObjectTracker.explained_pose); 0 = off"}
          grip_ratio: {type: number, minimum: 0, maximum: 1, default: 0.0, description: "rotations whose ICP rotational information (Schur complement over the translation) is below this share of the largest Gauss-Newton eigenvalue follow the palm since the last fit that constrained every rotation (ObjectTracker.follow_grip); a hidden object that was so held moves with that grip; 0 = off"}
          grip_tol_m: {type: number, exclusiveMinimum: 0, default: 0.03, description: "the grip is not followed when the pose turned onto it puts the model's centre farther than this (m) from the grip's (the palm passes by)"}
          grip_axes: {type: integer, minimum: 1, maximum: 3, default: 3, description: "at most this many of the weakest rotation axes follow the grip"}
          grip_fuse_deg: {type: number, minimum: 0, maximum: 180, default: 180.0, description: "a fit that followed the grip but is turned more than this (degrees) off it is neither fused into the tracker's model nor a fusion key frame; 180 = no test"}
          max_free_space: {type: number, minimum: 0, maximum: 1, default: 1.0, description: "an ICP fit that puts more than this share of the model's points where the camera sees through them (free space) is rejected; 1 = off"}
          fuse_free_space: {type: number, minimum: 0, maximum: 1, default: 1.0, description: "a fit with more than this share of the model in free space is tracked but not fused into the model; 1 = off"}
          free_space_margin_m: {type: number, exclusiveMinimum: 0, default: 0.01, description: "a model point counts as in free space when the observed surface at its pixel is farther than this behind it"}
          fuse_fitness: {type: number, minimum: 0, maximum: 1, default: 0.8, description: "ICP fitness below which a tracked frame is not fused into the model"}
  kinematic:
    type: object
    description: kinematic output (rule kinematic, hoic/tracking/refit.py) - the tracked object poses in the canonical frame, refit to the finished object model
    additionalProperties: false
    default: {}
    properties:
      enabled: {type: boolean, default: true, description: "refit the poses (false: the tracker's, as hoic live gives them)"}
      model_points: {type: integer, minimum: 100, default: 4000, description: "points sampled evenly on the object model's surface"}
      symmetry_tol_mm: {type: number, exclusiveMinimum: 0, default: 1.5, description: "turns of the object model about its centre of mass that map it onto itself to this mean distance are its symmetries (hoic.eval.tracking.symmetry_group); a refit pose is taken in its equivalent closest to the pose its fit started from"}
      num_points: {type: integer, minimum: 10, default: 500, description: "observed object points per frame (random subset)"}
      icp_max_dist_m: {type: number, exclusiveMinimum: 0, default: 0.01, description: "ICP correspondence distance (m)"}
      icp_iterations: {type: integer, minimum: 1, default: 10, description: "ICP iterations per start"}
      tukey_m: {type: number, exclusiveMinimum: 0, default: 0.005, description: "Tukey kernel width (m)"}
      free_space_margin_m: {type: number, minimum: 0, default: 0.01, description: "a model point this far (m) in front of the observed surface at its pixel is where the camera sees through"}
      min_points: {type: integer, minimum: 6, default: 40, description: "frames with fewer object pixels keep the tracker's motion with the last correction"}
      min_fitness: {type: number, minimum: 0, maximum: 1, default: 0.3, description: "ICP fits below this fitness are no fit"}
      explain_m: {type: number, exclusiveMinimum: 0, default: 0.004, description: "m: observed points farther than this from the model count against a fit's score"}
      score_ratio: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.75, description: "the tracker's pose or a turn replaces a fit only scoring below this times its score"}
      spin_hypotheses: {type: integer, minimum: 0, default: 12, description: "turns about the vertical tried from a fit scoring above spin_score (<= 1 = none)"}
      spin_score: {type: number, minimum: 0, default: 0.12, description: "score (share of the model seen through + share of points unexplained) above which the spin search runs"}
      offset: {enum: [tracker, model], default: tracker, description: "tracker: the tracker's placement kept, less what the refit changes; model: the refit's own placement"}
      agree_deg: {type: number, minimum: 0, default: 3.0, description: "the constant offset is measured over the frames whose rotations agree to this"}
      window: {type: integer, minimum: 1, default: 31, description: "frames (centred) over which the correction to the tracker's poses is smoothed; 1 = none"}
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
      sliding_speed: {type: number, minimum: 0, default: 0.001, description: "tangential relative speed (m/s) above which a contact's friction pyramid is turned to its sliding, so that mu N against the sliding is exact"}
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
      stepper: {type: string, enum: [rollout, threads], default: rollout, description: "batched stepping: mujoco.rollout or a Python thread pool of mj_step (benchmarks/env.py compares)"}
      backend: {type: string, enum: [mujoco, warp], default: mujoco, description: "physics engine: mujoco (the C engine, stepper) | warp (MuJoCo Warp on warp_device, pip install -e '.[warp]'; hoic/sim/warp_backend.py)"}
      warp_device: {type: string, default: auto, description: "backend warp: the warp device (cuda:0, cpu); auto = the first CUDA device, else the CPU"}
      qp_device: {type: string, default: auto, description: "where the contact-model QP is solved: host (the compiled Lawson-Hanson, one env after another) | a torch device (cuda:0, cpu: the same method batched over the envs, hoic/sim/qp_torch.py) | auto (cuda:0 with backend warp on a machine with a GPU, else host)"}
      pd_lead: {type: boolean, default: true, description: "PD targets lead the reference by kv/kp along its velocity (no servo lag at the zero action)"}
      pd_interpolate: {type: boolean, default: true, description: "PD targets move linearly from the last policy step's to the new ones over the substeps (no once-per-step jump)"}
      max_qvel: {type: number, exclusiveMinimum: 0, default: 200.0, description: "|qvel| (m/s, rad/s) beyond which the simulation counts as diverged"}
      action:
        type: object
        description: scales of the [-1, 1] action
        additionalProperties: false
        default: {}
        properties:
          root_position: {type: number, minimum: 0, default: 0.03, description: "m, root position residual"}
          root_rotation: {type: number, minimum: 0, default: 0.3, description: "rad, root rotation residual"}
          finger: {type: number, minimum: 0, default: 0.6, description: "x half joint range, finger residual"}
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
      object_controller:
        type: object
        description: "base object controller (hoic/sim/object_controller.py): PD + feed-forward wrench towards the reference object pose; the policy's compensation is a residual on it"
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: true, description: "false = the 'base controller off' ablation"}
          frequency_hz: {type: number, exclusiveMinimum: 0, default: 2.0, description: "natural frequency of the PD (mass and inertia normalised)"}
          damping_ratio: {type: number, minimum: 0, default: 1.0, description: "damping ratio of the PD"}
          updates_per_step: {type: integer, minimum: 1, default: 1, description: "times per policy step the wrench is recomputed from the simulated state (the substeps in that many chunks; rollout stepper; n_substeps must divide)"}
          max_feedback_g: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "cap of the PD (feedback) part: force at this many times the object's weight, torque at the weight times the largest radius of gyration times this; the feed-forward part is not capped. null = no cap"}
          sampled_gains: {type: boolean, default: true, description: "gains that place the poles of the loop sampled at the policy step (stable at any frequency); false: the continuous-time wn^2, 2 zeta wn held over the step"}
          start: {type: number, minimum: 0, default: 1.0, description: "gain scale at the first training iteration"}
          floor: {type: number, minimum: 0, default: 0.3, description: "gain scale at the end of the decay, for the rest of training and at refinement"}
          decay_fraction: {type: number, minimum: 0, maximum: 1, default: 0.6, description: "fraction of the training run over which the scale decays linearly from start to floor"}
  heuristic:
    type: object
    description: "contact-aware references (hoic/refine/heuristic.py): smoothing, rest on the table, fingers closed onto the object, contact forces; the 'heuristic' method of metrics.csv"
    additionalProperties: false
    default: {}
    properties:
      smooth_sigma_frames: {type: number, minimum: 0, default: 1.5, description: "Gaussian smoothing of hand and object poses in time (frames)"}
      rest_height_mm: {type: number, minimum: 0, default: 5.0, description: "an object whose lowest vertex is this close to the table top (and still) rests on it"}
      rest_speed: {type: number, minimum: 0, default: 0.03, description: "m/s: slower counts as still"}
      rest_angular_speed: {type: number, minimum: 0, default: 0.3, description: "rad/s: slower counts as still"}
      rest_window_s: {type: number, minimum: 0, default: 0.4, description: "s: the speeds of the rest test are the net motion across this window (the tracker's frame-to-frame jitter cancels in it); 0 = central differences"}
      rest_trim_mm: {type: [number, "null"], minimum: 0, default: 2.0, description: "a rest run loses the frames at its ends whose position lies farther than this from the run's mean (the window of the rest test reaches into the lift-off and the set-down; hoic.refine.heuristic.trim_rest); null: no trimming"}
      rest_trim_deg: {type: number, minimum: 0, default: 3.0, description: "... or whose rotation lies farther than this (a body of revolution's spin not counted)"}
      rest_support_mm: {type: number, exclusiveMinimum: 0, default: 1.5, description: "a resting run's pose is tilted as little as needed for the collision vertices within this of the table top to carry it (hoic.refine.heuristic.support_pose); below the metric's contact margin, about the reconstruction's accuracy"}
      rest_support_inset_mm: {type: number, minimum: 0, default: 1.0, description: "the centre of mass's vertical lies this far inside the hull of those vertices"}
      rest_max_tilt_deg: {type: number, minimum: 0, default: 8.0, description: "largest tilt searched; a run that needs more is not a rest (the object leans on the hand) and keeps its tracked poses"}
      rest_tilt_step_deg: {type: number, exclusiveMinimum: 0, default: 0.25, description: "grid step of the tilt search"}
      revolution_tol_mm: {type: number, minimum: 0, default: 1.5, description: "a reconstructed mesh that matches itself turned about a principal axis to within this (mm, mean surface distance beyond its sampling) is a body of revolution: its spin about that axis is unobservable and does not count as motion"}
      close_mm: {type: number, minimum: 0, default: 10.0, description: "fingers within this of the collision model close onto a held object"}
      pad_depth_mm: {type: number, minimum: 0, default: 0.2, description: "a closed finger reaches this far into the collision model (the heuristic method's output)"}
      squeeze_mm: {type: number, minimum: 0, default: 0.5, description: "the simulation's PD reference presses the closed fingers this much deeper (grip force)"}
      surface_depth_mm: {type: [number, "null"], default: 0.0, description: "the method's own output: closed pads stop this deep in the visual mesh (the penetration metric's surface), within contact_margin_mm of the collision model; null = pad_depth_mm into the collision model. The simulation's reference is unchanged (pad_depth_mm + squeeze_mm)"}
      open_slack_mm: {type: number, minimum: 0, default: 0.0, description: "a finger opens (lifts) only where it reaches this much deeper than its target, and then to that depth: real and simulated grasps press a millimetre or two into the surface, so opening to the surface moves a tracked finger away from where it was"}
      max_curl_rad: {type: number, exclusiveMinimum: 0, default: 0.6, description: "largest flexion added or removed per joint"}
      curl_steps: {type: integer, minimum: 3, default: 25, description: "grid of curl values searched per finger and frame"}
      curl_sigma_frames: {type: number, minimum: 0, default: 2.0, description: "temporal smoothing of the curl (fingers close over a few frames)"}
      reference_open_hold_sigmas: {type: number, minimum: 0, default: 1.0, description: "PD reference: an opening is held this many curl_sigma_frames either side before the smoothing (a tracked fingertip path through an edge of the object)"}
      reference_table: {type: boolean, default: false, description: "PD reference: fingers tracked through the table open out of it"}
      contact_margin_mm: {type: number, minimum: 0, default: 2.0, description: "collision-model distance counted as contact for the contact forces (as metrics.contact_margin_mm)"}
  package:
    type: object
    description: reference dataset stage (hoic/learn/dataset.py)
    additionalProperties: false
    default: {}
    properties:
      source: {type: string, enum: [ground_truth, kinematic, heuristic], default: heuristic, description: "references from the kinematic tracker as it is, from its contact-aware correction (hoic/refine/heuristic.py; the pipeline's default; refinement follows the same reference), or from synthetic ground truth"}
      table_height: {type: [number, "null"], default: 0.0, description: "world z of the table top (m), null = no table"}
      min_clip_frames: {type: integer, minimum: 2, default: 30, description: shortest clip kept between lost frames}
      ground_truth_shrink_mm: {type: number, minimum: 0, default: 0.0, description: "inward offset (mm) of the true object's collision parts (rule ground_truth_object); 0: the object synth simulated"}
  train:
    type: object
    description: PPO training stage (hoic/learn/train.py, rsl-rl OnPolicyRunner)
    additionalProperties: false
    default: {}
    properties:
      profile: {type: string, default: demo, description: "training profile (a key of profiles)"}
      seed: {type: [integer, "null"], minimum: 0, default: null, description: "PPO's seed (network initialisation, episode starts, action noise); null: the top-level seed. Changing it re-trains on the same captures, so training spread can be told from an effect"}
      profiles:
        type: object
        description: "sample budgets: name -> num_envs, num_steps_per_env, samples"
        default:
          demo: {num_envs: 64, num_steps_per_env: 24, samples: 750000, curriculum_iterations: 300}
          paper: {num_envs: 512, num_steps_per_env: 32, samples: 200000000}
        additionalProperties:
          type: object
          additionalProperties: false
          required: [num_envs, num_steps_per_env, samples]
          properties:
            num_envs: {type: integer, minimum: 1, description: parallel simulations}
            num_steps_per_env: {type: integer, minimum: 1, description: rollout length per iteration}
            samples: {type: integer, minimum: 1, description: total environment steps}
            curriculum_iterations: {type: integer, minimum: 0, description: "optional: the reward curriculum's length for this profile (overrides rewards.curriculum.iterations; a short run compresses it)"}
      save_interval: {type: integer, minimum: 1, default: 50, description: iterations between checkpoints}
      torch_threads: {type: integer, minimum: 0, default: 1, description: "torch threads for the PPO update (0 = one per core; OpenMP spin-waits badly when cores are shared)"}
      network:
        type: object
        description: actor and critic MLPs (rsl_rl.models.MLPModel)
        additionalProperties: false
        default: {}
        properties:
          actor_hidden_dims: {type: array, items: {type: integer, minimum: 1}, default: [256, 128], description: actor hidden layers}
          critic_hidden_dims: {type: array, items: {type: integer, minimum: 1}, default: [256, 128], description: critic hidden layers}
          activation: {type: string, default: elu, description: activation (rsl-rl name)}
          init_std: {type: number, exclusiveMinimum: 0, default: 0.1, description: initial Gaussian action std of the hand dims}
          init_std_force: {type: number, exclusiveMinimum: 0, default: 0.02, description: initial action std of the compensation force dims}
          init_std_torque: {type: number, exclusiveMinimum: 0, default: 0.005, description: initial action std of the compensation torque dims}
          residual_prior: {type: number, minimum: 0, default: 0.0, description: "beta of the actor-loss prior beta * mean ||mu||^2 that pulls the mean residual towards the reference (hoic.learn.prior; 0 = none)"}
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
  refine:
    type: object
    description: refinement stage (rule refine, hoic refine, hoic live); hoic.refine.offline.refine_file keywords
    additionalProperties: false
    default: {}
    properties:
      reset_on_deviation: {type: boolean, default: true, description: "re-initialise from the kinematic pose when the simulation drifts past env.termination (false: only when it diverges)"}
      num_threads: {type: integer, minimum: 1, default: 1, description: "stepping threads of the one simulated hand"}
      torch_threads: {type: integer, minimum: 1, default: 1, description: "policy inference threads"}
      log_every: {type: integer, minimum: 0, default: 300, description: "frames between progress lines (0 = none)"}
      object_controller_hz: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "natural frequency (Hz) of the base object controller in refinement; null = the policy's env.object_controller.frequency_hz"}
      object_controller_updates: {type: [integer, "null"], minimum: 1, default: null, description: "base object controller updates per policy step in refinement (env.object_controller.updates_per_step); null = the policy's"}
      live:
        type: object
        description: "hoic live: a raw capture through tracker + policy, one frame at a time"
        additionalProperties: false
        default: {}
        properties:
          realtime: {type: boolean, default: true, description: "deliver frames at the capture's frame rate (false: as fast as possible)"}
          max_frames: {type: integer, minimum: 0, default: 0, description: "> 0: play only the first n frames"}
  metrics:
    type: object
    description: evaluation stage, the paper's metrics (Sec. 4.2); hoic.eval.evaluate.evaluate_trajectory keywords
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
    description: rerun recordings results/<obj>/<cap>.rrd and review videos <cap>.mp4; hoic.record.write_recording keywords
    additionalProperties: false
    default: {}
    properties:
      point_stride: {type: integer, minimum: 1, default: 8, description: "keep every n-th depth pixel in each direction for the depth cloud"}
      max_depth: {type: number, exclusiveMinimum: 0, default: 1.5, description: "depth (m) beyond which points are left out"}
      depth_cloud: {type: string, enum: [image, rgb_points, none], default: image, description: "image: PNG depth image under its own pinhole (compact); rgb_points: coloured 3-D points; none"}
      jpeg_quality: {type: integer, minimum: 1, maximum: 100, default: 80, description: "JPEG quality of the stored colour images"}
      frame_stride: {type: integer, minimum: 1, default: 1, description: "log images and depth every n-th frame"}
      force_scale: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "arrow length per newton (m/N); null: automatic, the object's weight 4-8 cm"}
      torque_scale: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "arrow length per newton metre (m/(N m)); null: automatic"}
      video_bitrate_kbps: {type: integer, minimum: 100, default: 3000, description: "bit rate of the review video (kbit/s)"}
      video_max_width: {type: integer, minimum: 64, default: 1920, description: "largest width (px) of the review video; panels are scaled down to fit"}
      video_crop_to_hand: {type: boolean, default: true, description: "video panels show the image region of the hands and objects, zoomed"}
  ablation:
    type: object
    description: "ablation variants (target results/<obj>/ablation.csv): config overrides of one policy each, same train budget"
    additionalProperties: false
    default: {}
    properties:
      variants:
        type: object
        description: "variant name (file-name safe) -> label and overrides; merged onto the configuration and validated"
        default: {}
        propertyNames: {pattern: "^[A-Za-z0-9_]+$"}
        additionalProperties:
          type: object
          additionalProperties: false
          required: [label, overrides]
          properties:
            label: {type: string, description: "row name in ablation.csv (the paper's: w/o compensation, w/o CM, PCM, SCM, N = 1 ...)"}
            overrides:
              type: object
              description: "partial sections merged onto the configuration (env, contact_model, rewards, and of train the seed only: the budget stays the main one's)"
              additionalProperties: false
              properties:
                env: {type: object, description: "env keys to override"}
                contact_model: {type: object, description: "contact_model keys to override"}
                rewards: {type: object, description: "rewards keys to override"}
                train:
                  type: object
                  description: "train keys to override: the seed only (the main policy retrained: training spread)"
                  additionalProperties: false
                  properties:
                    seed: {type: integer, minimum: 0}
