#!/bin/bash
# cold compile of a few heavy tests, with and without a test-only XLA flag; alternate
cd /work/main
TESTS="tests/test_gradients.py::test_replayed_rollouts_give_the_rollouts_own_losses_and_gradients tests/test_envs_brax.py tests/test_training.py::test_summary_schema tests/test_cli.py::test_sweep_writes_every_file_of_the_run_directory"
for round in 1 2; do
 for flags in "" "--xla_cpu_use_fusion_emitters=false"; do
  rm -rf /tmp/importjax-test-jax-cache
  start=$(date +%s.%N)
  XLA_FLAGS="$flags" .venv/bin/python -m pytest -q -p no:cacheprovider $TESTS > /tmp/flagexp-$round-${#flags}.log 2>&1
  rc=$?
  end=$(date +%s.%N)
  echo "round $round flags='$flags' rc=$rc wall=$(echo "$end - $start" | bc)"
  tail -1 /tmp/flagexp-$round-${#flags}.log
 done
done
