#!/bin/bash
# Session 40's benchmarks on a new 2-core machine (AMD EPYC, CPU family 26), alone on the cores.
# The 24-run probe rounds were edited between tries (rounds 1-2 as plain `timeout 240`, round 3 with the Eigen flag, then none): probe.log tells what ran.
cd /work/main; M=benchmarks/measured/2026-12-24-amd-epyc-zen5-session40; P=.venv/bin/python
git rev-parse --short HEAD > $M/commit.txt
for i in; do
  echo "# round $i probe --envs 4 --runs 24 --updates 400" >> $M/probe.log
  XLA_FLAGS=--xla_cpu_multi_thread_eigen=false timeout 240 $P ../shared/bench/probe.py --envs 4 --runs 24 --updates 400 >> $M/probe.log 2>&1
done
echo "# probe --envs 256 --runs 4 --updates 200" >> $M/probe.log
timeout 240 $P ../shared/bench/probe.py --envs 256 --runs 4 --updates 200 >> $M/probe.log 2>&1
$P benchmarks/throughput.py --scenario bandit --envs 256 --updates 200 --runs 4 > $M/bandit-256.jsonl 2>$M/bandit-256.err
$P benchmarks/compile_times.py --preset table1 --settings 1 > $M/compile-times-table1-k5.jsonl 2>$M/compile-times.err
$P benchmarks/compile_times.py --preset table1 --settings 1 --methods ts import >> $M/compile-times-table1-k5.jsonl 2>>$M/compile-times.err
$P benchmarks/throughput.py --scenario paper-table1 --chunks 2 > $M/paper-table1.jsonl 2>$M/paper-table1.err
echo done > $M/bench.status
