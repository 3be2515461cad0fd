"""``python -m macroswarm``: the ``macroswarm`` command."""

import sys

from .cli import main

sys.exit(main())
