"""RADIC (Kramer & Scheutz): integrating reactive and deliberative layers.

Modules:

* :mod:`radic.core` — updateRADIC (Fig. 2): goal memory M, blocking goals B_G, goal
  conditions C_G, goal strategies (G-strat) and the five-function :class:`Adapter`.
* :mod:`radic.checkpoint` — the checkpoint a restarted mediator resumes from.
* :mod:`radic.dead_reckoning` — §4.3.1 dead reckoning from encoder ticks.
* :mod:`radic.floating` — §4.3.3 floating points.
* :mod:`radic.navigation` — the navigation adapter (§4.1, §4.3) and
  :class:`~radic.navigation.NavigationRadic`, the pure navigator the node wraps.
* :mod:`radic.virtual_sensors` — compass and §5.4 field detector on the same core.
* :mod:`radic.node` — the mediator process (``python -m radic``).
"""
