"""``fmu:PATH.fmu``: a co-simulation FMU (FMI 2.0, or FMI 3.0 where FMPy supports it) as the controller.

The FMU is checked and loaded once, when the controller is made (a bad FMU is one
:class:`FmuError` line before any episode). Each episode resets the instance (``fmi2Reset``),
sets the parameters the FMU declares from the task, initialises it; each step k then

1. sets the inputs it declares from the observation and the task (``d`` and ``theta_e`` with the
   shared path geometry, :func:`bus_schemas.geometry.tracking_error`),
2. calls ``doStep(t_k, dt)``,
3. reads ``v_cmd``, ``w_cmd`` and, if declared, the Integer ``behaviour``.

The variable convention is docs/protocol.md's "FMU controllers" table (:data:`INPUTS`,
:data:`PARAMETERS`, :data:`OUTPUTS` here). The option ``map`` renames: ``{"v_cmd": "u[1]"}`` reads
the command's speed from the FMU's variable ``u[1]``. FMPy is imported only here, when an FMU is used.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import tempfile
import weakref
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from bus_schemas import Observation, Task
from bus_schemas.geometry import tracking_error
from bus_schemas.messages import BEHAVIOURS
from controller.base import Action, ControllerError

INPUTS = ("x", "y", "theta", "v", "w", "d", "theta_e", "goal_distance")  # and range[0] ... range[N-1]
PARAMETERS = ("max_v", "max_w", "dt", "radius")  # Real; and ray_angle[i]; and the String task_json
OUTPUTS = ("v_cmd", "w_cmd")  # required, Real; "behaviour" optional, Integer: the index in BEHAVIOURS
REAL_TYPES = ("Real", "Float64")
INTEGER_TYPES = ("Integer", "Int32", "Int64", "Int16", "Int8", "UInt32", "UInt16", "UInt8", "Enumeration")
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class FmuError(ControllerError):
    """An FMU that cannot be used as a controller, or that failed during an episode."""


def task_to_json(task: Task) -> str:
    """The task as the String parameter ``task_json`` carries it (every float exact: JSON keeps repr)."""
    return json.dumps(asdict(task), separators=(",", ":"))


def task_from_json(text: str) -> Task:
    """The task from ``task_json``, checked as the bus checks a task message (SchemaError otherwise)."""
    from bus_schemas.codec import SCHEMA_VERSION, decode_map

    return decode_map({**json.loads(text), "v": SCHEMA_VERSION, "type": Task.TYPE}, expect=Task)


def fmu_identity(path: Path, md: Any) -> dict[str, Any]:
    """What names an FMU in the record: its model, GUID or instantiation token, version, tool and file hash."""
    return {
        "file": path.name, "sha256": hashlib.sha256(path.read_bytes()).hexdigest(), "modelName": md.modelName,
        "guid": md.guid if md.fmiVersion.startswith("2") else md.instantiationToken,
        "fmiVersion": md.fmiVersion, "generationTool": md.generationTool,
    }


def read_fmu(path: Path) -> Any:
    """The model description of a co-simulation FMU with a binary for this platform; FmuError otherwise."""
    import fmpy
    from fmpy import read_model_description

    if not path.is_file():
        raise FmuError(f"FMU {path}: no such file")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"FMU {path}: not a zip file (an FMU is a zip archive holding modelDescription.xml)")
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    if "modelDescription.xml" not in names:
        raise FmuError(f"FMU {path}: no modelDescription.xml in the archive")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as err:  # noqa: BLE001 - whatever the XML parser says, in one line
        raise FmuError(f"FMU {path}: unreadable modelDescription.xml: {err}") from err
    if md.coSimulation is None:
        raise FmuError(f"FMU {path}: model exchange only; cosim needs a co-simulation FMU (no <CoSimulation>)")
    v3 = md.fmiVersion.startswith("3")
    platform = fmpy.platform_tuple if v3 else fmpy.platform
    binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise FmuError(f"FMU {path}: no binary for this platform ({binary} missing; it has "
                       f"{', '.join(have) or 'no binaries'})")
    return md


class VariableMap:
    """The FMU's variables under the convention's names (after ``map``), checked for causality and type."""

    def __init__(self, path: Path, md: Any, rename: dict[str, str]) -> None:
        self.path = path
        by_name = {v.name: v for v in md.modelVariables}
        self.rename = rename

        def declared(name: str, causalities: tuple[str, ...]) -> Any:
            v = by_name.get(rename.get(name, name))
            return v if v is not None and v.causality in causalities else None

        self.outputs = {}
        for name in OUTPUTS:
            v = declared(name, ("output",))
            if v is None:
                outs = ", ".join(x.name for x in md.modelVariables if x.causality == "output") or "none"
                raise FmuError(f"FMU {path}: required output {self._label(name)} missing (its outputs: {outs})")
            self.outputs[name] = self._typed(name, v, REAL_TYPES)
        b = declared("behaviour", ("output",))
        self.behaviour = self._typed("behaviour", b, INTEGER_TYPES) if b is not None else None
        self.inputs = {n: self._typed(n, v, REAL_TYPES) for n in INPUTS if (v := declared(n, ("input",)))}
        self.ranges = self._indexed("range", declared, ("input",))
        self.params = {n: self._typed(n, v, REAL_TYPES) for n in PARAMETERS if (v := declared(n, ("parameter",)))}
        self.ray_angles = self._indexed("ray_angle", declared, ("parameter",))
        t = declared("task_json", ("parameter",))
        self.task_json = self._typed("task_json", t, ("String",)) if t is not None else None

    def _label(self, name: str) -> str:
        return f"{name} (mapped to {self.rename[name]})" if name in self.rename else name

    def _typed(self, name: str, v: Any, types: tuple[str, ...]) -> Any:
        if v.type not in types:
            role = "output" if name in (*OUTPUTS, "behaviour") else v.causality
            raise FmuError(f"FMU {self.path}: {role} {self._label(name)} is of type {v.type}, "
                           f"the convention needs {types[0]}")
        return v

    def _indexed(self, stem: str, declared, causalities) -> list[Any]:
        out = []
        while (v := declared(f"{stem}[{len(out)}]", causalities)) is not None:
            out.append(self._typed(f"{stem}[{len(out)}]", v, REAL_TYPES))
        return out


def make_fmu(path: str, options: dict[str, Any]) -> FmuController:
    """The controller of ``fmu:PATH`` with its options (only ``map``)."""
    extra = sorted(set(options) - {"map"})
    if extra:
        raise FmuError(f"FMU {path}: unknown option {', '.join(extra)} (an FMU controller takes only 'map')")
    return FmuController(path, options.get("map"))


class FmuController:
    """A co-simulation FMU run through FMPy as a cosim controller (``fmu:PATH``)."""

    def __init__(self, path: str, map: dict[str, str] | None = None) -> None:  # noqa: A002 - the option's name
        self.path = Path(path).expanduser()
        if map is not None and not (isinstance(map, dict) and all(isinstance(v, str) for v in map.values())):
            raise FmuError(f"FMU {self.path}: option map must be an object of variable names, got {map!r}")
        self.rename = dict(map or {})
        known = {*INPUTS, *PARAMETERS, *OUTPUTS, "behaviour", "task_json"}
        unknown = [k for k in self.rename if k not in known and not k.startswith(("range[", "ray_angle["))]
        if unknown:
            raise FmuError(f"FMU {self.path}: map renames {', '.join(unknown)}, which the convention does not have")
        self.md = read_fmu(self.path)
        self.v3 = self.md.fmiVersion.startswith("3")
        self.vars = VariableMap(self.path, self.md, self.rename)
        self.identity = fmu_identity(self.path, self.md)
        self.messages: list[str] = []
        self._dir = tempfile.mkdtemp(prefix="cosim-fmu-")
        weakref.finalize(self, shutil.rmtree, self._dir, True)
        self.fmu = self._load()
        self._initialised = False
        self.task: Task | None = None

    # -- loading --------------------------------------------------------------------------------------

    def _load(self) -> Any:
        from fmpy import extract

        unzipped = extract(str(self.path), unzipdir=self._dir)
        common = {"guid": self.md.guid, "unzipDirectory": unzipped, "instanceName": "controller",
                  "modelIdentifier": self.md.coSimulation.modelIdentifier}
        try:
            if self.v3:
                from fmpy.fmi3 import FMU3Slave

                fmu = FMU3Slave(**{**common, "guid": self.md.instantiationToken})
                fmu.instantiate(logMessage=self._log3)
            else:
                from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

                fmu = FMU2Slave(**common)
                self._callbacks = fmi2CallbackFunctions()
                self._logger = fmi2CallbackLoggerTYPE(self._log2)  # kept: the FMU calls it later
                self._callbacks.logger = self._logger
                fmu.instantiate(callbacks=self._callbacks)
        except Exception as err:  # noqa: BLE001 - a binary that cannot be loaded or instantiated
            raise FmuError(f"FMU {self.path}: cannot be instantiated: {self._why(err)}") from err
        return fmu

    def _log2(self, _env, _name, status, _category, message) -> None:
        self._note(status, message)

    def _log3(self, _env, status, _category, message) -> None:
        self._note(status, message)

    def _note(self, status: int, message: bytes | None) -> None:
        text = (message or b"").decode("utf-8", "replace").strip().replace("\n", " | ")
        if status >= 2 and text:  # Discard and worse: kept for the error line
            self.messages.append(text)
            del self.messages[:-3]

    def _why(self, err: Exception) -> str:
        said = f" (the FMU said: {self.messages[-1]})" if self.messages else ""
        self.messages.clear()
        return f"{err}{said}"

    # -- the controller protocol -----------------------------------------------------------------------

    def params(self) -> dict[str, Any]:
        out: dict[str, Any] = {"fmu": dict(self.identity)}
        if self.rename:
            out["map"] = dict(self.rename)
        return out

    def reset(self, task: Task) -> None:
        fmu, v = self.fmu, self.vars
        self.task, self.points = task, np.asarray(task.path, dtype=float)
        if len(task.ray_angles_rad) < len(v.ranges) or len(task.ray_angles_rad) < len(v.ray_angles):
            raise FmuError(f"FMU {self.path}: declares {max(len(v.ranges), len(v.ray_angles))} rays, "
                           f"the task has {len(task.ray_angles_rad)}")
        try:
            if self._initialised:
                fmu.terminate()
                fmu.reset()
            if not self.v3:
                fmu.setupExperiment(startTime=0.0)
            values = {"max_v": task.max_v_mps, "max_w": task.max_w_radps, "dt": task.dt_s,
                      "radius": task.robot_radius_m}
            reals = [(var, values[n]) for n, var in v.params.items()]
            reals += [(var, task.ray_angles_rad[i]) for i, var in enumerate(v.ray_angles)]
            self._set_reals(reals)
            if v.task_json is not None:
                text = task_to_json(task)
                fmu.setString([v.task_json.valueReference], [text])
            if self.v3:
                fmu.enterInitializationMode(startTime=0.0)
            else:
                fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        except Exception as err:  # noqa: BLE001
            raise FmuError(f"FMU {self.path}: initialisation for episode {task.episode} failed: {self._why(err)}") \
                from err
        self._initialised = True

    def act(self, obs: Observation) -> Action:
        task, v = self.task, self.vars
        d, theta_e, _ = tracking_error(self.points, obs.x_m, obs.y_m, obs.theta_rad)
        gx, gy = task.path[-1]
        values = {"x": obs.x_m, "y": obs.y_m, "theta": obs.theta_rad, "v": obs.v_mps, "w": obs.w_radps,
                  "d": d, "theta_e": theta_e, "goal_distance": math.hypot(gx - obs.x_m, gy - obs.y_m)}
        reals = [(var, values[n]) for n, var in v.inputs.items()]
        reals += [(var, obs.ranges_m[i]) for i, var in enumerate(v.ranges)]
        try:
            self._set_reals(reals)
            self.fmu.doStep(obs.t_s, task.dt_s)
        except Exception as err:  # noqa: BLE001 - FMICallException carries the status
            status = getattr(err, "status", None)
            label = f"status {STATUS[status]}" if status in range(len(STATUS)) else self._why(err)
            raise FmuError(f"FMU {self.path.name}: doStep at step {obs.k} (t = {obs.t_s:g} s) returned {label}"
                           + (f": {self.messages[-1]}" if self.messages else "")) from err
        return self._outputs(obs.k)

    # -- values -----------------------------------------------------------------------------------------

    def _set_reals(self, pairs: list[tuple[Any, float]]) -> None:
        if pairs:
            setter = self.fmu.setFloat64 if self.v3 else self.fmu.setReal
            setter([var.valueReference for var, _ in pairs], [float(x) for _, x in pairs])

    def _outputs(self, k: int) -> Action:
        out = self.vars.outputs
        getter = self.fmu.getFloat64 if self.v3 else self.fmu.getReal
        v_cmd, w_cmd = getter([out["v_cmd"].valueReference, out["w_cmd"].valueReference])
        for name, value in (("v_cmd", v_cmd), ("w_cmd", w_cmd)):
            if not math.isfinite(value):
                raise FmuError(f"FMU {self.path.name}: output {name} is {value} at step {k}")
        behaviour = "track"
        if self.vars.behaviour is not None:
            b = self.vars.behaviour
            getint = self.fmu.getInt32 if self.v3 else self.fmu.getInteger
            index = getint([b.valueReference])[0]
            if not 0 <= index < len(BEHAVIOURS):
                raise FmuError(f"FMU {self.path.name}: output behaviour is {index} at step {k}, "
                               f"not 0..{len(BEHAVIOURS) - 1} ({', '.join(BEHAVIOURS)})")
            behaviour = BEHAVIOURS[index]
        return Action(v_cmd, w_cmd, behaviour)
