import os

import jax

from importjax.execution import configure_cpu_runtime

configure_cpu_runtime()  # as the CLI runs programs
# Many tests compile the same programs; a persistent cache shared by the xdist workers compiles each once.
jax.config.update("jax_compilation_cache_dir", "/tmp/importjax-test-jax-cache")
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

# Notebooks run under pytest (nbmake) at a tiny budget; their kernels inherit this.
os.environ.setdefault("IMPORTJAX_NOTEBOOK_STEPS", "20000")
