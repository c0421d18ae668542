#!/usr/bin/env bash
# cluster-generic cancel command (profiles/local-cluster): job ids are the process ids that
# submit.sh printed, each the leader of its own session; end each job's process group.
for id in "$@"; do
  kill -TERM -- "-$id" 2>/dev/null || true
done
