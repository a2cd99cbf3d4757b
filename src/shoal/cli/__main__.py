"""``python -m shoal.cli``: the console script."""

from shoal.cli.entry import main

main()
