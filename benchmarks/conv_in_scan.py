"""The pixel encoder's gradient inside `lax.scan` against the same work as separate calls, for XLA's own
convolution and for `conv_as_patches`.

    python benchmarks/conv_in_scan.py [--frames 676] [--updates 5]

Each variant takes `--updates` gradient steps of `PixelEncoder` (appendix B.2, 32 × 24 × 4 frames) on
`--frames` frames: once as one jitted `lax.scan` (how a training chunk runs its updates), once as
separate jitted calls. Compile apart; one JSON line per variant.
"""

from __future__ import annotations

import argparse
import json
import time

import flax.linen as nn
import jax

from importjax.networks import PixelEncoder


def timed(function, *args) -> float:
    jax.block_until_ready(function(*args))  # compile and warm up
    started = time.perf_counter()
    jax.block_until_ready(function(*args))
    return time.perf_counter() - started


def measure(name: str, encoder: nn.Module, frames: jax.Array, updates: int) -> dict:
    params = encoder.init(jax.random.PRNGKey(1), frames[:1])
    gradient = jax.grad(lambda params: encoder.apply(params, frames).sum())

    def update(params, _=None):
        return jax.tree.map(lambda p, g: p - 1e-3 * g, params, gradient(params)), None

    scanned = jax.jit(lambda params: jax.lax.scan(update, params, None, length=updates)[0])
    one = jax.jit(lambda params: update(params)[0])

    def separate(params):
        for _ in range(updates):
            params = one(params)
        return params

    return {
        "convolution": name,
        "frames": frames.shape[0],
        "updates": updates,
        "scan_s": round(timed(scanned, params), 3),
        "separate_calls_s": round(timed(separate, params), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=676)
    parser.add_argument("--updates", type=int, default=5)
    args = parser.parse_args()
    frames = jax.random.uniform(jax.random.PRNGKey(0), (args.frames, 24, 32, 4))
    variants = (
        ("lax.conv_general_dilated", PixelEncoder(64, jax.lax.conv_general_dilated)),
        ("conv_as_patches", PixelEncoder(64)),
    )
    for name, encoder in variants:
        print(json.dumps(measure(name, encoder, frames, args.updates)), flush=True)


if __name__ == "__main__":
    main()
