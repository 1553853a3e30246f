"""An ablation of IMPORT: the shared policy head φ trained by π_μ alone (term A stops at φ).

    python -m experiments.head_ablation sweep --methods import-head-from-informed [SWEEP OPTIONS]
    python -m experiments.head_ablation experiments.maze_outcomes RUN_DIR

Registers the method `import-head-from-informed`, then runs importjax's CLI with the arguments given
(`sweep`, `resume`, `report`), or, where the first argument is a module, that module. The method is
IMPORT, except that π_H reads φ through a stop-gradient: term A trains the GRU and f_H but not φ, so φ
learns from π_μ's episodes only, as the oracle's does. It measures how much sharing φ with π_H slows
π_μ (REPRODUCTION.md, "IMPORT's π_μ learns slower than the oracle").
"""

from __future__ import annotations

import runpy
import sys

import jax

from importjax.cli.main import main
from importjax.systems.methods import METHODS
from importjax.systems.methods.import_ import Import


class ImportHeadFromInformed(Import):
    """IMPORT whose π_H uses φ without training it."""

    name = "import-head-from-informed"
    label = "IMPORT, φ from π_μ only"

    def history_policy(self, params):
        frozen_head = {**params, "policy_head": jax.lax.stop_gradient(params["policy_head"])}
        return super().history_policy(frozen_head)


METHODS[ImportHeadFromInformed.name] = ImportHeadFromInformed

if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1].startswith("experiments."):
        sys.argv = sys.argv[1:]
        runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
    else:
        main()
