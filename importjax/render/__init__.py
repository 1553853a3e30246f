"""Drawings of episodes, one module per kind of picture; `importjax.io.render` writes them to files."""
