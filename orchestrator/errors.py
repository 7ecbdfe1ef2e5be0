"""The orchestrator's errors: one base class, a subclass for each way a ``cosim`` command fails.

::

    CosimError       anything cosim reports as one line on stderr, never as a traceback
    ├── CliError     bad input: arguments, options, scenario files, an unusable --out       (exit 2)
    ├── LogError     a run.mcap that cannot be read: missing, empty, not MCAP              (exit 2)
    │   └── NoEpisodeError  a readable run.mcap without an episode to view (cosim view)
    ├── RunError     a run that could not start: a participant missing, dead or unreachable (exit 1)
    └── DiskError    a file that could not be written (a full disk, a read-only one): what was lost (exit 1)

Each class carries the exit code ``cosim`` ends with when it is raised to the top; a message says
what went wrong and what to do about it. Errors of other packages (``ScenarioError``,
``ControllerError``, ``TransportError``) are turned into one of these where the orchestrator meets them.
"""

from __future__ import annotations

from typing import ClassVar

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
STOPPED = ("the batch stopped: the episodes with a summary.json are kept, the others and the reports were not "
           "written; free the disk and run the same command again to resume")


class CosimError(Exception):
    """Base of every orchestrator error."""

    exit_code: ClassVar[int] = EXIT_FAILED


class CliError(CosimError):
    """Bad input from the user."""

    exit_code = EXIT_USAGE


class LogError(CosimError):
    """A log file that cannot be read."""

    exit_code = EXIT_USAGE


class NoEpisodeError(LogError):
    """A log that holds no episode to show (no world, or no step record)."""


class RunError(CosimError):
    """A run that could not be started."""

    exit_code = EXIT_FAILED


class DiskError(CosimError):
    """A file of a run or batch that could not be written; the message names it and what was lost."""

    exit_code = EXIT_FAILED


def is_disk_error(err: BaseException) -> bool:
    """An OSError of the file system (no space, quota, read-only, I/O, or one naming a file), not one of
    a socket or a process."""
    import errno

    return isinstance(err, OSError) and (
        err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EFBIG) or err.filename is not None)


def naming(err: OSError, where: object) -> OSError:
    """``err``, made to name ``where`` when it names no file (a write through an open file object fails
    without a file name: the episode's directory is what could not be written)."""
    if err.filename is None:
        err.filename = str(where)
    return err


def disk_error(err: OSError, lost: str) -> DiskError:
    """A DiskError for ``err``: the path, the system's reason, and what was lost."""
    where = f" {err.filename}" if err.filename else ""
    return DiskError(f"cannot write{where}: {err.strerror or err}; {lost}")
