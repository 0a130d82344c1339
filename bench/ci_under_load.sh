#!/bin/bash
# make test three times in a row on a clean clone, beside two CPU-bound busy loops (issue 14).
# usage: bench/ci_under_load.sh COMMIT DIR LOG [REPO]
#   clones REPO (default: this repository) at COMMIT into DIR, starts two `while True: pass`
#   loops, runs .ci/run three times (stops at the first failure), writes each run's output to
#   LOG.1..3 and one line per run (rc, seconds, start, load) to LOG.summary.
set -u
commit=$1; dir=$2; log=$3; repo=${4:-$(git -C "$(dirname "$0")" rev-parse --show-toplevel)}
rm -rf "$dir" && git clone -q "$repo" "$dir" && cd "$dir" && git checkout -q "$commit"
busy=()
for i in 1 2; do python3 -c 'while True: pass' & busy+=($!); done
for run in 1 2 3; do
  start=$(date +%s)
  CI=true bash .ci/run > "$log.$run" 2>&1
  rc=$?
  echo "rc=$rc seconds=$(( $(date +%s) - start )) commit=$commit start=$(date -u -d @$start +%H:%M:%S) load=$(cut -d' ' -f1-3 /proc/loadavg)" >> "$log.summary"
  [ $rc -ne 0 ] && break
done
kill "${busy[@]}"
