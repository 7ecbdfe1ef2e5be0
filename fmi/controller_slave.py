"""The model of an exported controller FMU (``cosim fmu controller``), built with pythonfmu.

This file goes into the FMU's resources beside ``cosim_fmu.json`` (the controller's name, options
and ray count); it runs in the Python that hosts the FMU, which must have cosim installed. The
variables follow docs/protocol.md's FMU convention: the inputs ``x`` ... ``range[N-1]``, the
String parameter ``task_json`` (read at the end of initialisation: the controller is reset with
it), the outputs ``v_cmd``, ``w_cmd`` and ``behaviour`` (the index in cosim's behaviours).
"""

from __future__ import annotations

import json
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String

CONFIG = "cosim_fmu.json"
INPUTS = ("x", "y", "theta", "v", "w", "d", "theta_e", "goal_distance")


def _cosim():
    """cosim's controller factory and messages, or one line saying this Python lacks cosim."""
    try:
        from bus_schemas import Observation
        from bus_schemas.messages import BEHAVIOURS
        from controller.base import make
        from controller.fmu import task_from_json
    except ImportError as err:
        raise RuntimeError(f"this FMU runs a cosim controller and needs a Python with cosim installed "
                           f"(pip install cosim-pathtrack); the Python hosting it cannot import it: {err}") from None
    return make, Observation, BEHAVIOURS, task_from_json


class CosimController(Fmi2Slave):
    author = "cosim"
    description = "A cosim path-tracking controller (docs/protocol.md, FMU controllers)"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        cfg = json.loads((Path(self.resources) / CONFIG).read_text())
        self.modelName = cfg["model_name"]
        self.name, self.options, self.rays = cfg["controller"], cfg["options"], int(cfg["rays"])
        make, self._Observation, self._behaviours, self._task_from_json = _cosim()
        self.controller = make(self.name, self.options)
        self.values = {n: 0.0 for n in INPUTS}
        self.ranges = [0.0] * self.rays
        self.task_json, self.task = "", None
        self.v_cmd, self.w_cmd, self.behaviour = 0.0, 0.0, 0
        for n in INPUTS:
            self.register_variable(Real(n, causality=Fmi2Causality.input, getter=lambda n=n: self.values[n],
                                        setter=lambda x, n=n: self.values.__setitem__(n, x)))
        for i in range(self.rays):
            self.register_variable(Real(f"range[{i}]", causality=Fmi2Causality.input,
                                        getter=lambda i=i: self.ranges[i],
                                        setter=lambda x, i=i: self.ranges.__setitem__(i, x)))
        self.register_variable(String("task_json", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed))
        for n in ("v_cmd", "w_cmd"):
            self.register_variable(Real(n, causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                        initial=Fmi2Initial.exact))
        self.register_variable(Integer("behaviour", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact))

    def exit_initialization_mode(self) -> None:
        if not self.task_json:
            raise RuntimeError("the parameter task_json is empty: set it to the task message as JSON")
        self.task = self._task_from_json(self.task_json)
        if len(self.task.ray_angles_rad) > self.rays:
            raise RuntimeError(f"the task has {len(self.task.ray_angles_rad)} rays, this FMU was exported for "
                               f"{self.rays} (cosim fmu controller --rays)")
        self.controller.reset(self.task)

    def do_step(self, current_time: float, step_size: float) -> bool:
        task, v = self.task, self.values
        n = len(task.ray_angles_rad)
        obs = self._Observation(
            run_id=task.run_id, episode=task.episode, k=round(current_time / task.dt_s), t_s=current_time,
            x_m=v["x"], y_m=v["y"], theta_rad=v["theta"], v_mps=v["v"], w_radps=v["w"],
            ranges_m=tuple(self.ranges[:n]), ray_angles_rad=task.ray_angles_rad,
        )
        action = self.controller.act(obs)
        self.v_cmd, self.w_cmd = float(action.v_mps), float(action.w_radps)
        self.behaviour = self._behaviours.index(action.behaviour)
        return True
