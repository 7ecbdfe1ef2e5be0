"""Controllers: the contract, the registered controllers, their parts, and the infrastructure.

- :mod:`controller.base`: the contract (``Controller``, ``Action``), the errors, the registry of
  aliases and ``make``
- :mod:`controller.builtin`: the registered controllers, one module each (``fnn_flc`` and ``flc`` in
  ``paper_system``, ``dwa``, ``pure_pursuit``)
- :mod:`controller.parts`: what they are built from (tracking FNN, avoidance FLC, arbiter, obstacle
  tracker, velocity-obstacle filter, boundary following, corners, path geometry); none is a controller
- ``controller/params/``: the shipped parameter files (the trained network)
- infrastructure: :mod:`controller.node` (the bus node, ``cosim-controller`` and ``python -m
  controller``), :mod:`controller.testing` (the conformance kit and its inputs),
  :mod:`controller.faults` (controllers that misbehave on purpose), :mod:`controller.kinematic`
  (the in-process kinematic model), :mod:`controller.train` (training the FNN)
"""

from __future__ import annotations

from controller.base import REGISTRY, Action, Controller, ControllerError, make

__all__ = ["REGISTRY", "Action", "Controller", "ControllerError", "make"]
