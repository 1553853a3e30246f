"""Threefry words per second by PRNG implementation: python threefry_words.py rolled|unrolled."""

import sys
import time

import jax

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
if "unrolled" in sys.argv:
    from jax._src.interpreters import mlir
    from jax._src.random import threefry2x32

    mlir.register_lowering(
        threefry2x32.threefry2x32_p, threefry2x32._threefry2x32_lowering_rule, platform="cpu", inline=False
    )
opts = ExecutionPolicy.for_backend().jit_compiler_options


def t(f, *a, n=50):
    f = jax.jit(f, compiler_options=opts)
    jax.block_until_ready(f(*a))
    best = 1e9
    for _ in range(3):
        s = time.perf_counter()
        for _ in range(n):
            r = f(*a)
        jax.block_until_ready(r)
        best = min(best, (time.perf_counter() - s) / n)
    return round(best * 1e6)


N = 36000
for impl in ["threefry2x32", "threefry4x32", "philox4x32", "philox2x32"]:
    try:
        key = jax.random.key(0, impl=impl)
    except Exception as e:
        print(impl, "fails", e)
        continue
    keys = jax.random.split(key, 3)

    def site(k):
        def step(c, kk):
            return c + jax.random.uniform(kk, (N // 3,)).sum(), None

        return jax.lax.scan(step, 0.0, jax.random.split(k, 100))[0]

    print(
        sys.argv[1:],
        impl,
        "flat bits",
        t(lambda k: jax.random.bits(k, (N,)), key),
        "vmapped scan of 100 uniforms (ms)",
        t(jax.vmap(site), keys, n=5) / 1000,
        flush=True,
    )
