"""Episode metrics, computed from the plant's ordered record alone (so run.mcap recomputes them).

The ground truth and the applied commands come from the plant's ``step`` records (one per step
k = 0..N, the last being the state the referee judged at the end; record k carries command k - 1),
the outcome from ``end``, the configuration from ``world``, the controller's name from ``ready``.
``summarize`` gives an episode's ``Metrics`` (what ``cosim inspect`` recomputes from a log),
``episode_summary`` the ``Summary`` of an episode of a run (summary.json).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from bus_schemas import SCHEMA_VERSION, End, Ready, Reset, StepRecord, World
from bus_schemas.messages import recorded_name
from orchestrator.record.summary import ControllerConfig, Metrics, ResolvedConfig, Summary

if TYPE_CHECKING:
    from bus_schemas.scenario import Scenario
    from orchestrator.config import RunConfig

DANGER_DISTANCE_M = 0.1  # time closer than this to an obstacle is reported
REJOIN_TOL_M = 0.1  # back on the path after a detour: |cross-track| within this
DETOUR_BEHAVIOURS = ("avoid", "follow")  # a detour: a stretch of avoiding and boundary following


def summarize(messages: Iterable[Any], fallback_outcome: tuple[str, str] | None = None) -> Metrics:
    """The metrics of one episode from its decoded messages.

    Only the plant's ordered record counts: its ``step`` records (ground truth at k = 0..N, each
    with the command applied over the period before it) and its ``end``. Commands are never read
    from the controller's ``cmd`` messages, whose arrival order relative to the plant's is not
    defined, so the result is the same however the log interleaves them. ``fallback_outcome`` is
    (outcome, reason) for an episode that has no ``end`` message (the orchestrator aborted it
    because the plant was gone).
    """
    records, end, rejected_ends, ready, config = _plant_record(messages)
    dt = config.sim.control_dt_s if config else 0.0
    # the command for step k, as the plant applied it, is carried by its step record k + 1
    cmds = [(r.cmd_v_mps, r.cmd_w_radps, r.cmd_behaviour) for r in records if r.k > 0]
    if end is not None:
        outcome, reason, n_steps, sim_time = end.outcome, end.reason, end.k, end.sim_time_s
        collisions, rejected = end.collisions, end.rejected_messages
    else:
        outcome, reason = fallback_outcome or ("aborted", "the episode has no end message")
        n_steps = records[-1].k if records else 0
        sim_time, collisions, rejected = n_steps * dt, sum(r.collision for r in records), 0
    d = [r.cross_track_m for r in records]
    h = [r.heading_err_rad for r in records]
    clear = [r.min_clearance_m for r in records]
    length = sum(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in zip(records, records[1:], strict=False))
    behaviours = [b for _v, _w, b in cmds]
    switches = sum(1 for a, b in zip(behaviours, behaviours[1:], strict=False) if a != b)
    effort = sum(v * v + w * w for v, w, _b in cmds) * dt
    rejoin = _rejoin_times([abs(x) for x in d], behaviours, dt)
    kinds = [r.collision_kind for r in records if r.collision_kind is not None]
    ref_length = None
    if config is not None:
        path = config.path.vertices
        ref_length = sum(math.dist(a, b) for a, b in zip(path, path[1:], strict=False))
    return Metrics(
        outcome=outcome,
        reason=reason,
        steps=n_steps,
        sim_time_s=sim_time,
        time_to_goal_s=sim_time if outcome == "reached" else None,
        collisions=collisions,
        collision_kind=records[-1].collision_kind if outcome == "collision" and records else None,
        collision_kinds={kind: kinds.count(kind) for kind in sorted(set(kinds))},
        rejected_messages=rejected,
        rejected_ends=rejected_ends,
        min_clearance_m=min(clear) if clear else None,
        time_in_danger_s=sum(1 for c in clear[:-1] if c < DANGER_DISTANCE_M) * dt if clear else 0.0,
        cross_track_rms_m=_rms(d),
        cross_track_max_m=max((abs(x) for x in d), default=None),
        heading_rms_rad=_rms(h),
        path_length_m=length,
        path_length_ratio=length / ref_length if ref_length else None,
        cross_track_ise_m2s=sum(x * x for x in d[:-1]) * dt if d else None,
        detours=len(rejoin),
        rejoin_time_s=sum(rejoin) / len(rejoin) if rejoin else None,
        behaviour_switches=switches,
        behaviour_steps={b: behaviours.count(b) for b in sorted(set(behaviours))},
        control_effort=effort,
        controller=ready.controller if ready else None,
        controller_params=ready.params if ready else None,
    )


def _plant_record(messages: Iterable[Any]) -> tuple[list[StepRecord], End | None, int, Ready | None,
                                                    Scenario | None]:
    """The plant's record of one episode: its step records in order (up to its end), its end (None if
    it has none that fits them), the ends left out, the controller's ready, and the scenario."""
    steps: dict[int, StepRecord] = {}
    last: StepRecord | None = None  # the latest step record in log order
    end: End | None = None
    rejected_ends = 0
    ready: Ready | None = None
    messages = list(messages)
    first = next((m for m in messages if isinstance(m, (Reset, End))), None)
    if first is not None:  # one episode: leave out anything late from an earlier one
        messages = [m for m in messages if m.episode == first.episode]
    config = next((m.config for m in messages if isinstance(m, World)), None) or next(
        (m.scenario for m in messages if isinstance(m, Reset)), None)
    for msg in messages:
        if isinstance(msg, StepRecord) and msg.k == (last.k + 1 if last else 0):  # the plant's come in order
            steps[msg.k] = msg
            last = msg
        elif isinstance(msg, End):
            if end is None and end_contradiction(msg.k, msg.outcome, last, config) is None:
                end = msg
            else:
                rejected_ends += 1
        elif isinstance(msg, Ready):
            ready = ready or msg
    if end is not None:
        steps = {k: r for k, r in steps.items() if k <= end.k}
    return [steps[k] for k in sorted(steps)], end, rejected_ends, ready, config


def end_contradiction(k: int, outcome: str, last: StepRecord | None, scenario: Scenario | None) -> str | None:
    """Why an ``end`` cannot be the plant's, or None if it fits its step records.

    The plant publishes its step records k = 0, 1, ... in order, its end at once after record N, with
    k = N (or at k = 0 with no record, aborted, when it could not build the world); the outcome it names
    must hold in that record: a collision, the goal within reach, the time limit. An end that
    contradicts them was sent by someone else (it is left out and counted).
    """
    if last is None:  # the plant ends an episode whose world it could not build before any step
        return None if (k, outcome) == (0, "aborted") else "no step record comes before it"
    if k != last.k:
        return f"it ends at step {k}, but the plant's last step record is {last.k}"
    if scenario is None:
        return None
    if outcome == "collision" and not last.collision:
        return "it names a collision the last step record does not have"
    goal = scenario.path.vertices[-1]
    if outcome == "reached" and math.dist((last.x_m, last.y_m), goal) > scenario.sim.goal_radius_m + 1e-9:
        return "it names the goal reached, but the last step record is outside the goal radius"
    if outcome == "timeout" and last.t_s < scenario.sim.time_limit_s - 1e-9:
        return "it names a timeout before the time limit"
    return None


def episode_summary(cfg: RunConfig, run_id: str, messages: Iterable[Any], override: tuple[str, str] | None,
                    versions: dict[str, str]) -> Summary:
    """The summary of episode ``cfg.episode`` of run ``run_id`` from its decoded messages (those of
    other runs and episodes are left out); ``override`` is the (outcome, reason) the orchestrator
    ended it with when the plant did not."""
    metrics = summarize((m for m in messages if m.run_id == run_id and m.episode == cfg.episode),
                        fallback_outcome=override)
    # the record names what really ran: the controller's own ready message; without one (it never
    # answered), what this run started, and nothing for a controller it only attached to
    controller = metrics.controller or (None if cfg.attach else recorded_name(cfg.controller))
    return Summary(
        run_id=run_id, scenario=cfg.scenario.name, controller=controller, seed=cfg.seed, episode=cfg.episode,
        schema_version=SCHEMA_VERSION, metrics=metrics, step_timeout_s=cfg.step_timeout_s, versions=versions,
        config=ResolvedConfig(
            scenario=cfg.scenario.to_dict(),
            controller=ControllerConfig(name=controller, options=None if cfg.attach else cfg.controller_options,
                                        params=metrics.controller_params),
            seed=cfg.seed, step_timeout_s=cfg.step_timeout_s,
        ),
    )


def _rejoin_times(abs_d: list[float], behaviour: list[str | None], dt: float) -> list[float]:
    """For each detour (a stretch of avoiding or boundary following, or both): time from its end
    to the first step back within REJOIN_TOL_M of the path (stretches never followed by a rejoin
    are left out)."""
    out, k = [], 0
    while k < len(behaviour):
        if behaviour[k] in DETOUR_BEHAVIOURS:
            end = k
            while end < len(behaviour) and behaviour[end] in DETOUR_BEHAVIOURS:
                end += 1
            back = next((j for j in range(end, len(abs_d)) if abs_d[j] < REJOIN_TOL_M), None)
            if back is not None and end < len(behaviour):
                out.append((back - end) * dt)
            k = end
        k += 1
    return out


def _rms(values: list[float]) -> float | None:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else None
