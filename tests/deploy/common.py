"""What the deployment tests share: the recipe's certificates and config files, made in a test's
own directory, and the comparison of a run with the loopback reference."""

from __future__ import annotations

import subprocess
from pathlib import Path

from bench.lab.across import EPISODE_ARGS, RUN_ID  # noqa: F401 (the tests take them from here)
from orchestrator.record.recorder import read_messages
from tests.helpers import REPO, read_summary

DEPLOY = REPO / "docs" / "deploy"
CHANNELS = ("obs", "cmd", "step", "end", "task", "world")
# summary keys that name the run, the software or the configuration rather than what happened
IDENTITY = {"run_id", "scenario", "controller", "seed", "episode", "schema_version", "versions", "config",
            "failed_participants", "step_timeout_s"}


def make_certs(out: Path, *sans: str) -> Path:
    """The recipe's certificates (docs/deploy/make_certs.sh) in out."""
    done = subprocess.run(["bash", str(DEPLOY / "make_certs.sh"), str(out), *sans], capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    return out


def recipe_config(role: str, certs: Path, out_dir: Path, name: str | None = None) -> Path:
    """docs/deploy/ROLE.json5 as shipped, its certificate directory (``certs/``) pointed at certs."""
    text = (DEPLOY / f"{role}.json5").read_text()
    assert '"certs/' in text
    path = out_dir / f"{name or role}.json5"
    path.write_text(text.replace('"certs/', f'"{certs}/'))
    return path


def channel(out: Path, kind: str) -> list[bytes]:
    return [p for topic, p, _t in read_messages(out / "run.mcap") if topic.endswith("/" + kind)]


def metrics(out: Path) -> dict:
    """What happened in the run's episode: its summary without the run's identity and configuration."""
    return {k: v for k, v in read_summary(out).items() if k not in IDENTITY}


def assert_same_episode(out: Path, ref: Path, channels=CHANNELS, ignore=()) -> None:
    """The run in out has the same payloads on every channel and the same metrics as the reference."""
    for kind in channels:
        got, want = channel(out, kind), channel(ref, kind)
        assert got and got == want, f"{kind}: {len(got)} payloads, {len(want)} in the reference, or bytes differ"
    got, want = metrics(out), metrics(ref)
    for key in ignore:
        got.pop(key), want.pop(key)
    assert got == want, {k: (got.get(k), want.get(k)) for k in set(got) | set(want) if got.get(k) != want.get(k)}
