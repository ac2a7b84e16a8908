"""``python -m components.sequencer``: the discrete action sequencer (node.py)."""

import sys

from components.sequencer.node import cli

sys.exit(cli())
