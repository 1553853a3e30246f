#!/bin/bash
# paper-table1 throughput with per-setting rows (this session's throughput.py) on b35e727's code (a worktree) and on
# this head's; the 4e7 run stopped (SIGSTOP) meanwhile.
cd /work/main
OUT=benchmarks/measured/2026-12-21-amd-epyc-session36/paper-table1-by-setting.jsonl
P=$(pgrep -f "importjax resume")
kill -STOP $P
for code in /tmp/wt-base /work/main; do
  echo "{\"code\": \"$code\", \"commit\": \"$(git -C $code rev-parse --short HEAD)\", \"started\": \"$(date -u +%FT%TZ)\"}" >> $OUT
  (cd $code && PYTHONPATH=$code /work/main/.venv/bin/python /work/main/benchmarks/throughput.py --scenario paper-table1 --chunks 2 2>/dev/null | grep '^{') >> $OUT
done
kill -CONT $P
echo done >> $OUT.status
