"""``python -m components.localizer``: run the localizer node (see node.py)."""

import sys

from components.localizer.node import cli

sys.exit(cli())
