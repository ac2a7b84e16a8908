"""``python -m radic.sequencer``: RADIC with the sequencer adapter (:mod:`radic.sequencer.node`)."""

import sys

from radic.sequencer.node import cli

sys.exit(cli())
