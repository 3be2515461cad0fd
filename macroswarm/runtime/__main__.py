"""``python -m macroswarm.runtime device|swarm-local ...`` (the same as ``macroswarm ...``)."""

import sys

from .cli import run

sys.exit(run())
