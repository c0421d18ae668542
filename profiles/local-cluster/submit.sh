#!/usr/bin/env bash
# cluster-generic submit command (profiles/local-cluster): runs the job script ($1) on this
# machine in the background, in a session of its own, under the job's runtime (minutes, as a
# SLURM time limit would), its output in .snakemake/local-cluster/<job id>.log; prints the job id
# (the process id). The job's rule and resources go to the log's first line.
set -euo pipefail
jobscript=$1
logdir=.snakemake/local-cluster
mkdir -p "$logdir"
read -r rule runtime mem_mb < <(python3 - "$jobscript" <<'PY'
import json, sys
props = {}
for line in open(sys.argv[1]):
    if line.startswith("# properties = "):
        props = json.loads(line[len("# properties = "):])
res = props.get("resources", {})
print(props.get("rule", "group"), res.get("runtime", 0) or 0, res.get("mem_mb", 0) or 0)
PY
)
limit=()
[ "$runtime" != 0 ] && limit=(timeout "${runtime}m")
tmp=$(mktemp "$logdir/job.XXXXXX")
# the log is opened here, before the fork: renaming it to the job id below cannot race the job
exec 3>"$tmp"
setsid bash -c 'echo "rule=$1 runtime=$2 mem_mb=$3 jobscript=$4"; shift 4; exec "$@"' _ \
  "$rule" "$runtime" "$mem_mb" "$jobscript" "${limit[@]}" bash "$jobscript" >&3 2>&3 </dev/null &
pid=$!
exec 3>&-
mv "$tmp" "$logdir/$pid.log"
echo "$pid"
