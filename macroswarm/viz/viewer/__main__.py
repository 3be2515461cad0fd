"""``python -m macroswarm.viz.viewer RUN_DIR ...``: the ``view`` command on its own."""

import argparse
import sys

from .cli import configure, main

parser = argparse.ArgumentParser(
    prog="macroswarm view",
    description="Serve a viewer for a finished run, or write one self-contained HTML file.",
)
configure(parser)
sys.exit(main(parser.parse_args()))
