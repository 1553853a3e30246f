"""benchmarks/beta_sampler.py with `networks.log_gamma_sample` replaced by a variant (session 31).

python benchmarks/measured/2026-12-20-amd-epyc-session31/run_site.py [--rbg | --mean | --noloop]
"""

import runpy
import sys
from pathlib import Path

import sampler_variants

VARIANTS = {
    "--rbg": sampler_variants.rbg,
    "--noloop": sampler_variants.no_loop,
    "--mean": sampler_variants.mean,
}

if __name__ == "__main__":
    import importjax.networks

    for flag in [arg for arg in sys.argv[1:] if arg in VARIANTS]:
        sys.argv.remove(flag)
        importjax.networks.log_gamma_sample = VARIANTS[flag]
    script = Path(__file__).parents[2] / "beta_sampler.py"
    sys.argv[0] = str(script)
    runpy.run_path(str(script), run_name="__main__")
