"""The Foxglove layout shipped in docs/foxglove-layout.json, built from the view's own topic names.

The file is in the form the Foxglove app exports and imports (Layouts > Import from file):
``configById`` (each panel's settings, made with ``foxglove.layouts``) and ``layout`` (the split
tree of panel ids). Panels: the 3D scene following the robot, d and theta with the smallest
clearance, the commanded v and w, and the behaviour as state transitions. ``python -m
orchestrator.view.panels`` writes the file again; a test checks that the shipped one is this.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

from orchestrator.view import translate

LAYOUT_FILE = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
THREE_D, ERRORS, COMMAND, BEHAVIOUR = "3D!cosim-scene", "Plot!cosim-errors", "Plot!cosim-command", \
    "StateTransitions!cosim-behaviour"


def _config(panel: Any) -> dict[str, Any]:
    """A panel's settings as the app stores them."""
    return json.loads(panel.to_json())["config"]


def _series(topic: str, field: str, label: str) -> fl.PlotSeries:
    return fl.PlotSeries(value=f"{topic}.{field}", label=label, enabled=True, timestamp_method="receiveTime")


def layout() -> dict[str, Any]:
    scene = fl.ThreeDeePanel(config=fl.ThreeDeeConfig(
        follow_tf=translate.ROBOT_FRAME, follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(distance=14.0, perspective=True, phi=45.0, theta_offset=0.0,
                                            target=[0.0, 0.0, 0.0], target_offset=[0.0, 0.0, 0.0],
                                            target_orientation=[0.0, 0.0, 0.0, 1.0], fovy=45.0, near=0.5,
                                            far=5000.0),
        topics={translate.SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                translate.TRAJECTORY: fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.04),
                translate.POSE: fl.BaseRendererPoseTopicSettings(visible=False)}))
    errors = fl.PlotPanel(config=fl.PlotConfig(x_axis_val="timestamp", show_legend=True, paths=[
        _series(translate.TRACKING, "cross_track_m", "d [m]"),
        _series(translate.TRACKING, "heading_err_rad", "theta [rad]"),
        _series(translate.TRACKING, "min_clearance_m", "min clearance [m]")]))
    command = fl.PlotPanel(config=fl.PlotConfig(x_axis_val="timestamp", show_legend=True, paths=[
        _series(translate.COMMAND, "v_mps", "v [m/s]"), _series(translate.COMMAND, "w_radps", "w [rad/s]")]))
    behaviour = fl.StateTransitionsPanel(config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(value=f"{translate.COMMAND}.behaviour", label="behaviour",
                                  timestamp_method="receiveTime")]))
    return {
        "configById": {THREE_D: _config(scene), ERRORS: _config(errors), COMMAND: _config(command),
                       BEHAVIOUR: _config(behaviour)},
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {"direction": "row", "first": THREE_D, "splitPercentage": 55, "second": {
            "direction": "column", "first": ERRORS, "splitPercentage": 40, "second": {
                "direction": "column", "first": COMMAND, "second": BEHAVIOUR, "splitPercentage": 65}}},
    }


def layout_json() -> str:
    return json.dumps(layout(), indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else LAYOUT_FILE
    out.write_text(layout_json())
    print(out)
