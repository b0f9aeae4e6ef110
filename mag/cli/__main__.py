"""``python -m mag.cli``: the command line."""

from mag.cli.commands import main

main()
