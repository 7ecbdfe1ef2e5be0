"""view.mcap: an episode for Foxglove, written with the Foxglove SDK from run.mcap alone.

Log times and message timestamps are simulated time (t = k * dt), so Foxglove plays the episode
at its own pace; run.mcap stays the raw record with wall-clock log times. The view is made after
the episode from the raw log (``cosim view`` makes it again, equal in content), never on the
lock-step's path. The messages are ``orchestrator.view.translate``'s.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import foxglove
from foxglove.channels import FrameTransformChannel, PoseInFrameChannel, PosesInFrameChannel, SceneUpdateChannel

from bus_schemas import End, Observation, StepRecord, World
from orchestrator.errors import LogError, NoEpisodeError
from orchestrator.record.inspect import load_log
from orchestrator.view import translate

TYPED_CHANNELS = {translate.SCENE: SceneUpdateChannel, translate.TF: FrameTransformChannel,
                  translate.POSE: PoseInFrameChannel, translate.TRAJECTORY: PosesInFrameChannel}


class Channels:
    """The view's channels in one Foxglove context (an MCAP file's, or a live server's)."""

    def __init__(self, context: foxglove.Context) -> None:
        self._by_topic: dict[str, Any] = {topic: cls(topic, context=context) for topic, cls in TYPED_CHANNELS.items()}
        for topic, schema in translate.JSON_SCHEMAS.items():
            self._by_topic[topic] = foxglove.Channel(
                topic, message_encoding="json", context=context,
                schema=foxglove.Schema(name=schema["title"], encoding="jsonschema",
                                       data=json.dumps(schema, sort_keys=True).encode()))

    def log(self, out: translate.Out) -> None:
        self._by_topic[out.topic].log(out.message, log_time=out.t_ns)

    def close(self) -> None:
        for channel in self._by_topic.values():
            channel.close()
        self._by_topic = {}


def episode_order(messages: Iterable[Any]) -> list[Any]:
    """What the view is made of, in the plant's order: the world, each step record with its
    observation, the end. Taken by content (the world's run and episode, the steps in order), so a
    log's arrival order and foreign traffic change nothing."""
    messages = list(messages)
    world = next((m for m in messages if isinstance(m, World)), None)
    if world is None:
        return []
    ours = [m for m in messages if (m.run_id, m.episode) == (world.run_id, world.episode)]
    obs: dict[int, Observation] = {}
    for m in ours:
        if isinstance(m, Observation):
            obs.setdefault(m.k, m)
    out: list[Any] = [world]
    for m in ours:
        if isinstance(m, StepRecord) and m.k == len(out) // 2:  # the next one: [world, s0, o0, s1, o1, ...]
            out += [m, obs.get(m.k)]
    end = next((m for m in ours if isinstance(m, End)), None)
    return [m for m in out if m is not None] + ([end] if end is not None else [])


def view_messages(log: Path) -> tuple[list[translate.Out], World]:
    """The view of the episode in a run.mcap; LogError if it holds none."""
    ordered = episode_order(load_log(log).messages)
    if not ordered or not any(isinstance(m, StepRecord) for m in ordered):
        raise NoEpisodeError(f"{log} holds no episode to view (no world or step messages)")
    return translate.build(ordered), ordered[0]


def write_view(log: Path, out: Path) -> int:
    """Write the view of the run.mcap at ``log`` to ``out`` (replaced atomically); the steps in it."""
    outs, world = view_messages(log)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    context = foxglove.Context()
    try:
        with foxglove.open_mcap(tmp, allow_overwrite=True, context=context) as writer:
            channels = Channels(context)
            for o in outs:
                channels.log(o)
            channels.close()
            writer.write_metadata("cosim", {"run_id": world.run_id, "episode": str(world.episode),
                                            "scenario": world.config.name, "source": "run.mcap",
                                            "time": "simulated: log time = k * control_dt_s"})
        os.replace(tmp, out)
    except (OSError, RuntimeError) as err:  # the SDK raises RuntimeError (FoxgloveError) for I/O it does itself
        raise LogError(f"cannot write {out}: {getattr(err, 'strerror', None) or err}") from err
    finally:
        tmp.unlink(missing_ok=True)
    return sum(1 for o in outs if o.topic == translate.SCENE)
