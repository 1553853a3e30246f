#!/bin/bash
# After bench2.sh: the 24-run probe with synchronous CPU dispatch (as the CLI, benchmarks and tests run), and the M = 4 pair.
cd /work/main; M=benchmarks/measured/2026-12-24-amd-epyc-zen5-session40; P=.venv/bin/python
while [ ! -f $M/bench2.status ]; do sleep 5; done
for i in 1 2; do
  echo "# round $i, JAX_CPU_ENABLE_ASYNC_DISPATCH=false probe --envs 4 --runs 24 --updates 400 (timeout 150 s)" >> $M/probe.log
  JAX_CPU_ENABLE_ASYNC_DISPATCH=false timeout 150 $P ../shared/bench/probe.py --envs 4 --runs 24 --updates 400 >> $M/probe.log 2>&1
  echo "# rc $?" >> $M/probe.log
  $P benchmarks/throughput.py --scenario bandit --envs 4 --runs 24 --updates 400 --eval-every 400 >> $M/bandit-m4-24runs.jsonl 2>>$M/bandit-m4-24runs.err
done
echo done > $M/bench3.status
