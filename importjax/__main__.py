"""`python -m importjax`: the `importjax` command."""

from importjax.cli.entry import main

main()
