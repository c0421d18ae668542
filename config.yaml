# HOIC pipeline configuration. Every key is described (type, default) in hoic/config.schema.yaml;
# the Snakefile validates this file against it before any rule runs.
# Reproducibility: every stage derives its random streams from `seed` plus its own sub-seed;
# `train.seed` re-draws the training alone (the captures stay).

seed: 0

# Demo objects and their synthetic captures (rules demo_mesh, synth). Objects not listed here
# are real captures dropped into raw/<name>/ and are never touched by the generator.
synth:
  objects:
    box:    {shape: box,    extents_mm: [39, 61, 106]}
    bottle: {shape: bottle, extents_mm: [65, 67, 131]}
    banana: {shape: banana, extents_mm: [41, 73, 191]}
  captures:               # per demo object: name -> seconds of manipulation
    train_000: 30
    train_001: 30
    train_002: 30
    train_003: 30
    train_004: 30
    train_005: 30
    test_000: 25
  # Generator settings (hoic/synth; docs/synth.md).
  camera:                 # fixed RGBD camera facing the person across the table (+y looks to -y)
    width: 640
    height: 480
    fx: 613.3
    fy: 613.3
    cx: 314.2
    cy: 234.4
    depth_scale: 1000.0   # depth png units per metre (uint16 millimetres)
    eye: [0.0, 0.56, 0.40]     # m, world (table top z = 0); ~0.65 m from the objects
    target: [0.0, -0.02, 0.12]
  fps: 30
  substeps: 15            # physics steps per frame: 450 Hz simulation
  color_format: jpg       # jpg or png
  jpeg_quality: 92
  max_attempts: 30        # rejected takes are regenerated with the next sub-seed up to this many times
  max_penetration_mm: 2.0 # hand-object / hand-table contact deeper than this rejects the take
  view_margin_px: 4       # hand and object must stay this far inside the image
  coacd_threshold: 0.02   # finer than the object stage: the simulated object is the true mesh
  gains:                  # the synthetic human's PD gains (stiffer root than hand.xml's imitation gains)
    root_kp: 2000.0       # N/m
    root_kv: 60.0         # N s/m
    root_force: 200.0     # N
    rot_kp: 30.0          # N m/rad
    rot_kv: 0.6
    rot_force: 20.0
    finger_kp: 1.0        # N m/rad (as hand.xml)
    finger_kv: 0.05
    finger_force: 1.0
  contact:                # MuJoCo contact softness of every geom in the synthetic scene
    solref: [0.005, 1.0]
    solimp: [0.95, 0.99, 0.001]
    condim: 4             # object contacts: soft-finger (normal, 2 tangential, torsional)
    torsion: 0.0025       # m: torsional friction ~ the 2.5 mm contact patch of the surface contact model
  skin:                   # render-only skin vs the physical hand (mm)
    radius_mm: 0.8
    tip_mm: 1.5
    knuckle_mm: 2.0
    forearm_mm: 70.0
    wrist_deg: 25.0
  motion:
    reach_speed: 0.45     # m/s peak speed of reaching / transport moves
    fine_speed: 0.15      # m/s peak speed of the last centimetres before a grasp and of placing
    lift_speed: 0.3       # m/s
    turn_rate: 3.0        # rad/s peak rotation rate
    finger_rate: 3.0      # rad/s peak finger joint rate
    close_speed: 0.03     # m/s of pad travel into the object while closing until contact
    close_timeout: 1.0    # s
    grip_safety: 2.5      # grip force = safety x m (g + accel_max) / (2 mu)
    accel_max: 6.0        # m/s^2 expected peak acceleration of the object
    approach_mm: 50.0     # pre-grasp stand-off along the approach direction
    min_squeeze_rad: 0.12 # a grasping finger is held at least this far past its contact angle
    arc_height: 0.05      # m: reaches to a grasp curve up by this much mid-way
    palm_press_mm: 6.0    # power grasps: the palm moves this far in while the fingers squeeze
    grasp_candidates: 4   # grasps sampled (IK + rehearsal in a copy of the world) before giving up
    min_visible: 0.0      # > 0: a rehearsed grasp leaving less of the held object in the camera's view is re-planned
    grasp_view: reach     # the planner's closing lines: along the reach, or across the camera's view (docs/synth.md)
    grasps: templates     # the demo shapes' grasps: templates (hand-written per shape) or planner (the antipodal
                          # pad pairs of a mesh-file object, hoic/synth/mesh_grasps.py); a mesh file: always planner
    forward_yaw: [-0.5, 0.8]  # rad: heading of the reach (0 = straight from the person, +y)
    max_ik_error: 0.04    # m: a power grasp whose pads the IK leaves farther off is re-planned (precision: half)
    workspace_lo: [-0.14, -0.10, 0.06]  # m: the held object's centre stays in this box
    workspace_hi: [0.14, 0.08, 0.18]
  sensor:
    depth:
      sigma_a: 0.0012     # m   axial noise sigma_z = a + b (z - z0)^2 (Nguyen et al. 2012)
      sigma_b: 0.0019     # m/m^2
      sigma_z0: 0.4       # m
      lateral_px: 0.8
      edge_jump: 0.02     # m: a discontinuity larger than this is an edge
      edge_dropout: 0.5   # probability an edge pixel loses depth
      mean_holes: 3.0     # random holes per frame (Poisson mean)
      hole_radius_px: [2.0, 7.0]
      pixel_dropout: 0.002
      dark_dropout: 0.7   # probability a dark (sleeve) pixel loses depth
      min_range: 0.2
      max_range: 1.5
    color:
      exposure_jitter: 0.04
      blur_sigma: 0.6
      shot_noise: 0.6
      read_noise: 1.5

# Kinematic estimator (rule track, Sec. 4.1): segmentation, capsule-hand fit, object ICP + TSDF.
tracking:
  process_width: 320      # px: frames are processed at this width (640x480 -> 320x240)
  init_frames: 45         # the capture-protocol start pose is tried in these first frames
  fusion_every: 3         # every n-th well-tracked frame is kept for the object's canonical fusion
  log_every: 150          # frames between progress lines
  max_frames: 0           # > 0: track only the first n frames (quick runs)
  segmentation:
    color_tol: 0.06       # max normalised-rg distance of a pixel to its colour hint
    table_margin_m: 0.008 # pixels lower than this above the table are table
    object_floor_m: 0.002 # ... except object-coloured ones above this that touch the object: its base, for the
                          # object model's shape (not the fit's points; docs/tracking.md)
    min_blob_px: 20       # smaller connected components are noise
    open_px: 3            # side of a morphological opening of each mask before that (<= 1: none; 3 removed the mug's
                          # handle and 15-30 % of textured objects' pixels: docs/tracking.md, "Segmentation")
    adapt_rate: 0.05      # per-frame update of the colour models towards confident pixels
  hand:
    num_points: 256       # observed hand points per frame (random subset)
    iterations: 4         # LM iterations per frame (warm start from the previous frame)
    init_iterations: 40   # LM iterations of a (re-)initialisation hypothesis
    huber_m: 0.005
    outlier_m: 0.03       # observed points farther than this from the model are ignored
    w_data: 1.0
    w_free: 0.5
    free_margin_m: 0.01
    w_penetration: 2.0
    w_limit: 1.0
    w_temporal_trans: 0.04
    w_temporal_rot: 1.0e-4
    w_temporal_finger: 3.0e-6
    w_prior: 1.0e-8
    retry_residual_m: 0.0025  # a fit worse than this tries more iterations and a rigid-first restart
    lost_residual_m: 0.004
    lost_inlier_frac: 0.7
    lost_min_points: 60
  carry:                  # an object the hand hides stays, then moves with the hand (flagged object_hidden, never fused);
    enabled: true         # on: the sphere in a power grasp was lost in 46 % of its frames without it; the demo tracks are as
                          # without it to 0.1 mm (docs/tracking.md)
    reach_mm: 120.0       # the palm was this close to the object when it was lost from view ...
    min_motion_mm: 10.0   # ... and has moved this far since: the object moves with it
  object:
    voxel_m: 0.002
    sdf_trunc_m: 0.005
    num_points: 500
    icp_max_dist_m: 0.01
    icp_iterations: 10
    tukey_m: 0.005
    model_refresh: 3
    model_voxel_m: 0.004
    max_below_table_m: 0.01  # a fit sinking the model deeper than this (m) into the table is rejected (null: off)
    max_free_space: 1.0   # a fit with more of the model than this share where the camera sees through is rejected (1: off)
    fuse_free_space: 0.1  # ... is tracked but not fused into the model above this share (1: off; docs/tracking.md)
    free_space_margin_m: 0.01  # a model point this far in front of the observed surface at its pixel is in free space
    reacquire_after: 0    # > 0: after this many frames without a fit, ICP also starts from the observed centroid (0: off;
                          # measured with carry at 1: docs/tracking.md)
    degenerate_ratio: 0.0 # > 0: pose directions the fit constrains less than this share of the best keep the last pose,
                          # moved with a palm within carry.reach_mm (a cylinder sliding along its axis; 0: off: it made
                          # the demo captures worse, docs/tracking.md)
    still_tol_m: 0.0001  # > 0: a confident fit whose truncated rms point-to-plane residual is not this much better than
                          # the last pose's (or the last pose moved with a near palm) keeps that pose: a motion the points
                          # do not ask for is not taken (docs/tracking.md, "Motion the points do not ask for"; 0: off;
                          # at 0.05 mm the demo box's train_003 slid as without it)
    grip_ratio: 0.0       # > 0: rotations the fit constrains less than this share of its best direction (a mug's spin
                          # while the fingers hide its handle) follow the palm since the last fit that constrained every
                          # rotation, and the hidden held object moves with that grip (0: off; docs/tracking.md, "Turns the
                          # fit does not see")
    grip_tol_m: 0.03      # ... unless the pose so turned puts the model's centre this far (m) from the grip's (not held)
    grip_axes: 3          # ... at most this many of the weakest rotation axes
    grip_fuse_deg: 10.0   # a fit that followed the grip but is turned more than this (deg) off it is neither fused into
                          # the model nor a fusion key frame (180: no test)
    min_points: 40
    min_fitness: 0.3
    max_rmse_m: 0.005
    fuse_fitness: 0.8     # frames fitting worse are tracked but not fused into the model

# Object model (rule object): one canonical mesh per object from all captures' tracking (TSDF
# fusion, clean-up, decimation), CoACD collision parts inside the visual mesh, object MJCF.
object_model:
  coacd_threshold: 0.02
  max_convex_hull: 16
  max_ch_vertex: 128              # vertices per convex part (48: polygonal parts whose lowest point sat 2.7 mm above
                                  # a reconstructed bottle's; docs/tracking.md, "Object model")
  shrink_mm: 0.5                  # collision parts this far inside the visual mesh (a touching hand penetrates it by this)
  voxel_m: 0.002                  # canonical TSDF voxel
  sdf_trunc_m: 0.005
  max_faces: 4000                 # decimation budget of the visual mesh
  smooth_iterations: 20           # Taubin smoothing of the fused surface
  coacd_max_faces: 1000           # CoACD runs on a copy decimated to this many faces
  coacd_threshold_reconstructed: 0.05  # CoACD threshold for reconstructed (noisy) meshes
  coacd_time_limit_s: 120         # a CoACD run taking longer is retried at twice the threshold (wall time: a busy machine
                                  # reached 30 s on a 128-vertex run, and a retry is another model)
  convex_volume_ratio: 0.95       # a reconstructed mesh filling this much of its convex hull is that hull (no CoACD)
  protrusion_quantile: 0.8        # parts are offset in until this quantile of their surface is inside the mesh (0.95: the
                                  # parts bridging a concavity pulled the whole model 1-2 mm in, 3-5 mm at the bottom)
  registration_voxel_m: 0.004     # capture-to-reference surface registration
  min_registration_fitness: 0.85  # captures registering worse to the reference are left out of the fusion and of the
                                  # references (0.5 fused the banana's two mis-tracked captures: docs/tracking.md)
  reference_candidates: 4         # the largest capture surfaces tried as the reference (each: one registration per capture)
  keyframe_max_err_m: 0.004       # key frames farther (median) from the first fused surface are left out
  keyframe_max_seen_through: 0.03 # key frames seeing through more of the carved model's measured surface (and over 3x the
                                  # median frame's share) are left out and the rest carved again (a wrong spin: the mug's
                                  # handle where the frame saw the table)
  keyframe_min_measured: 5        # voxels measured in this many key frames are the measured surface (not closed unseen)
  support_gap_m: 0.015            # a key frame whose lowest fused surface point is this close to the table rests on it:
                                  # the never-seen underside closes down to that plane (0 = off: closes at the hull)
  carve_edge_px: 1                # non-object pixels this close to the object's mask do not carve (the edge voxels
                                  # that land beside the mask; 0: the edges carved away, 1-2 mm all round)

# Kinematic output (rule kinematic): each capture's tracked object poses in the canonical frame, refit
# to the finished object model (hoic/tracking/refit.py; docs/tracking.md, "Refit to the object model").
kinematic:
  enabled: true           # true: refit (docs/tracking.md, "Refit to the object model");
                          # false: the tracker's poses as they are (what `hoic live` gives)
  model_points: 4000      # points sampled evenly on the object model's surface (with its normals)
  symmetry_tol_mm: 1.5    # turns mapping the model onto itself to this (a box's half turns): a fit is
                          # taken in its equivalent nearest its start
  num_points: 500         # observed object points per frame (random subset)
  icp_max_dist_m: 0.01
  icp_iterations: 10
  tukey_m: 0.005
  free_space_margin_m: 0.01
  min_points: 40          # frames with fewer object pixels keep the tracker's motion
  min_fitness: 0.3
  explain_m: 0.004        # observed points farther than this from the model count against a fit (its score)
  score_ratio: 0.75       # the tracker's pose, or a turn, replaces a fit only scoring below this times its score
  spin_hypotheses: 12     # turns about the vertical tried when a fit scores worse than spin_score (<= 1: none)
  spin_score: 0.12        # score: the share of the model seen through + the share of points unexplained
  offset: tracker         # tracker: keep the tracker's placement, less what the refit changes (its constant
                          # offset from the refit is the frame alignment's error or the model's surface bias,
                          # not decidable); model: the refit's own placement
  agree_deg: 3.0          # ... that constant measured over the frames whose rotations agree to this
  window: 31              # frames over which the correction to the tracker's poses is smoothed (1: none)

# Surface contact model (Sec. 3.2) behind the physics reward; mu is the simulator's (one mu
# everywhere), so it is not set here.
contact_model:
  mode: scm               # scm (surface: 5 points per contact) | pcm (point contact) | none (w/o CM)
  point_offset: 0.0025    # m: distance of the 4 extra points per contact along +-t1, +-t2
  support_contacts: true  # object-table contacts help explain the wrench (an object at rest)
  rel_weight: 1.0         # weight of E_rel in the QP (the paper's E has 1)
  sliding_speed: 0.001    # m/s: a contact sliding faster has its friction pyramid turned to the sliding

# Mimic and physics rewards (Eq. 4-9, 14); every term is logged as reward/<name>.
rewards:
  weights: {pose: 0.25, joint: 0.45, orient: 0.2, vel: 0.1, opos: 0.2, orot: 0.4, ovel: 0.1}
  k: {orient: 1.0, vel: 0.05, opos: 10.0, orot: 1.0, ovel: 0.05}
  curriculum:             # linear from start (iteration 0) to end (iteration >= iterations)
    iterations: 3000
    pose: {start: 6.0, end: 1.3}
    joint: {start: 12.0, end: 2.7}
    phys: {start: 0.1, end: 1.1}
  torque_weight: 10.0     # w_torque (N per N m): a 1 N force and a 0.1 N m torque weigh the same

# Imitation environment (hoic/sim/env.py; paper Sec. 3.1, 4.1): 450 Hz physics, one policy step
# per reference frame, residual PD targets + compensation wrench, random start, early termination.
env:
  future_frames: 5            # N of Eq. 2 (the paper's choice; 1 and 10 are the ablation)
  root_rotation: gravity      # gravity: heading-free (yaw-invariant) | world_6d: the public code's
  compensation: false         # the policy's learned compensation residual (32-D action) on top of the base
                              # object controller; off: at the demo budget PPO drifted it against the base
                              # controller (docs/benchmarks.md, "Result tables")
  max_episode_steps: 300      # time-out (policy steps, 10 s at 30 Hz); clip ends also time out
  max_contacts: 32            # object contacts kept per env and step
  num_threads: 0              # stepping threads, 0 = one per CPU core
  stepper: rollout            # rollout (mujoco.rollout, C++ threads) | threads (Python thread pool)
  backend: mujoco             # mujoco (the C engine) | warp (MuJoCo Warp: a GPU, else the CPU; pip install -e '.[warp]')
  warp_device: auto           # backend warp: cuda:0, cpu, ... (auto: the first GPU, else the CPU)
  qp_device: auto             # contact-model QP: host (compiled, env after env) | a torch device (cuda:0, cpu:
                              # batched over the envs) | auto (cuda:0 with backend warp on a GPU, else host)
  pd_lead: true               # PD targets lead the reference by kv/kp along its velocity (no servo lag)
  pd_interpolate: true        # PD targets ramp from the last step's to the new ones over the substeps (held: the
                              # stiff root chases a target that jumps once per frame; docs/physics.md)
  max_qvel: 200.0             # |qvel| beyond this counts as a diverging simulation (m/s, rad/s)
  action:                     # scales of the [-1, 1] action (authors' public code)
    root_position: 0.03       # m, residual around the reference root position (root axes); x 500 N/m: 15 N
    root_rotation: 0.3        # rad, residual rotation about the current root axes
    finger: 0.6               # x half the joint range, residual around the reference angle
    force: 2.5                # N, compensation force on the object (root axes, at the COM)
    torque: 0.125             # N m, compensation torque
  termination:                # early termination when the simulation deviates this much
    object_position: 0.1      # m, object frame origin vs reference
    object_rotation: 1.0      # rad, rotation angle between simulated and reference object
    hand_joint: 0.1           # m, mean distance of the 20 hand points
  object_controller:          # base object controller: PD + feed-forward wrench towards the reference
    enabled: true             # object pose; the compensation action is a residual on it (false: ablation)
    frequency_hz: 2.0         # natural frequency (mass / inertia normalised), critically damped below
    damping_ratio: 1.0
    start: 1.0                # gain scale at the first iteration ...
    floor: 1.0                # ... decaying linearly to this (refinement uses it too); at the demo budget
                              # lower floors let the hand drop the box (docs/benchmarks.md) ...
    decay_fraction: 0.6       # ... over this fraction of the training run
    updates_per_step: 1       # wrench recomputed this often per policy step (training: once; refine: below)
    max_feedback_g: 2.0       # PD part capped at 2 m|g| (torque: x the radius of gyration): no pinning the
                              # object against the hand with many times its weight (feed-forward uncapped)

# Contact-aware references (rule heuristic, hoic/refine/heuristic.py): the kinematic output smoothed, set
# down on the table where it rests, fingers closed onto the held object, contact forces solved.
# The "heuristic" method of metrics.csv, and (package.source: heuristic) what the policy imitates.
heuristic:
  smooth_sigma_frames: 1.5    # Gaussian smoothing of hand and object poses (frames)
  rest_height_mm: 5.0         # lowest vertex this close to the table and still: resting
  rest_speed: 0.03            # m/s
  rest_angular_speed: 0.3     # rad/s (a body of revolution: about its other axes; its spin is unobservable)
  rest_window_s: 0.4          # s: speeds of the rest test over this window (frame-to-frame tracker jitter cancels)
  rest_trim_mm: 2.0           # a rest run's end frames this far (or rest_trim_deg) from its mean pose are motion
  rest_trim_deg: 3.0
  rest_support_mm: 1.5        # a resting pose is tilted until collision vertices this close to the table carry it
  rest_support_inset_mm: 1.0  # ... with the centre of mass this far inside their hull
  rest_max_tilt_deg: 8.0      # a run that needs more tilt than this is no rest (the hand holds the object)
  rest_tilt_step_deg: 0.25
  revolution_tol_mm: 1.5      # a mesh matching itself turned about an axis to this (mm) is a body of revolution
  close_mm: 10.0              # fingers this close to a held object's surface close onto it
  pad_depth_mm: 0.2           # ... until they reach this far into its collision model (a contact)
  squeeze_mm: 0.5             # the simulation's PD reference presses this much deeper (grip; 2 mm turned the held object in the grasp)
  surface_depth_mm: 0.0       # the heuristic method's own hand: pads stop this deep in the visual mesh (null: pad_depth_mm in the collision model)
  open_slack_mm: 1.5          # fingers open only where this much deeper than their target (a grasp presses a little in)
  max_curl_rad: 0.6           # flexion added / removed per joint at most
  curl_steps: 25
  curl_sigma_frames: 2.0      # fingers close and open over a few frames
  reference_open_hold_sigmas: 1.0  # PD reference: an opening is held this many sigmas either side (a tracked tip path cut through an edge)
  reference_table: false      # PD reference: fingers tracked through the table open out of it (measured: docs/heuristic.md)
  contact_margin_mm: 2.0      # as metrics.contact_margin_mm

# Reference dataset (rule package): train captures -> work/<obj>/dataset.npz.
package:
  source: heuristic           # heuristic (contact-aware tracker output, the pipeline) | kinematic (as tracked) | ground_truth (synthetic labels)
  table_height: 0.0           # world z of the table top (m); null = no table in the scene
  min_clip_frames: 30         # runs of tracked frames shorter than this are not used
  ground_truth_shrink_mm: 0.0 # collision offset of the true object model (synth simulates the mesh itself)

# PPO training (rule train, hoic/learn/train.py) with rsl-rl's OnPolicyRunner.
train:
  profile: demo               # demo (about 15 min on 2 cores) | paper (200 M samples)
  seed: null                  # PPO's own seed; null: the top-level seed (a change re-trains only: training spread, see ablation)
  profiles:
    demo:  {num_envs: 64,  num_steps_per_env: 24, samples: 750000, curriculum_iterations: 300}
    paper: {num_envs: 512, num_steps_per_env: 32, samples: 200000000}
  save_interval: 50           # iterations between checkpoints (resume point after a kill)
  torch_threads: 1            # PPO update threads (0 = one per core); 2 threads on a busy 2-core machine ran 8x slower
  network:
    actor_hidden_dims: [256, 128]   # small enough that a PPO update costs less than a rollout on 2 cores
    critic_hidden_dims: [256, 128]
    activation: elu
    init_std: 0.03            # initial action noise of the hand dims (actions live in [-1, 1]); 0.1 shook grasps loose
    init_std_force: 0.02      # ... of the compensation force (x 2.5 N: a 21 g box weighs 0.2 N)
    init_std_torque: 0.005    # ... of the compensation torque (x 0.125 N m spins a 21 g box fast)
    obs_normalization: true   # running mean/std, saved in checkpoints and the exported policy
    residual_prior: 10.0      # beta: actor loss + beta mean ||mu||^2, the mean residual pulled to the reference (hoic/learn/prior.py)
  ppo:
    learning_rate: 0.0003
    schedule: adaptive        # adaptive (KL-driven) | fixed
    desired_kl: 0.01
    num_learning_epochs: 5
    num_mini_batches: 4
    clip_param: 0.2
    gamma: 0.95
    lam: 0.95
    value_loss_coef: 1.0
    entropy_coef: 0.0
    max_grad_norm: 1.0

# Refinement (rule refine, hoic/refine/offline.py; `hoic refine`, `hoic live`): the trained policy run
# deterministically over each test capture's kinematic sequence -> results/<obj>/<cap>/refined.npz.
refine:
  reset_on_deviation: false   # true: also re-initialise from the reference past env.termination; false: only
                              # when the simulation diverges (a deviation is the tracker's pose leaving physics;
                              # snapping onto it is a jump: docs/refinement.md)
  num_threads: 1              # stepping threads of the one simulated hand
  torch_threads: 1            # policy inference threads
  log_every: 300              # frames between progress lines
  object_controller_hz: 16.0  # base object controller's natural frequency in refinement (training: env.object_controller,
  object_controller_updates: 5  # 2 Hz, once per step) and its updates per policy step (150 Hz): the hand's contacts
                              # otherwise turn a light object within a step (docs/refinement.md)
  live:                       # `hoic live raw/<obj>/<cap>`: tracker + policy, one frame at a time
    realtime: true            # deliver frames at the capture's frame rate (false: as fast as possible)
    max_frames: 0             # > 0: play only the first n frames

# Evaluation (rules evaluate, metrics; hoic/eval/evaluate.py, hoic/eval/metrics.py): the paper's metrics (Sec. 4.2).
metrics:
  phys_threshold: 0.01        # (||f_res|| + ||tau_res||) / m below this: physically plausible (paper)
  contact_margin_mm: 2.0      # collision-model distance still counted as contact (> object_model.shrink_mm)
  rest_speed: 0.02            # m/s: COM speed above which the object moves (motion without contact: implausible)
  rest_angular_speed: 0.2     # rad/s: the same for rotation
  support_contacts: true      # table contacts join the QP (a resting object is plausible); false: hand only
  table_height: 0.0           # world z of the table top (m); null = no table in the evaluation scene
  iou_scale: 1.0              # render resolution / capture resolution of the IoU masks
  sdf_rays: 3                 # rays voting on the inside/outside sign of the penetration SDF (odd)

# Recordings (rule record, hoic/record.py): results/<obj>/<cap>.rrd, open with `rerun <file>`, and the
# review video results/<obj>/<cap>.mp4 (the methods side by side on the colour image).
record:
  point_stride: 8             # every n-th depth pixel (each direction) in the depth cloud
  max_depth: 1.5              # m: farther depth is left out of the depth cloud
  depth_cloud: image          # image: 16-bit PNG depth the viewer back-projects, ~3 kB/frame; rgb_points: coloured points, ~45 kB/frame; none
  jpeg_quality: 80            # colour images are stored JPEG-compressed (~45 kB/frame at 640x480)
  frame_stride: 1             # images and depth every n-th frame (poses and projections every frame)
  force_scale: null           # arrow length per newton (m/N); null: the object's weight drawn 4-8 cm (the legend states N per cm)
  torque_scale: null          # arrow length per newton metre (m/(N m)); null: weight x half the object's size drawn 4-8 cm
  video_bitrate_kbps: 3000    # results/<obj>/<cap>.mp4 (MPEG-4 Part 2): about 10 MB for 25 s
  video_max_width: 1920       # px: the methods' panels side by side are scaled down to fit
  video_crop_to_hand: true    # the panels show the image region where the hands and objects move, zoomed

# Ablations (target results/<obj>/ablation.csv, not part of the default targets; paper Tables 1
# and 3): one policy per variant, config overrides of env / contact_model / rewards / train on top of
# this file, trained with the same train profile (budget) as the main policy. A variant whose merged
# configuration trains what this file trains is the main policy itself (no second training). The
# seed_* variants are the main policy retrained with other seeds: the spread a difference must beat.
ablation:
  variants:
    no_compensation: {label: "w/o compensation", overrides: {env: {compensation: false, object_controller: {enabled: false}}}}
    no_cm:  {label: "w/o CM", overrides: {contact_model: {mode: none}}}
    pcm:    {label: "PCM", overrides: {contact_model: {mode: pcm}}}
    scm:    {label: "SCM", overrides: {contact_model: {mode: scm}}}
    n1:     {label: "N = 1", overrides: {env: {future_frames: 1}}}
    n5:     {label: "N = 5", overrides: {env: {future_frames: 5}}}
    n10:    {label: "N = 10", overrides: {env: {future_frames: 10}}}
    no_base_controller: {label: "learned compensation only (base controller off)", overrides: {env: {compensation: true, object_controller: {enabled: false}}}}
    seed_1: {label: "main, train seed 1", overrides: {train: {seed: 1}}}
    seed_2: {label: "main, train seed 2", overrides: {train: {seed: 2}}}
