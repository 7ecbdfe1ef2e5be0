"""The output directories of ``cosim run`` and ``cosim batch``: made now (an unusable one is a usage
error), never one that holds an earlier result unless forced, and what an earlier run or batch left
there."""

from __future__ import annotations

import os
import re
from pathlib import Path

from orchestrator.errors import CliError

BATCH_EPISODE_DIR = re.compile(r"^\d{4,}_.+__seed\d+$")  # batch Episode.label: NNNN_<scenario>__<controller>__seed<N>
BATCH_FILES = ("batch.json", "hosts", "batch-plan.json", "results.csv", "report.md", "success.png",
               "distributions.png")
PARTICIPANT_LOGS = ("plant.log", "controller.log")
RUN_FILES = ("run.mcap", "view.mcap", "summary.json", *PARTICIPANT_LOGS, "trajectory.png", "errors.png")


def out_dir(path: Path) -> Path:
    """The output directory, created now, so that an unusable one is a usage error, not a crash."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError as err:
        raise CliError(f"--out {path} exists and is not a directory") from err
    except OSError as err:
        raise CliError(f"cannot create the output directory {path}: {err.strerror}") from err
    probe = path / f".cosim-write-test-{os.getpid()}"
    try:  # an existing directory may still refuse files (permissions, chattr +i, a read-only mount)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise CliError(f"cannot write into the output directory {path}: {err.strerror}") from err
    return path


def earlier_output(path: Path, what: str) -> list[Path]:
    """What an earlier run (its files) or batch (batch.json, its episode directories, hosts/) left in path."""
    if what == "batch":
        return [p for p in path.iterdir() if p.name in BATCH_FILES or BATCH_EPISODE_DIR.match(p.name)]
    return ([path / name for name in RUN_FILES] + [path / aside(name) for name in PARTICIPANT_LOGS]
            + list(path.glob(".summary.json.*.tmp")))


def fresh_dir(path: Path, force: bool, what: str, clear: bool = True) -> Path:
    """The output directory of a run or batch: never one that holds an earlier result, unless forced.

    With ``force`` what an earlier run or batch wrote there is removed first (nothing else is
    touched), so the directory holds this one's results only; with ``clear`` False only checked,
    for :func:`clear_earlier` once the input is known good.
    """
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise CliError(f"{path} is not empty (an earlier {what}?): pass --force to write into it anyway, "
                           "or choose another --out")
        if clear:
            clear_earlier(path, what)
    return out_dir(path)


def aside(name: str) -> str:
    """Where ``cosim run --force`` keeps an earlier run's participant log until the input is known good."""
    return f".{name}.earlier"


def clear_earlier(path: Path, what: str, keep: tuple[str, ...] = ()) -> None:
    """Remove what an earlier run or batch wrote in path, but the names in ``keep``."""
    import shutil  # only here (it loads bz2 and lzma): cosim run starts the participants before all else

    for old in earlier_output(path, what):
        if old.name in keep:
            continue
        try:
            if old.is_dir():
                shutil.rmtree(old)
            else:
                old.unlink(missing_ok=True)
        except OSError as err:
            raise CliError(f"cannot replace {old}: {err.strerror}") from err


def first_missing(path: Path) -> Path | None:
    """The outermost directory of path that does not exist yet (None if path exists)."""
    missing = None
    for p in (path, *path.parents):
        if p.exists():
            break
        missing = p
    return missing


def log_path(arg: str) -> Path:
    """The run.mcap an argument names: the file, or the one in the run directory it names."""
    path = Path(arg)
    return path / "run.mcap" if path.is_dir() else path
