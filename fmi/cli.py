"""``cosim fmu``: export a controller or the plant as an FMU, and a run's observations as FMPy inputs.

    cosim fmu controller NAME -o FILE.fmu [--controller-options JSON] [--rays N]
    cosim fmu plant --scenario S --seed N [--dynamics D] -o plant.fmu
    cosim fmu inputs RUN_DIR -o inputs.csv        (and inputs.task.json beside it: the task_json parameter)
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from orchestrator.errors import CliError, LogError

INPUT_NAMES = ("x", "y", "theta", "v", "w", "d", "theta_e", "goal_distance")


def add_parser(subparsers) -> None:
    """The ``fmu`` command and its three subcommands, on ``cosim``'s subparsers."""
    from orchestrator.args import json_object, seed

    fmu = subparsers.add_parser("fmu", help="FMI: export a controller or the plant as an FMU; a run as FMU inputs")
    sub = fmu.add_subparsers(dest="fmu_command", required=True, metavar="WHAT")
    ctrl = sub.add_parser("controller", help="a registered or module:Class controller as an FMI 2.0 CS FMU")
    ctrl.add_argument("name", help="controller alias or 'package.module:Class'")
    ctrl.add_argument("-o", "--out", type=Path, required=True, metavar="FILE.fmu")
    ctrl.add_argument("--controller-options", type=json_object, default="{}", metavar="JSON")
    ctrl.add_argument("--rays", type=int, default=32, help="range inputs range[0..N-1] (default %(default)s)")
    ctrl.set_defaults(func=_controller)
    plant = sub.add_parser("plant", help="the plant of a scenario and seed as an FMI 2.0 CS FMU")
    plant.add_argument("--scenario", default="straight", help="built-in scenario or TOML file (default %(default)s)")
    plant.add_argument("--seed", type=seed, default=0)
    plant.add_argument("--dynamics", choices=("kinematic", "wheeled"), default=None)
    plant.add_argument("-o", "--out", type=Path, required=True, metavar="FILE.fmu")
    plant.set_defaults(func=_plant)
    inputs = sub.add_parser("inputs", help="a run.mcap's observations as an FMPy input file (CSV)")
    inputs.add_argument("run", type=Path, help="run directory or run.mcap")
    inputs.add_argument("-o", "--out", type=Path, required=True, metavar="FILE.csv")
    inputs.set_defaults(func=_inputs)


def _fmu_path(path: Path) -> Path:
    if path.suffix != ".fmu":
        raise CliError(f"-o {path}: an FMU's file name ends in .fmu")
    return path


def _controller(args: argparse.Namespace) -> int:
    from fmi.export import export_controller

    out = export_controller(args.name, _fmu_path(args.out), args.controller_options, rays=args.rays)
    print(f"-> {out}")
    return 0


def _plant(args: argparse.Namespace) -> int:
    from bus_schemas.scenario import ScenarioError, load
    from fmi.export import export_plant

    try:
        scenario = load(args.scenario)
        if args.dynamics is not None:
            scenario = scenario.with_overrides(robot={"dynamics": args.dynamics})
    except ScenarioError as err:
        raise CliError(str(err)) from err
    out = export_plant(scenario, args.seed, _fmu_path(args.out))
    print(f"-> {out}")
    return 0


def rows_from_log(log: Path) -> tuple[list[str], list[list[float]], str]:
    """The input names, one row per observation of the log's first episode (time first), and its task as JSON."""
    import numpy as np

    from bus_schemas import Observation, Task
    from bus_schemas.geometry import tracking_error
    from controller.fmu import task_to_json
    from orchestrator.record.inspect import load_log

    messages = load_log(log).messages
    task = next((m for m in messages if isinstance(m, Task)), None)
    if task is None:
        raise LogError(f"{log} holds no task message: no episode to convert")
    points, (gx, gy) = np.asarray(task.path, dtype=float), task.path[-1]
    names = [*INPUT_NAMES, *(f"range[{i}]" for i in range(len(task.ray_angles_rad)))]
    rows = []
    for o in messages:
        if isinstance(o, Observation) and o.episode == task.episode:
            d, theta_e, _ = tracking_error(points, o.x_m, o.y_m, o.theta_rad)
            rows.append([o.t_s, o.x_m, o.y_m, o.theta_rad, o.v_mps, o.w_radps, d, theta_e,
                         math.hypot(gx - o.x_m, gy - o.y_m), *o.ranges_m])
    return names, rows, task_to_json(task)


def _inputs(args: argparse.Namespace) -> int:
    log = args.run / "run.mcap" if args.run.is_dir() else args.run
    names, rows, task_json = rows_from_log(log)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w") as f:
        f.write(",".join(["time", *(f'"{n}"' for n in names)]) + "\n")
        for row in rows:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    task_file = args.out.with_suffix(".task.json")
    task_file.write_text(task_json)
    print(f"-> {args.out} ({len(rows)} steps), {task_file} (the task_json parameter: "
          f"fmpy simulate FMU --input-file {args.out.name} --start-values task_json \"$(cat {task_file.name})\")")
    return 0


def task_json_of(path: Path) -> str:
    return json.dumps(json.loads(path.read_text()), separators=(",", ":"))
