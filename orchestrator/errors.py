"""The orchestrator's errors: one base class, a subclass for each way a ``cosim`` command fails.

::

    CosimError       anything cosim reports as one line on stderr, never as a traceback
    ├── CliError     bad input: arguments, options, scenario files, an unusable --out       (exit 2)
    ├── LogError     a run.mcap that cannot be read: missing, empty, not MCAP              (exit 2)
    │   └── NoEpisodeError  a readable run.mcap without an episode to view (cosim view)
    └── RunError     a run that could not start: a participant missing, dead or unreachable (exit 1)

Each class carries the exit code ``cosim`` ends with when it is raised to the top; a message says
what went wrong and what to do about it. Errors of other packages (``ScenarioError``,
``ControllerError``, ``TransportError``) are turned into one of these where the orchestrator meets them.
"""

from __future__ import annotations

from typing import ClassVar

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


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
