"""RADIC as a discrete-continuous mapper between a sequencer and the reactive layer
(Fig. 3-B of Kramer & Scheutz).

* :mod:`radic.sequencer.core` — the sequencer adapter on the core (goto, face, wait,
  seek steps, each a goal with its own condition) and :class:`SequencerRadic`, the pure
  object the node wraps (it drives to points through the navigation RADIC).
* :mod:`radic.sequencer.search` — the seek step's search for the strongest transmission.
* :mod:`radic.sequencer.field` — a scenario's §5.4 field (points, strengths, falloff).
* :mod:`radic.sequencer.node` — the process (``python -m radic.sequencer``).
"""
