"""The deliberative layer (§4.4, in the role of ThoughtTreasure): ``astar`` (8-connected A*),
``core`` (:class:`~components.planner.core.GridPlanner`: map, places, typed errors),
``node`` (``python -m components.planner``, and its ``goto`` subcommand)."""
