"""python with_lowering.py rolled|unrolled SCRIPT ARGS...: SCRIPT with threefry lowered so on the CPU."""

import runpy
import sys

mode, script, *rest = sys.argv[1:]
if mode == "unrolled":
    from jax._src.interpreters import mlir
    from jax._src.random import threefry2x32

    mlir.register_lowering(
        threefry2x32.threefry2x32_p, threefry2x32._threefry2x32_lowering_rule, platform="cpu", inline=False
    )
sys.argv = [script, *rest]
runpy.run_path(script, run_name="__main__")
