#!/bin/bash
# The README's first quickstart command on a clean clone, in a fresh venv; install and sweep timed apart.
D=$(mktemp -d); git clone -q /work/main $D/c; cd $D/c; git log --oneline -1
s=$(date +%s.%N); python3 -m venv .venv && . .venv/bin/activate && pip install -q -e . > /dev/null 2>&1; e=$(date +%s.%N)
echo "install: $(echo "$e - $s" | bc) s"
export JAX_COMPILATION_CACHE_DIR=$D/xla-cache; s=$(date +%s.%N); importjax sweep --out runs/quickstart 2>&1 | tr '\r' '\n' | grep -v "%|" ; e=$(date +%s.%N)
echo "sweep (empty compilation cache): $(echo "$e - $s" | bc) s"
rm -rf runs/quickstart2; s=$(date +%s.%N); importjax sweep --out runs/quickstart2 2>&1 | tail -1; e=$(date +%s.%N)
echo "sweep again (warm cache): $(echo "$e - $s" | bc) s"
