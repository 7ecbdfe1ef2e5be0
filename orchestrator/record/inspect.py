"""What a run.mcap holds: messages per channel, the step range, whether it is whole, and the
summary recomputed from it."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus_schemas import Command, End, Observation, SchemaError, StepRecord, decode
from orchestrator.record.metrics import summarize
from orchestrator.record.recorder import read_log
from orchestrator.record.summary import Metrics


def decode_all(payloads: Iterable[bytes]) -> list[Any]:
    """The valid messages among payloads, in order (undecodable ones are left out)."""
    out = []
    for payload in payloads:
        try:
            out.append(decode(payload))
        except SchemaError:
            pass
    return out


@dataclass(frozen=True)
class LoadedLog:
    channels: Counter
    messages: list[Any]  # the decoded ones, in log order
    undecodable: int
    complete: bool
    problem: str  # why the log is not complete ("" when it is)
    verdict: tuple[str, str] | None  # (outcome, reason) the orchestrator recorded, if it wrote them


def load_log(path: Path) -> LoadedLog:
    log = read_log(path)
    channels = Counter(topic for topic, _payload, _t in log.messages)
    messages = decode_all(payload for _topic, payload, _t in log.messages)
    return LoadedLog(channels, messages, len(log.messages) - len(messages), log.complete, log.problem,
                     _verdict(log.metadata.get("summary")))


def _verdict(metadata: dict[str, str] | None) -> tuple[str, str] | None:
    """The outcome and reason in the log's ``summary`` metadata: the orchestrator's own verdict on an
    episode the plant did not end (it ended it itself: the plant gone, Ctrl-C)."""
    try:
        outcome, reason = json.loads(metadata["outcome"]), json.loads(metadata["reason"])
    except (TypeError, KeyError, ValueError):
        return None
    return (outcome, reason) if isinstance(outcome, str) and isinstance(reason, str) else None


def episode_problems(messages: list[Any]) -> list[str]:
    """What keeps a log from being one whole, separated episode (empty when it is one).

    Whole: one ``end`` at k = N, one ``step`` for every k in 0..N, one ``obs`` and one ``cmd`` for
    every k in 0..N-1 (an episode aborted while the plant waited for command N also has ``obs`` N),
    each command the one the plant applied; separated: every message of one run and episode. A log
    with foreign traffic on the bus (forged commands, say) has more than that and fails the check.
    """
    out = []
    ids = {(m.run_id, m.episode) for m in messages}
    if len(ids) > 1:
        out.append(f"messages of {len(ids)} episodes: {', '.join(f'{r}/{e}' for r, e in sorted(ids))}")
    ends = [m for m in messages if isinstance(m, End)]
    if len(ends) != 1:
        return [*out, f"{len(ends)} end messages"]
    n = ends[0].k
    for kind in ("reset", "world", "task", "ready"):
        count = sum(1 for m in messages if m.TYPE == kind)
        if count != 1:
            out.append(f"{count} {kind} messages")

    def ks(cls: type) -> list[int]:
        return sorted(m.k for m in messages if isinstance(m, cls))

    obs_expected = [list(range(n)), list(range(n + 1))] if ends[0].outcome == "aborted" else [list(range(n))]
    if ks(Observation) not in obs_expected:
        out.append(f"obs steps are not 0..{n - 1} once each")
    if ks(StepRecord) != list(range(n + 1)):
        out.append(f"step records are not 0..{n} once each")
    if ks(Command) != list(range(n)):
        out.append(f"cmd steps are not 0..{n - 1} once each")
    applied = {m.k - 1: (m.cmd_v_mps, m.cmd_w_radps, m.cmd_behaviour) for m in messages
               if isinstance(m, StepRecord) and m.k > 0}
    differ = [m.k for m in messages if isinstance(m, Command) and applied.get(m.k) != (m.v_mps, m.w_radps, m.behaviour)]
    if differ:
        out.append(f"{len(differ)} commands differ from what the plant applied (first at step {differ[0]})")
    return out


@dataclass(frozen=True)
class LogReport:
    """What ``cosim inspect`` shows of a run.mcap."""

    channels: dict[str, int]  # messages per topic, by topic
    step_range: tuple[int | None, int | None]  # of the observations
    undecodable: int
    complete: bool  # the writer finished the file
    problem: str  # why it is not complete ("" when it is)
    last_step: int | None  # the last ground-truth step the log holds
    episode_problems: list[str]  # what keeps it from being one whole, separated episode
    summary: Metrics  # recomputed from the log alone


def inspect_log(path: Path) -> LogReport:
    log = load_log(path)
    ks = [m.k for m in log.messages if isinstance(m, Observation)]
    steps = [m.k for m in log.messages if isinstance(m, StepRecord)]
    last = max(steps) if steps else None
    return LogReport(
        channels=dict(sorted(log.channels.items())),
        step_range=(min(ks), max(ks)) if ks else (None, None),
        undecodable=log.undecodable,
        complete=log.complete,
        problem=log.problem,
        last_step=last,
        episode_problems=episode_problems(log.messages),
        summary=summarize(log.messages, fallback_outcome=log.verdict if log.complete else (
            "aborted", f"the log was cut short after step {'-' if last is None else last}")),
    )
