"""Layers XLA's CPU backend runs slowly inside a loop, written another way."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def conv_as_patches(
    lhs: jax.Array,
    rhs: jax.Array,
    window_strides: tuple[int, int],
    padding: str | tuple[tuple[int, int], ...],
    lhs_dilation: tuple[int, ...] | None = None,
    rhs_dilation: tuple[int, ...] | None = None,
    dimension_numbers: Any = None,
    feature_group_count: int = 1,
    precision: Any = None,
) -> jax.Array:
    """`lax.conv_general_dilated` for a 2-D NHWC × HWIO convolution, as strided slices and one product.

    Inside a `lax.scan` (a chunk scans its updates), XLA's CPU backend runs the gradient of a
    convolution about 40× slower than at the top level (jax-ml/jax#12868); slices, a concatenation and
    a dot have no such cliff (BENCHMARKS.md's findings). The same sums in another order: equal to
    float tolerance.
    """
    undilated = all(d == 1 for d in (*(lhs_dilation or ()), *(rhs_dilation or ())))
    if lhs.ndim != 4 or feature_group_count != 1 or not undilated:
        raise ValueError("conv_as_patches: only undilated, ungrouped 2-D convolutions")
    kernel_height, kernel_width, channels, features = rhs.shape
    if isinstance(padding, str):
        padding = jax.lax.padtype_to_pads(lhs.shape[1:3], rhs.shape[:2], window_strides, padding)
    x = jnp.pad(lhs, ((0, 0), *padding, (0, 0)))
    (stride_h, stride_w), (height, width) = window_strides, x.shape[1:3]
    out_height, out_width = (height - kernel_height) // stride_h + 1, (width - kernel_width) // stride_w + 1
    patches = jnp.concatenate(  # (N, out_h, out_w, kh · kw · C), ordered as the kernel's rows
        [
            x[
                :,
                i : i + stride_h * (out_height - 1) + 1 : stride_h,
                j : j + stride_w * (out_width - 1) + 1 : stride_w,
            ]
            for i in range(kernel_height)
            for j in range(kernel_width)
        ],
        -1,
    )
    return jnp.dot(patches, rhs.reshape(-1, features), precision=precision)
