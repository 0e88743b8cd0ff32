"""``python -m vehcan``: the same as the ``vehcan`` command."""
import sys

from .cli import main

sys.exit(main())
