# SLURM profile (snakemake-executor-plugin-slurm), from the repository root:
#   snakemake --profile profiles/slurm results/box/metrics.csv
# Each job is one sbatch with the rule's resources (Snakefile resources: -> hoic/resources.py):
# mem_mb -> --mem, runtime (minutes) -> -t, threads -> --cpus-per-task. The job runs in the
# submitting shell's environment (--export=ALL): activate .venv first, on a file system that the
# nodes share. docs/cluster.md.
executor: slurm
jobs: 100                  # jobs queued or running at once
latency-wait: 60           # s to wait for outputs to show up on the shared file system
retries: 2                 # a failed job is resubmitted; mem_mb and runtime grow with the attempt
rerun-incomplete: true     # outputs of a job that was killed (time limit, node failure) are redone
printshellcmds: true
keep-going: true           # other objects and captures go on when one job fails
# Partition and account: from the environment (HOIC_SLURM_PARTITION, HOIC_SLURM_ACCOUNT); empty
# (unset) leaves the choice to the plugin (the cluster's default partition, a guessed account).
# Per rule, e.g. a GPU partition for training: set-resources below.
default-resources:
  slurm_partition: "__import__('os').environ.get('HOIC_SLURM_PARTITION', '')"
  slurm_account: "__import__('os').environ.get('HOIC_SLURM_ACCOUNT', '')"
  mem_mb: 2000             # rules set their own (hoic/resources.py); these are for a rule that does not
  runtime: 30
# Training asks for hoic.resources.CLUSTER_THREADS cores (8); more for the paper profile:
# set-threads:
#   train: 16
#   train_ablation: 16
# A GPU for training: env.backend: warp adds gpu: 1 to the training rules by itself (unless
# env.warp_device: cpu); a partition or model, or any other per-rule override:
# set-resources:
#   train:
#     gpu: 1               # -> sbatch --gpus=1 (or gres: "gpu:1", gpu_model: a100)
#     slurm_partition: gpu
#     runtime: 2880        # minutes, a constant: the partition's time limit. Training's own request
#                          # grows with the train profile (the paper's 200 M samples: 46 h at 8 threads);
#                          # a training killed at the limit resumes from its checkpoints on the retry.
