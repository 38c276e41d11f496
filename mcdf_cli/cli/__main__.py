"""``python -m mcdf.cli``: the same as the ``mcdf`` command."""

from mcdf.cli import main

main()
