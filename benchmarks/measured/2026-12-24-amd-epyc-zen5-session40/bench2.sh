#!/bin/bash
# After bench.sh: every program of the four paper presets, compile timed; a second round of the 256-episode pair.
cd /work/main; M=benchmarks/measured/2026-12-24-amd-epyc-zen5-session40; P=.venv/bin/python
while [ ! -f $M/bench.status ]; do sleep 5; done
for t in table1 table2 table3 table4; do
  $P benchmarks/compile_times.py --preset $t > $M/compile-times-$t.jsonl 2>>$M/compile-times.err
done
echo "# round 2 probe --envs 256 --runs 4 --updates 200" >> $M/probe.log
timeout 240 $P ../shared/bench/probe.py --envs 256 --runs 4 --updates 200 >> $M/probe.log 2>&1
$P benchmarks/throughput.py --scenario bandit --envs 256 --updates 200 --runs 4 >> $M/bandit-256.jsonl 2>>$M/bandit-256.err
echo done > $M/bench2.status
