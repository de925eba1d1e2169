"""``python -m balsi`` runs the command line."""

import sys

from .cli.main import main

__all__: list[str] = []  # a script: nothing to import

sys.exit(main())
