"""``cosim view``: a run's view.mcap from its run.mcap."""

from __future__ import annotations

import argparse

from orchestrator.errors import EXIT_OK, CliError
from orchestrator.outdir import log_path
from orchestrator.view.foxglove_log import write_view


def cosim_view(args: argparse.Namespace) -> int:
    path = log_path(args.log)
    out = args.out or path.parent / "view.mcap"
    if out.is_dir():
        raise CliError(f"--out {out} is a directory; name the file, e.g. {out / 'view.mcap'}")
    steps = write_view(path, out)  # a log that cannot be read is a LogError: exit 2
    print(f"{out} ({steps} steps, simulated time)")
    return EXIT_OK
