"""Do the controller's commands still match a reference version of the controller package?

Not a test: prints a table and exits 1 on a mismatch. For a speed-up of ``act()`` that must not
change behaviour beyond the last bits of a float (a different summation order, say). The reference
is the ``controller`` package of a git revision (default ``main``), extracted to a temporary
directory and imported as ``controller_ref`` beside the working tree's ``controller``.

Per built-in scenario and seed, two episodes through the in-process master
(``orchestrator.episode.inprocess.run_inprocess``: no bus, each message through the codec as a node gets it):

1. the reference controller drives; the working tree's controller is fed the very same
   observations (same task, same order) and its command is compared with the reference's at every
   step: the largest |dv| and |dw|, and the steps whose behaviour label differs;
2. the working tree's controller drives on its own; its outcome and step count are compared with
   those of the reference's episode.

Run with ``PYTHONPATH=. python bench/check_act.py [--ref REV] [--seeds N] [--controller NAME]``.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN_ID = "check"


def reference_package(rev: str, into: Path) -> None:
    """Extract ``controller/`` of ``rev`` into ``into/controller_ref`` with its imports renamed."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "controller"], check=True,
                          capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    src, dst = into / "controller", into / "controller_ref"
    src.rename(dst)
    pattern = re.compile(r"\b(from|import) controller\b")
    for py in dst.rglob("*.py"):  # the imports, and the registry's "controller.module:Class" names
        text = pattern.sub(r"\1 controller_ref", py.read_text(encoding="utf-8"))
        py.write_text(text.replace('"controller.', '"controller_ref.'), encoding="utf-8")


_KEPT: list[tempfile.TemporaryDirectory] = []  # the extracted packages, removed at exit


def reference_make(rev: str):
    """``make`` of the controller package of ``rev``, imported as ``controller_ref``."""
    tmp = tempfile.TemporaryDirectory()
    _KEPT.append(tmp)
    reference_package(rev, Path(tmp.name))
    sys.path.insert(0, tmp.name)
    return importlib.import_module("controller_ref.base").make


class Shadowed:
    """Drives with ``drivers``; ``shadow`` gets every task and observation too, its commands compared."""

    def __init__(self, drivers, shadow) -> None:
        self.drivers, self.shadow = drivers, shadow
        self.dv_max = self.dw_max = 0.0
        self.labels, self.first = 0, None

    def params(self):
        return self.drivers.params()

    def reset(self, task) -> None:
        self.drivers.reset(task)
        if self.shadow is not None:
            self.shadow.reset(task)

    def act(self, obs):
        a = self.drivers.act(obs)
        if self.shadow is not None:
            b = self.shadow.act(obs)
            dv, dw = abs(float(a.v_mps) - float(b.v_mps)), abs(float(a.w_radps) - float(b.w_radps))
            if (dv or dw or a.behaviour != b.behaviour) and self.first is None:
                self.first = obs.k
            self.dv_max, self.dw_max = max(self.dv_max, dv), max(self.dw_max, dw)
            self.labels += a.behaviour != b.behaviour
        return a


def episode(sc, seed: int, drivers, shadow=None):
    """One episode driven by ``drivers`` (a made controller) through the in-process master;
    ``shadow`` (optional) gets every observation too. Returns (outcome, steps, max |dv|, max |dw|,
    behaviour mismatches, first mismatch step or None)."""
    from orchestrator.episode.inprocess import run_inprocess

    pair = Shadowed(drivers, shadow)
    end = run_inprocess(sc, seed, pair, run_id=RUN_ID)
    return end.outcome, end.k, pair.dv_max, pair.dw_max, pair.labels, pair.first


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", default="main", help="git revision of the reference controller (default main)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per scenario (0, 1, ...)")
    parser.add_argument("--controller", default="fnn_flc")
    parser.add_argument("--scenario", action="append", help="only these (default: every built-in one)")
    args = parser.parse_args()
    from bus_schemas.scenario import builtin_names, load
    from controller.base import make

    make_ref = reference_make(args.ref)
    names = args.scenario or builtin_names()
    print(f"reference: controller/ of {args.ref}; controller {args.controller}; seeds 0..{args.seeds - 1}")
    print("| scenario | seed | outcome ref | outcome new | steps ref | steps new | max abs dv | max abs dw "
          "| label diffs | first diff step |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    worst_v = worst_w = 0.0
    same = True
    started = time.perf_counter()
    for name in names:
        sc = load(name)
        for seed in range(args.seeds):
            ref_out, ref_steps, dv, dw, labels, first = episode(sc, seed, make_ref(args.controller, {}),
                                                                make(args.controller, {}))
            new_out, new_steps, *_ = episode(sc, seed, make(args.controller, {}))
            worst_v, worst_w = max(worst_v, dv), max(worst_w, dw)
            ok = ref_out == new_out and ref_steps == new_steps and labels == 0
            same &= ok
            print(f"| {name} | {seed} | {ref_out} | {new_out} | {ref_steps} | {new_steps} | {dv:.3g} | {dw:.3g} "
                  f"| {labels} | {'' if first is None else first} |", flush=True)
    print(f"\nlargest |dv| {worst_v:.3g} m/s, largest |dw| {worst_w:.3g} rad/s over every step; outcomes, "
          f"step counts and labels {'all the same' if same else 'DIFFER'} ({time.perf_counter() - started:.0f} s)")
    return 0 if same and max(worst_v, worst_w) <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
