"""The README's Maze3d frames: the start view of scenarios A and B, at 128 × 96 and at the training
default 32 × 24.

    python -m experiments.maze3d_frames   # writes docs/maze3d-{A,B}{,-32x24}.png
"""

from pathlib import Path

import jax

import envs_jax

DOCS = Path(__file__).resolve().parent.parent / "docs"


def main() -> None:
    for scenario in ("A", "B"):
        for width, height, scale, suffix in ((128, 96, 2, ""), (32, 24, 8, "-32x24")):
            env, params = envs_jax.make("maze3d", scenario=scenario, width=width, height=height)
            obs, _ = env.reset(jax.random.PRNGKey(0), params)
            print(envs_jax.save_frame(DOCS / f"maze3d-{scenario}{suffix}.png", obs, scale=scale))


if __name__ == "__main__":
    main()
