"""The `importjax` command."""
