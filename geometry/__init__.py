"""Plane geometry shared by the simulator, the layers, RADIC and the baseline.

A neutral package below all the others: it imports nothing of this project, no
middleware (zenoh, msgpack) and reads no clock; plain Python and numpy. Frames follow
REP-103 (x forward, y left, angles counter-clockwise); lengths in metres, angles in
radians.

Modules
-------
* ``geometry.angles``: :func:`~geometry.angles.wrap_angle`, an angle to [-pi, pi).
* ``geometry.free_space``: how far a disc can drive among obstacle points, straight
  ahead (:func:`~geometry.free_space.forward_free_distance`) and along an arc
  (:func:`~geometry.free_space.arc_free_distance`).
* ``geometry.odometry``: differential-drive dead reckoning, one step
  (:func:`~geometry.odometry.diff_drive_step`) and the encoder scale
  (:func:`~geometry.odometry.metres_per_count`).
* ``geometry.grid``: cell maths of a regular grid,
  :func:`~geometry.grid.world_to_cell` and :func:`~geometry.grid.cell_to_world`.
"""
