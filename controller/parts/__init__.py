"""The parts the registered controllers (:mod:`controller.builtin`) are built from; none is a controller.

- :mod:`~controller.parts.path_geometry`: signed distance, heading error, forward-only progress and
  target detection along the path
- :mod:`~controller.parts.tracking_fnn`: the path-tracking fuzzy neural network (its parameters,
  forward and backward pass, file format)
- :mod:`~controller.parts.ray_groups`: the ray groups and their predicted clearances, the inputs of
  the avoidance FLC
- :mod:`~controller.parts.avoidance_flc`: the obstacle-avoidance fuzzy logic controller (sets, rule
  table, inference, the latched turn)
- :mod:`~controller.parts.arbiter`: the priority arbiter between tracking and avoidance
- :mod:`~controller.parts.obstacle_tracker`: ray hits clustered into objects, tracked with velocities
- :mod:`~controller.parts.velocity_obstacle`: the velocity-obstacle filter of commands
- :mod:`~controller.parts.boundary_following`: stall detection and Bug2 boundary following
- :mod:`~controller.parts.corners`: the corners of the path, their speed cap and the switch to the next leg
"""
