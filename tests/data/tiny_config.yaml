# Tiny profile of the whole pipeline, for the DAG test (tests/test_pipeline.py) and quick trials:
#   snakemake -c2 --configfile tests/data/tiny_config.yaml results/box/metrics.csv
# It overlays config.yaml (Snakemake merges dictionaries key by key, so every demo capture of
# config.yaml is listed here with a short duration): 1-2 s captures at 320x240, coarse convex
# decomposition, a few PPO iterations with few envs and a small network.
synth:
  captures: {train_000: 2, train_001: 1, train_002: 1, train_003: 1, train_004: 1, train_005: 1, test_000: 2}
  camera: {width: 320, height: 240, fx: 306.65, fy: 306.65, cx: 157.1, cy: 117.2}
  coacd_threshold: 0.1
tracking:
  log_every: 30
object_model:
  coacd_threshold: 0.1
  max_convex_hull: 4
package:
  min_clip_frames: 10      # 1 s captures: a lost frame must not leave no clip
train:
  profile: ci
  profiles:
    ci: {num_envs: 8, num_steps_per_env: 8, samples: 128}
  save_interval: 1
  network: {actor_hidden_dims: [32], critic_hidden_dims: [32]}
metrics:
  iou_scale: 0.5
