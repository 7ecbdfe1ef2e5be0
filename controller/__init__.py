"""Controllers: the contract (:mod:`controller.base`), implementations, and the bus node."""

from __future__ import annotations

from controller.base import REGISTRY, Action, Controller, ControllerError, make

__all__ = ["REGISTRY", "Action", "Controller", "ControllerError", "make"]
