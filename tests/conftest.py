import os

# Many tests compile the same programs; a persistent cache shared by the xdist workers and the processes
# that tests start (notebooks, process groups) compiles each once. The CLI keeps it, and leaves the
# user's ~/.cache/importjax alone.
CACHE = {
    "compilation_cache_dir": "/tmp/importjax-test-jax-cache",
    "persistent_cache_min_compile_time_secs": 0.0,
    "persistent_cache_min_entry_size_bytes": 0,
}
os.environ.update({f"JAX_{name.upper()}": str(value) for name, value in CACHE.items()})
# Compiling is most of the suite's time with an empty cache. XLA's older CPU emitters compile it ~30 %
# faster and run slower, the right trade for tiny test programs; the semantics are XLA's either way.
TEST_XLA_FLAGS = "--xla_cpu_use_fusion_emitters=false"
os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {TEST_XLA_FLAGS}".strip()

import jax  # noqa: E402

from importjax.sweeps.backend import configure_cpu_runtime  # noqa: E402

configure_cpu_runtime()  # as the CLI runs programs
for name, value in CACHE.items():  # also where something imported jax before the environment was set
    jax.config.update(f"jax_{name}", value)

# Notebooks run under pytest (nbmake) at a tiny budget; their kernels inherit this.
os.environ.setdefault("IMPORTJAX_NOTEBOOK_STEPS", "20000")
