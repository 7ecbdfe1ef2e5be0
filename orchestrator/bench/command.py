"""``cosim bench``: the command (its --json file checked before minutes of measuring)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from orchestrator.bench import suite
from orchestrator.bench.reference import MODES
from orchestrator.bench.table import table
from orchestrator.errors import EXIT_OK, CliError


def cosim_bench(args: argparse.Namespace) -> int:
    mode = MODES["tiny" if args.tiny else "quick" if args.quick else "full"]
    if args.json is not None:  # before minutes of measuring, not after
        _check_writable_file(args.json, "--json")
    result = suite.run_bench(mode, say=lambda text: print(f"cosim bench: {text}", file=sys.stderr, flush=True))
    print(table(result))
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
        except OSError as err:
            raise CliError(f"cannot write {args.json}: {err.strerror}") from err
    return EXIT_OK


def _check_writable_file(path: Path, option: str) -> None:
    """A file that can be written where path names it (its directory exists and is writable)."""
    if path.is_dir():
        raise CliError(f"{option} {path} is a directory; name the file, e.g. {path / 'bench.json'}")
    parent = path.parent
    if not parent.is_dir():
        raise CliError(f"{option} {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CliError(f"{option} {path}: not writable")
