"""``python -m drivable``: the same as the ``drivable`` command."""

from .cli import main

main()
