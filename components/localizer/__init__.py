"""Monte Carlo localizer as a component of its own (issue 13): the baseline's filter, run
AMCL-style, publishing a map-frame pose for RADIC's update_state.

* :mod:`~components.localizer.core`: the pure core (odometry, filter runs on motion).
* :mod:`~components.localizer.node`: the process (``python -m components.localizer``).
"""
