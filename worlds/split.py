"""The fixed split of generated worlds' seeds into three disjoint parts (one seed is one world and its
episode: the world's seed and the run's seed are the same number).

- **tune** seeds: for development, to look at and tune on;
- **gate** seeds: the regression gate in the test suite (a few per family);
- **test** seeds: never used while tuning and never in the suite; the reported numbers.

Fixed before any tuning; change them only with a note of why, since every reported number depends on
which worlds were seen while tuning.
"""

from __future__ import annotations

TUNE = range(0, 1000)
GATE = range(1000, 2000)
TEST = range(100_000, 110_000)
SPLITS = {"tune": TUNE, "gate": GATE, "test": TEST}


def seeds(split: str, count: int) -> list[int]:
    """The first ``count`` seeds of ``split``."""
    part = SPLITS[split]
    if not 0 < count <= len(part):
        raise ValueError(f"{split} has {len(part)} seeds, asked for {count}")
    return list(part[:count])


def split_of(seed: int) -> str | None:
    """Which part ``seed`` is in, or None."""
    return next((name for name, part in SPLITS.items() if seed in part), None)
