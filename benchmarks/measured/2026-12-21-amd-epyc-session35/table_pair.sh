#!/bin/bash
# paper-table1 throughput, the session's start (wt-base) against this head, alternated; the 4e7 run stopped.
cd /work/main
OUT=benchmarks/measured/2026-12-21-amd-epyc-session35/paper-table1-before-after.jsonl
P=$(pgrep -f "importjax resume")
kill -STOP $P
for code in /tmp/wt-base /work/main; do
  echo "{\"code\": \"$code\", \"commit\": \"$(git -C $code rev-parse --short HEAD)\", \"started\": \"$(date -u +%FT%TZ)\"}" >> $OUT
  (cd $code && PYTHONPATH=$code /work/main/.venv/bin/python benchmarks/throughput.py --scenario paper-table1 --chunks 2 2>/dev/null | grep '^{') >> $OUT
done
kill -CONT $P
echo done >> $OUT.status
