"""``python -m mag``: the command line, as the ``mag`` script (:func:`mag.cli.main`)."""

from mag.cli import main

main()
