"""A discrete action sequencer (Fig. 3-B): steps from a script or stdin, sent to RADIC.

* :mod:`components.sequencer.script` — the step language and its parser.
* :mod:`components.sequencer.core` — which steps were sent and what RADIC said.
* :mod:`components.sequencer.node` — the process (``python -m components.sequencer``).
"""
