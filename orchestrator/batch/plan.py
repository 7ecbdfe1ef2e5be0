"""A batch's plan and its episodes: what decides their results, and resuming a batch by it.

An ``Episode`` is one scenario x controller x seed of the batch, a ``Result`` what became of it.
A batch directory holds its plan (batch-plan.json: everything that decides the episodes'
results); run again with the same plan it runs only the episodes without a finished summary.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from bus_schemas.messages import recorded_name
from bus_schemas.scenario import Scenario
from orchestrator.config import SEED_MAX
from orchestrator.errors import CliError

_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")
PLAN_FILE = "batch-plan.json"
PLAN_VERSION = 1


@dataclass(frozen=True)
class Episode:
    scenario: Scenario
    controller: str
    seed: int
    source: str = ""  # the scenario as given on the command line (a built-in name or a file); "" : its name

    def label(self, index: int) -> str:
        """The episode's directory name: unique in the batch (its index) and safe as a path."""
        name = _SAFE.sub("_", f"{self.scenario.name}__{recorded_name(self.controller)}__seed{self.seed}")
        return f"{index:04d}_{name}"


# What the table, report.md and cosim evaluate read of a summary; a batch keeps only these of each
# episode (a whole summary, its resolved scenario included, is ~30 kB in memory: 300 MB over 10,000
# episodes) and reads the rest from summary.json, one episode at a time, for batch.json and results.csv.
KEPT = ("outcome", "reason", "scenario", "controller", "seed", "steps", "collisions", "collision_kind",
        "collision_kinds", "min_clearance_m", "cross_track_rms_m", "cross_track_max_m", "heading_rms_rad",
        "time_to_goal_s", "rejoin_time_s", "behaviour_switches", "behaviour_steps")


@dataclass(frozen=True)
class Result:
    """What became of one episode of a batch: its summary (summary.json as a dict), or why it has none."""

    episode: Episode
    dir: Path
    record: dict[str, Any] | None  # with ``compacted`` only the KEPT fields: the rest is in dir/summary.json
    reason: str = ""  # why there is no summary (the episode could not run)
    compacted: bool = False

    def compact(self) -> Result:
        """This result with only the KEPT fields of its summary, if the whole one is in dir/summary.json."""
        if self.record is None or self.compacted or not (self.dir / "summary.json").is_file():
            return self
        return replace(self, record={k: self.record[k] for k in KEPT if k in self.record}, compacted=True)

    def summary(self) -> dict[str, Any] | None:
        """The whole summary (read again from summary.json if this result holds only part of it)."""
        if not self.compacted:
            return self.record
        return json.loads((self.dir / "summary.json").read_text())

    @property
    def outcome(self) -> str:
        return self.record["outcome"] if self.record is not None else "aborted"

    @property
    def why(self) -> str:
        """The reason the episode ended as it did."""
        return self.record.get("reason", "") if self.record is not None else self.reason

    @property
    def group(self) -> tuple[str, str]:
        """(scenario, controller) as the summary names them."""
        if self.record is not None and self.record.get("controller"):
            return self.record["scenario"], self.record["controller"]
        return self.episode.scenario.name, recorded_name(self.episode.controller)

    @property
    def seed(self) -> int:
        return self.episode.seed

    def metric(self, name: str) -> Any:
        """One of the summary's metrics; None without a summary."""
        return self.record.get(name) if self.record is not None else None

    def to_dict(self) -> dict[str, Any]:
        """The episode's entry in batch.json: its summary.json and its directory."""
        if self.record is not None:
            return {**self.summary(), "dir": str(self.dir)}
        ep = self.episode
        return {"outcome": "aborted", "reason": self.reason, "scenario": ep.scenario.name,
                "controller": recorded_name(ep.controller), "seed": ep.seed, "dir": str(self.dir)}



def parse_seeds(text: str) -> list[int]:
    """'0-9', '1,5,7' or '0-4,10' -> a sorted list of distinct seeds; ValueError with a message that
    follows the flag (``--seeds '3-1': ...``) otherwise."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise ValueError(f"{text!r}: an empty entry between commas; use ranges and lists like 0-9 or 1,5,7")
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError as err:
            raise ValueError(f"{text!r}: use ranges and lists like 0-9 or 1,5,7") from err
        if a < 0 or b < a or b > SEED_MAX:
            raise ValueError(f"{text!r}: seeds are 0 .. 2**63 - 1 and a range goes up, like 0-9")
        if b - a >= 1_000_000:
            raise ValueError(f"{text!r}: more than a million seeds in one range")
        seeds.update(range(a, b + 1))
    if not seeds:
        raise ValueError(f"{text!r} holds no seed: use e.g. 0-9")
    return sorted(seeds)


def format_seeds(seeds: Iterable[int]) -> str:
    """Seeds as parse_seeds reads them, runs written as ranges: [0, 1, 2, 5] -> '0-2,5'."""
    runs: list[list[int]] = []  # [first, last] of each run of consecutive seeds
    for n in sorted(set(seeds)):
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    return ",".join(f"{a}-{b}" if b > a else str(a) for a, b in runs)


# --- the plan: what decides the episodes' results, and resuming a batch by it ---------------------------


@dataclass(frozen=True)
class Plan:
    """A batch's configuration: every scenario x controller x seed, and what each episode is run with.

    Two batches with equal plans give the same episodes, in the same order, with the same results
    (``to_dict`` is batch-plan.json). How they are run (``--jobs``, ``--scheduler``) is not part of it.
    """

    sources: tuple[str, ...]  # the scenarios as given
    scenarios: tuple[Scenario, ...]  # as loaded (with --dynamics applied)
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    controller_options: dict[str, Any]
    dynamics: str | None
    step_timeout_s: float
    view: bool
    fmu_sha256: dict[str, str] = field(default_factory=dict)  # each FMU controller's file, by its recorded name

    def episodes(self) -> list[Episode]:
        return [Episode(sc, c, n, src) for src, sc in zip(self.sources, self.scenarios, strict=True)
                for c in self.controllers for n in self.seeds]

    def to_dict(self) -> dict[str, Any]:
        return {
            "plan_version": PLAN_VERSION,
            "scenarios": [{"source": src, "resolved": sc.to_dict()} for src, sc in zip(self.sources, self.scenarios,
                                                                                     strict=True)],
            "controllers": [recorded_name(c) for c in self.controllers], "seeds": format_seeds(self.seeds),
            "controller_options": self.controller_options, "dynamics": self.dynamics,
            "step_timeout_s": self.step_timeout_s, "view": self.view,
            **({"fmu_sha256": dict(self.fmu_sha256)} if self.fmu_sha256 else {}),
        }


def fmu_file(controller: str) -> Path | None:
    """The file of an ``fmu:PATH`` controller; None for any other."""
    return Path(controller[len("fmu:"):]).expanduser() if controller.startswith("fmu:") else None


def sha256_of(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def fmu_hashes(controllers: Iterable[str]) -> dict[str, str]:
    """The sha256 of each FMU controller's file by its recorded name (``fmu:heading.fmu``): what a
    batch plan keys on, so that a changed file is another batch and a moved, identical one the same.
    CliError for two different files of one name (the record could not tell them apart)."""
    out: dict[str, str] = {}
    for controller in controllers:
        path = fmu_file(controller)
        if path is None:
            continue
        name, sha = recorded_name(controller), sha256_of(path)
        if out.setdefault(name, sha) != sha:
            raise CliError(f"two different FMU controllers are named {name[len('fmu:'):]}: the record names an FMU by "
                           "its file name, so rename one of them")
        out[name] = sha
    return out


def _canonical(value: Any) -> Any:
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def resumable(out: Path, plan: Plan) -> bool:
    """True if out holds a batch of this plan (run it on); False if it holds no batch plan.

    CliError, naming what differs, if out holds the plan of another configuration: its results are
    never mixed with this one's or overwritten (``--force`` replaces them).
    """
    return same_plan(out / PLAN_FILE, _canonical(plan.to_dict()), "batch")


def same_plan(path: Path, ours: dict[str, Any], what: str) -> bool:
    """True if the plan file at path holds ``ours``; False if there is none; CliError (naming the keys
    that differ) if it holds another, or cannot be read."""
    if not path.is_file():
        return False
    try:
        theirs = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise CliError(f"{path} cannot be read ({err}): pass --force to replace that {what}, or choose another --out") \
            from err
    if not isinstance(theirs, dict):
        theirs = {}
    differ = [key for key in ours if ours[key] != theirs.get(key)]
    if differ:
        raise CliError(f"{path.parent} holds a{'n' if what[0] in 'aeiou' else ''} {what} of another configuration "
                       f"({', '.join(differ)} differ): pass --force to replace it, or choose another --out")
    return True


def write_plan(out: Path, plan: Plan) -> None:
    (out / PLAN_FILE).write_text(json.dumps(_canonical(plan.to_dict()), indent=2, sort_keys=True) + "\n")


def finished(out: Path, index: int, ep: Episode) -> Result | None:
    """The episode's result if its directory holds a finished summary (an aborted one is not finished)."""
    out_dir = out / ep.label(index)
    try:
        record = json.loads((out_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    ok = (isinstance(record, dict) and record.get("outcome") not in (None, "aborted")
          and record.get("log_complete") is not False  # a log that lacks messages: run it again
          and record.get("seed") == ep.seed and record.get("scenario") == ep.scenario.name
          and (out_dir / "run.mcap").is_file())
    return Result(ep, out_dir, record) if ok else None
