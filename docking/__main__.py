"""``python -m docking``: the same as the ``docking`` console script."""

from docking.cli import main

main()
