"""The model of an exported plant FMU (``cosim fmu plant``), built with pythonfmu.

This file goes into the FMU's resources beside ``cosim_plant.json`` (the resolved scenario and the
seed); it runs cosim's lock-step plant (:class:`plant.lockstep.LockstepPlant`, the code ``cosim run``
runs) in the Python hosting the FMU, which must have cosim installed. Initialisation builds the
world and gives the observation of step 0; each ``doStep(t_k, dt)`` applies ``v_cmd``, ``w_cmd``
over one period and gives step k + 1. The step size is the scenario's ``dt`` (the DefaultExperiment's
stepSize); any other is an Error naming it. Outputs: the observation under the FMU convention
(``x`` ... ``range[N-1]``), ``collision``, ``done``, ``outcome`` (0 running, 1 reached, 2 collision,
3 timeout, 4 aborted), ``k``, the ground truth ``truth_x``, ``truth_y``, ``truth_theta`` and the
String ``task_json``, the task a controller FMU is given.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

CONFIG = "cosim_plant.json"
OBSERVED = ("x", "y", "theta", "v", "w", "d", "theta_e", "goal_distance")
OUTCOMES = ("running", "reached", "collision", "timeout", "aborted")


def _cosim():
    try:
        from bus_schemas import Command
        from bus_schemas.geometry import tracking_error
        from bus_schemas.scenario import Scenario
        from controller.fmu import task_to_json
        from plant.lockstep import LockstepPlant
    except ImportError as err:
        raise RuntimeError(f"this FMU runs cosim's plant and needs a Python with cosim installed "
                           f"(pip install cosim-pathtrack); the Python hosting it cannot import it: {err}") from None
    return Command, tracking_error, Scenario, task_to_json, LockstepPlant


class CosimPlant(Fmi2Slave):
    author = "cosim"
    description = "cosim's differential-drive robot plant in pybullet (docs/protocol.md, the plant FMU)"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        cfg = json.loads((Path(self.resources) / CONFIG).read_text())
        self.modelName = cfg["model_name"]
        self.cosim = _cosim()
        self.scenario = self.cosim[2].from_dict(cfg["scenario"])
        self.seed, self.run_id = int(cfg["seed"]), cfg.get("run_id", "fmu")
        self.dt = self.scenario.sim.control_dt_s
        self.rays = self.scenario.sensor.rays
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=self.scenario.sim.time_limit_s,
                                                    step_size=self.dt)
        self.plant = None
        self.v_cmd = self.w_cmd = 0.0
        self.out = {n: 0.0 for n in (*OBSERVED, "truth_x", "truth_y", "truth_theta")}
        self.ranges = [0.0] * self.rays
        self.collision = self.done = False
        self.outcome = self.k = 0
        self.task_json = ""
        self._register()

    def _register(self) -> None:
        for n in ("v_cmd", "w_cmd"):
            self.register_variable(Real(n, causality=Fmi2Causality.input))
        exact = {"causality": Fmi2Causality.output, "variability": Fmi2Variability.discrete,
                 "initial": Fmi2Initial.exact}
        for n in self.out:
            self.register_variable(Real(n, getter=lambda n=n: self.out[n], **exact))
        for i in range(self.rays):
            self.register_variable(Real(f"range[{i}]", getter=lambda i=i: self.ranges[i], **exact))
        self.register_variable(Boolean("collision", **exact))
        self.register_variable(Boolean("done", **exact))
        self.register_variable(Integer("outcome", **exact))
        self.register_variable(Integer("k", **exact))
        self.register_variable(String("task_json", **exact))

    def exit_initialization_mode(self) -> None:
        LockstepPlant, task_to_json = self.cosim[4], self.cosim[3]
        if self.plant is None:
            self.plant = LockstepPlant(self.run_id)
        obs = self.plant.reset(self.scenario, self.seed)
        self.task = self.plant.task
        self.task_json = task_to_json(self.task)
        self.points = np.asarray(self.task.path, dtype=float)
        self._show(self.plant.first, obs)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not math.isclose(step_size, self.dt, rel_tol=1e-12, abs_tol=0.0):
            self.log(f"step size {step_size!r} s: this plant FMU steps by its scenario's dt = {self.dt!r} s only "
                     "(the DefaultExperiment's stepSize)", Fmi2Status.error, "logStatusError")
            return False
        if self.done:
            return True
        plant = self.plant
        if not math.isclose(current_time, plant.k * self.dt, rel_tol=1e-9, abs_tol=1e-9):
            raise RuntimeError(f"doStep at t = {current_time!r} s, while the plant is at step {plant.k} "
                               f"(t = {plant.k * self.dt!r} s)")
        Command = self.cosim[0]
        cmd = Command(run_id=self.run_id, episode=0, k=plant.k, v_mps=float(self.v_cmd), w_radps=float(self.w_cmd),
                      behaviour="track")
        step = plant.step(cmd)
        self._show(step, step.obs)
        return True

    def _show(self, step, obs) -> None:
        rec = step.record
        self.k = rec.k
        self.out.update(truth_x=rec.x_m, truth_y=rec.y_m, truth_theta=rec.theta_rad)
        self.collision = bool(rec.collision)
        if step.end is not None:
            self.done, self.outcome = True, OUTCOMES.index(step.end.outcome)
            return
        tracking_error = self.cosim[1]
        d, theta_e, _ = tracking_error(self.points, obs.x_m, obs.y_m, obs.theta_rad)
        gx, gy = self.task.path[-1]
        self.out.update(x=obs.x_m, y=obs.y_m, theta=obs.theta_rad, v=obs.v_mps, w=obs.w_radps, d=d, theta_e=theta_e,
                        goal_distance=math.hypot(gx - obs.x_m, gy - obs.y_m))
        self.ranges[:len(obs.ranges_m)] = obs.ranges_m

    def terminate(self) -> None:
        if self.plant is not None:
            self.plant.close()
            self.plant = None
