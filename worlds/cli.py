"""``cosim worlds``: generate world files by family, difficulty and seed, and draw them.

::

    cosim worlds --family passage --family trap --difficulty 0.25 0.5 --seeds 0-9 -o worlds/
    cosim worlds --family all --difficulty 0 0.33 0.67 1 --plot docs/worlds.png

One line per world on stdout. Bad input ends in one line on stderr, ``cosim worlds: ...``, and exit
code 2: a bad value while the command line is parsed (the parser's own one-line errors), an
unusable output afterwards (caught here, so this module needs nothing of the orchestrator).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from worlds.names import FAMILY_NAMES as FAMILIES
from worlds.names import WorldError

if TYPE_CHECKING:
    from worlds.generator import GeneratedWorld

EXIT_OK, EXIT_USAGE = 0, 2
MAX_WORLDS = 100_000  # worlds of one command
PLOT_COLUMNS = 8  # --plot draws at most this many worlds of each family


def family(text: str) -> str:
    if text != "all" and text not in FAMILIES:
        raise argparse.ArgumentTypeError(f"must be one of {', '.join(FAMILIES)} or all, got {text!r}")
    return text


def difficulty(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be numbers in [0, 1], got {text!r}")
    return value


def seeds(text: str) -> list[int]:
    """``0-9``, ``1,5,7`` or a mix (``0-3,10``): whole numbers >= 0, in order, each once."""
    out: dict[int, None] = {}
    for part in text.split(","):
        lo, dash, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi if dash else lo)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be seeds like 0-9 or 1,5,7, got {text!r}") from None
        if first < 0 or last < first:
            raise argparse.ArgumentTypeError(f"must be ranges lo-hi with 0 <= lo <= hi, got {part.strip()!r}")
        if len(out) + last - first + 1 > MAX_WORLDS:
            raise argparse.ArgumentTypeError(f"must name at most {MAX_WORLDS} seeds, got {text!r}")
        out.update(dict.fromkeys(range(first, last + 1)))
    return list(out)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``worlds`` on a command's subparsers (its ``func`` is :func:`run`)."""
    p = subparsers.add_parser("worlds", help="generate solvable scenario files of world families (passage, corridor, "
                                             "doorway, clutter, crossing, crowd, trap) and draw them")
    p.set_defaults(func=run)
    p.add_argument("--family", type=family, action="append", default=[], metavar="NAME",
                   help=f"a family, repeatable: {', '.join(FAMILIES)}, or all (default all)")
    p.add_argument("--difficulty", type=difficulty, nargs="+", default=[0.5], metavar="D",
                   help="difficulties in [0, 1], rounded to 0.01 (default 0.5)")
    p.add_argument("--seeds", type=seeds, default=[0], help="seeds, e.g. 0-9 or 1,5,7 (default 0)")
    p.add_argument("-o", "--out", type=Path, default=None, metavar="DIR",
                   help="write one TOML file per world into DIR (<family>_d<difficulty>_s<seed>.toml)")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                   help=f"draw the worlds into a PNG, one row per family (its first {PLOT_COLUMNS} worlds)")
    return p


def _selection(args: argparse.Namespace) -> list[tuple[str, float, int]]:
    families = list(FAMILIES) if not args.family or "all" in args.family else list(dict.fromkeys(args.family))
    levels = list(dict.fromkeys(round(d, 2) for d in args.difficulty))
    chosen = [(f, d, s) for f in families for d in levels for s in args.seeds]
    if len(chosen) > MAX_WORLDS:
        raise WorldError(f"that is {len(chosen)} worlds, more than {MAX_WORLDS}: choose fewer seeds, difficulties "
                         "or families")
    return chosen


def _line(world: GeneratedWorld, where: str) -> str:
    m = world.measures
    return (f"{where}: route {m.route_length_m:.2f} m, tortuosity {m.tortuosity:.2f}, closest obstacle "
            f"{m.closest_obstacle_m:.2f} m, visibility {m.visibility_m:.2f} m, dispersion {m.dispersion:.2f}, "
            f"characteristic dimension {m.characteristic_dimension_m:.2f} m (attempt {world.attempt})")


def _check_outputs(args: argparse.Namespace) -> None:
    """Fail before generating anything when an output cannot be written."""
    if args.out is not None:
        if args.out.exists() and not args.out.is_dir():
            raise WorldError(f"-o {args.out} exists and is not a directory")
        args.out.mkdir(parents=True, exist_ok=True)
    if args.plot is not None:
        if args.plot.suffix.lower() != ".png":
            raise WorldError(f"--plot {args.plot} must name a .png file")
        if args.plot.is_dir() or not args.plot.parent.is_dir():
            raise WorldError(f"--plot {args.plot}: its directory {args.plot.parent} does not exist"
                             if not args.plot.parent.is_dir() else f"--plot {args.plot} is a directory")


def _generate_all(args: argparse.Namespace) -> dict[str, list[GeneratedWorld]]:
    from worlds.generator import generate, world_name, write  # numpy and the families: when the command runs

    rows: dict[str, list[GeneratedWorld]] = {}
    for fam, level, seed in _selection(args):
        world = generate(fam, level, seed)
        where = str(write(world, args.out)) if args.out is not None else world_name(fam, level, seed)
        print(_line(world, where), flush=True)
        rows.setdefault(fam, []).append(world)
    return rows


def run(args: argparse.Namespace) -> int:
    """``cosim worlds``: the exit code (2 with one line on stderr for bad input)."""
    try:
        _check_outputs(args)
        rows = _generate_all(args)
        if args.plot is not None:
            from worlds.plot import plot_worlds

            shown = [r[:PLOT_COLUMNS] for r in rows.values()]
            note = "" if all(len(r) <= PLOT_COLUMNS for r in rows.values()) else \
                f" (the first {PLOT_COLUMNS} worlds of each family)"
            print(f"figure: {plot_worlds(shown, args.plot)}{note}")
    except WorldError as err:
        print(f"cosim worlds: {err}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as err:
        print(f"cosim worlds: cannot write {err.filename or 'the output'}: {err.strerror}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK
