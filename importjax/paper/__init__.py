"""The paper's experiments as data (presets) and `importjax reproduce`, which runs them."""
