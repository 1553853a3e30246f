#!/usr/bin/env bash
# Reproduce XLA CPU's intermittent wedge: run the lean probe (24 vmapped runs of 4 envs) TRIES times
# under a timeout, with XLA_FLAGS as given, and count the runs that hung (timeout) or failed.
#
#     bash benchmarks/wedge.sh TRIES TIMEOUT_S [XLA_FLAGS]
# prints one line per try (seconds, exit status) and a summary line.
set -u
tries=${1:-20}
limit=${2:-300}
flags=${3:-}
probe=$(dirname "$0")/../../shared/bench/probe.py
hung=0 failed=0
for i in $(seq "$tries"); do
  start=$(date +%s)
  XLA_FLAGS="$flags" timeout "$limit" python "$probe" --envs 4 --runs 24 --updates 400 >/dev/null 2>&1
  rc=$?
  echo "try $i: rc $rc, $(($(date +%s) - start)) s"
  if [ "$rc" -eq 124 ]; then hung=$((hung + 1)); elif [ "$rc" -ne 0 ]; then failed=$((failed + 1)); fi
done
echo "XLA_FLAGS='$flags': $hung of $tries hung (timeout ${limit} s), $failed failed"
