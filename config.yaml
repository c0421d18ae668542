# HOIC pipeline configuration. Every key is described (type, default) in hoic/config.schema.yaml;
# the Snakefile validates this file against it before any rule runs.
# Reproducibility: every stage derives its random streams from `seed` plus its own sub-seed.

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

# Object model (rule object): CoACD collision parts inside the visual mesh.
object_model:
  coacd_threshold: 0.02
  max_convex_hull: 16
  max_ch_vertex: 48
  shrink_mm: 1.5

# Surface contact model (Sec. 3.2) behind the physics reward; mu is the simulator's (one mu
# everywhere), so it is not set here.
contact_model:
  mode: scm               # scm (surface: 5 points per contact) | pcm (point contact) | none (w/o CM)
  point_offset: 0.0025    # m: distance of the 4 extra points per contact along +-t1, +-t2
  support_contacts: true  # object-table contacts help explain the wrench (an object at rest)
  rel_weight: 1.0         # weight of E_rel in the QP (the paper's E has 1)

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
