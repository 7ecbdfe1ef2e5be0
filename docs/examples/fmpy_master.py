"""An FMPy master co-simulating cosim's plant FMU with a controller FMU, in the lock-step's order.

    cosim fmu plant --scenario straight --seed 0 -o plant.fmu
    cosim fmu controller pure_pursuit -o controller.fmu
    python docs/examples/fmpy_master.py plant.fmu controller.fmu

Per step k: the plant's outputs of step k, the controller's inputs from them, its doStep(t_k, dt),
its outputs, the plant's inputs from them and its doStep to k + 1. The controller gets the task as
the plant gives it (the String task_json). This is ``cosim run``'s order (not a Jacobi container,
which delays each command by one step), so the steps, outcome and poses are those of ``cosim run``
of the same scenario, seed and controller. Prints one JSON line: steps, outcome and the true poses.
"""

from __future__ import annotations

import json
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

OUTCOMES = ("running", "reached", "collision", "timeout", "aborted")
OBSERVED = ("x", "y", "theta", "v", "w", "d", "theta_e", "goal_distance")


def load(path: str, name: str):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    return fmu, md, {v.name: v.valueReference for v in md.modelVariables}


def co_simulate(plant_path: str, controller_path: str) -> dict:
    plant, plant_md, p = load(plant_path, "plant")
    ctrl, _, c = load(controller_path, "controller")
    dt = float(plant_md.defaultExperiment.stepSize)
    plant.enterInitializationMode()
    plant.exitInitializationMode()
    task_json = plant.getString([p["task_json"]])[0].decode("utf-8")  # the task of the world just built
    ctrl.setString([c["task_json"]], [task_json])
    ctrl.enterInitializationMode()
    ctrl.exitInitializationMode()
    rays = sum(1 for name in p if name.startswith("range["))
    inputs = [n for n in (*OBSERVED, *(f"range[{i}]" for i in range(rays))) if n in c]
    poses, k = [], 0
    while True:
        truth = plant.getReal([p["truth_x"], p["truth_y"], p["truth_theta"]])
        poses.append(truth)
        if plant.getBoolean([p["done"]])[0]:
            break
        t = k * dt
        ctrl.setReal([c[n] for n in inputs], plant.getReal([p[n] for n in inputs]))
        ctrl.doStep(t, dt)
        plant.setReal([p["v_cmd"], p["w_cmd"]], ctrl.getReal([c["v_cmd"], c["w_cmd"]]))
        plant.doStep(t, dt)
        k += 1
    result = {"steps": plant.getInteger([p["k"]])[0], "outcome": OUTCOMES[plant.getInteger([p["outcome"]])[0]],
              "poses": poses}
    for fmu in (ctrl, plant):
        fmu.terminate()
        fmu.freeInstance()
    return result


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: fmpy_master.py PLANT.fmu CONTROLLER.fmu")
    print(json.dumps(co_simulate(sys.argv[1], sys.argv[2])))
