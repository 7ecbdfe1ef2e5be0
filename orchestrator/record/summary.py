"""summary.json as types: what an episode was, how it ended, its metrics, and what ran it.

``Summary.to_dict()`` is summary.json (written with sorted keys, described in docs/cli.md, "summary.json");
``Metrics.to_dict()`` is what ``cosim inspect`` recomputes from run.mcap alone. The metrics are
computed in ``orchestrator.record.metrics``; these classes only hold them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class Metrics:
    """One episode's outcome and metrics, from the plant's step records and its end."""

    outcome: str  # reached | collision | timeout | aborted
    reason: str
    steps: int  # N: the episode ended at step N
    sim_time_s: float
    time_to_goal_s: float | None  # only when reached
    collisions: int
    collision_kind: str | None  # who hit whom in the collision that ended it (plant/referee.py); None without
    collision_kinds: dict[str, int]  # steps with a collision, by kind
    rejected_messages: int  # what the plant rejected in the episode and since the previous one
    rejected_ends: int  # end messages that contradict the plant's step records (not the plant's), left out
    min_clearance_m: float | None
    time_in_danger_s: float
    cross_track_rms_m: float | None
    cross_track_max_m: float | None
    heading_rms_rad: float | None
    path_length_m: float
    path_length_ratio: float | None  # to the reference path's length
    cross_track_ise_m2s: float | None
    detours: int  # stretches of avoiding or boundary following (or both) followed by a rejoin
    rejoin_time_s: float | None  # mean time from the end of a detour back onto the path
    behaviour_switches: int
    behaviour_steps: dict[str, int]  # steps driven by each behaviour
    control_effort: float  # sum of v^2 + w^2 over the applied commands, times dt
    controller: str | None  # the name in the controller's ready; None without one
    controller_params: dict[str, Any] | None  # the parameters in its ready

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class ParticipantFailure:
    """A participant started by the run that exited with an error."""

    exit_code: int
    log_tail: str  # the last line of its log


@dataclass(frozen=True)
class ControllerConfig:
    name: str | None  # as in Summary.controller
    options: dict[str, Any] | None  # what it was started with; None when attached (not known here)
    params: dict[str, Any] | None  # its resolved parameters, from its ready


@dataclass(frozen=True)
class ResolvedConfig:
    """Everything needed to repeat the run from its directory alone."""

    scenario: dict[str, Any]  # the fully resolved scenario
    controller: ControllerConfig
    seed: int
    step_timeout_s: float


@dataclass(frozen=True)
class Summary:
    """summary.json: the run's identity, the episode's metrics, the completeness of its log, the
    participants that failed, the versions and the resolved configuration."""

    run_id: str
    scenario: str  # its name
    controller: str | None  # the name from its ready; without one what the run started, None if attached
    seed: int
    episode: int
    schema_version: int
    metrics: Metrics
    step_timeout_s: float
    versions: dict[str, str]  # of the product, zenoh, pybullet, ...
    config: ResolvedConfig
    log_complete: bool | None = None  # the log holds every applied command; None: no episode was logged
    failed_participants: dict[str, ParticipantFailure] | None = None  # None: not known yet

    @property
    def outcome(self) -> str:
        return self.metrics.outcome

    @property
    def reason(self) -> str:
        return self.metrics.reason

    def to_dict(self) -> dict[str, Any]:
        """summary.json's keys and values (the controller's name and parameters are in config)."""
        metrics = {k: v for k, v in self.metrics.to_dict().items() if k not in ("controller", "controller_params")}
        out = {
            "run_id": self.run_id,
            "scenario": self.scenario,
            "controller": self.controller,
            "seed": self.seed,
            "episode": self.episode,
            "schema_version": self.schema_version,
            **metrics,
            "step_timeout_s": self.step_timeout_s,
            "versions": dict(self.versions),
            "config": asdict(self.config),
        }
        if self.log_complete is not None:
            out["log_complete"] = self.log_complete
        if self.failed_participants is not None:
            out["failed_participants"] = {role: asdict(f) for role, f in self.failed_participants.items()}
        return out
