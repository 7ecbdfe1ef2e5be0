"""Priority arbitration of the behaviours: Du & Wang, section V.

"The priority of the avoiding obstacles behavior must precede that of the path tracking behavior."
Avoidance takes over when a predicted clearance falls below an activation distance (front and sides
have their own); it is released only when every clearance has stayed above a larger release
distance (hysteresis) for ``min_dwell_steps`` consecutive steps (dwell), during which the avoidance
behaviour keeps driving the robot on, past the obstacle. Activation is never delayed: safety first,
so the dwell applies to the release only. Each decision names the behaviour that produces the
command ("avoid" or "track").
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.base import ControllerError


class ArbiterConfigError(ControllerError):
    """Activation and release distances that would chatter or never release."""


@dataclass(frozen=True)
class ArbiterConfig:
    """Activation (on) and release (off) clearances [m], and the minimum dwell [steps]."""

    on_front_m: float = 0.5
    off_front_m: float = 0.8
    on_side_m: float = 0.25
    off_side_m: float = 0.4
    min_dwell_steps: int = 10

    def __post_init__(self) -> None:
        if not 0.0 <= self.on_front_m < self.off_front_m:
            raise ArbiterConfigError("need 0 <= on_front_m < off_front_m (hysteresis)")
        if not 0.0 <= self.on_side_m < self.off_side_m:
            raise ArbiterConfigError("need 0 <= on_side_m < off_side_m (hysteresis)")
        if int(self.min_dwell_steps) != self.min_dwell_steps or self.min_dwell_steps < 0:
            raise ArbiterConfigError("min_dwell_steps must be a whole number >= 0")


@dataclass(slots=True)  # built every step: not frozen, as a frozen one's __init__ pays an object.__setattr__ per field
class Decision:
    """Which behaviour commands this step, and whether avoidance just started or ended."""

    behaviour: str  # "avoid" or "track"
    started: bool
    released: bool


class Arbiter:
    """Hysteresis and dwell between path tracking and obstacle avoidance."""

    def __init__(self, config: ArbiterConfig) -> None:
        self.config = config
        self.avoiding = False
        self.clear_steps = 0

    def reset(self) -> None:
        self.avoiding = False
        self.clear_steps = 0

    def update(self, front_m: float, side_m: float) -> Decision:
        """One step with the predicted front clearance and the smaller predicted side clearance."""
        cfg = self.config
        started = released = False
        if not self.avoiding:
            if front_m < cfg.on_front_m or side_m < cfg.on_side_m:
                self.avoiding, started, self.clear_steps = True, True, 0
        else:
            clear = front_m > cfg.off_front_m and side_m > cfg.off_side_m
            self.clear_steps = self.clear_steps + 1 if clear else 0
            if self.clear_steps >= max(cfg.min_dwell_steps, 1):
                self.avoiding, released = False, True
        return Decision("avoid" if self.avoiding else "track", started, released)
