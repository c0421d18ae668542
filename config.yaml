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
