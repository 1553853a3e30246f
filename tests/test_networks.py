"""The pixel encoder's convolutions as patches: the same function, parameters and gradients as XLA's."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from importjax.networks.layers import conv_as_patches
from importjax.networks.modules import PixelEncoder

NHWC = ("NHWC", "HWIO", "NHWC")


@pytest.mark.parametrize(
    "image_shape, kernel, stride, padding",
    [
        ((3, 24, 32, 4), 5, 2, "SAME"),  # the encoder's three layers at 32 × 24
        ((3, 12, 16, 32), 5, 2, "SAME"),
        ((3, 6, 8, 32), 4, 2, "SAME"),
        ((2, 7, 9, 3), 3, 1, "VALID"),  # odd sizes, stride 1
        ((2, 9, 7, 2), 4, 3, ((1, 2), (0, 1))),  # explicit, asymmetric padding
    ],
)
def test_conv_as_patches_is_xlas_convolution_in_value_and_gradient(image_shape, kernel, stride, padding):
    image = jax.random.normal(jax.random.PRNGKey(0), image_shape)
    weights = jax.random.normal(jax.random.PRNGKey(1), (kernel, kernel, image_shape[-1], 8))
    direction = jax.random.normal(
        jax.random.PRNGKey(2), conv_as_patches(image, weights, (stride,) * 2, padding).shape
    )

    def xla(x, w):
        return jax.lax.conv_general_dilated(x, w, (stride,) * 2, padding, dimension_numbers=NHWC)

    def ours(x, w):
        return conv_as_patches(x, w, (stride,) * 2, padding)

    np.testing.assert_allclose(ours(image, weights), xla(image, weights), rtol=1e-5, atol=1e-4)
    grads = [
        jax.grad(lambda x, w, f=f: (f(x, w) * direction).sum(), argnums=(0, 1))(image, weights)
        for f in (ours, xla)
    ]
    for ours_grad, xla_grad in zip(*grads, strict=True):
        np.testing.assert_allclose(ours_grad, xla_grad, rtol=1e-5, atol=1e-3)


def test_conv_as_patches_refuses_what_it_does_not_compute():
    image, weights = jnp.zeros((1, 8, 8, 2)), jnp.zeros((3, 3, 2, 4))
    with pytest.raises(ValueError, match="undilated, ungrouped 2-D"):
        conv_as_patches(image, weights, (1, 1), "SAME", rhs_dilation=(2, 2))


def test_the_pixel_encoder_keeps_flaxs_parameters_and_function():
    frames = jax.random.uniform(jax.random.PRNGKey(3), (5, 24, 32, 4))
    ours, xla = PixelEncoder(16, "patches"), PixelEncoder(16, "xla")
    params = ours.init(jax.random.PRNGKey(4), frames)
    reference = xla.init(jax.random.PRNGKey(4), frames)
    assert jax.tree.structure(params) == jax.tree.structure(reference)  # checkpoints stay readable
    jax.tree.map(np.testing.assert_array_equal, params, reference)  # and the initialisation the same
    np.testing.assert_allclose(ours.apply(params, frames), xla.apply(params, frames), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("kind", ["Beta", "Normal", "Bernoulli", "Categorical"])
def test_a_belief_sample_from_randoms_drawn_ahead_is_distraxs_sample_bit_for_bit(kind):
    """A rollout draws every step's belief randoms before its loop (`belief_noise`); the sample they
    give (`belief_sample`) is the belief distribution's own sample from the same key."""
    from importjax.networks.beliefs import belief_distribution, belief_noise, belief_sample

    raw = 3.0 * jax.random.normal(jax.random.PRNGKey(1), (50, 8 if kind in ("Beta", "Normal") else 4))
    for seed in range(3):
        key = jax.random.PRNGKey(seed)
        expected = belief_distribution(kind, raw).sample(seed=key)
        got = jax.jit(lambda k: belief_sample(kind, raw, belief_noise(kind, k, (50,), 4)))(key)
        assert got.dtype == expected.dtype
        np.testing.assert_array_equal(
            got, jax.jit(lambda k: belief_distribution(kind, raw).sample(seed=k))(key)
        )
        np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-6)  # eager rounding
