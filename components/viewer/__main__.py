"""``python -m components.viewer``: serve the run to Foxglove and record it (see node.py)."""

import sys

from components.viewer.node import cli

sys.exit(cli())
