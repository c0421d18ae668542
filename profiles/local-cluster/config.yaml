# Try the cluster path without a cluster: the cluster-generic executor
# (snakemake-executor-plugin-cluster-generic) "submits" each job to this machine (submit.sh runs
# the job script in the background and prints its process id as the job id), exactly as a
# cluster run submits them: one Snakemake process per job, resources in the job script.
#   snakemake --profile profiles/local-cluster results/box/metrics.csv
# Job output: .snakemake/local-cluster/<job id>.log. tests/test_cluster.py runs it on the tiny profile.
executor: cluster-generic
cluster-generic-submit-cmd: submit.sh     # found beside this file
cluster-generic-cancel-cmd: cancel.sh     # Ctrl-C kills the running jobs
jobs: 2                    # jobs at once (this machine's cores)
latency-wait: 5
seconds-between-status-checks: 2
retries: 0
rerun-incomplete: true
printshellcmds: true
default-resources:
  mem_mb: 2000
  runtime: 30
