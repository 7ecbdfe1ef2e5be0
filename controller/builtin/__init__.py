"""The registered controllers, each named by an alias in :data:`controller.base.REGISTRY`.

- :mod:`~controller.builtin.paper_system`: ``fnn_flc`` (:class:`FnnFlc`, the trained network) and
  ``flc`` (:class:`Flc`, the untrained one: the rule table), the paper's cooperative system
- :mod:`~controller.builtin.dwa`: ``dwa``, the dynamic window approach baseline
- :mod:`~controller.builtin.pure_pursuit`: ``pure_pursuit``, pure pursuit, which slows down for obstacles
  but does not steer round them
"""
