"""``python -m mag.cli``: the command line."""

from mag.cli import main

main()
