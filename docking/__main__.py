"""``python -m docking``: the same as the ``docking`` console script."""

from docking.io.cli import main

main()
