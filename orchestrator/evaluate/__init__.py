"""``cosim evaluate``: controllers on generated worlds, families x difficulty levels x seeds of one
part of the fixed seed split (``worlds.split``), through the batch machinery, and the evaluation
table (success with Wilson intervals, collisions by kind, timeouts, time over the shortest route's,
the BARN-style score), with paired comparisons.

Doors: ``plan`` (the worlds and the variants: what an evaluation runs), ``stats`` (the paired
tests), ``report`` (evaluation.md and results.csv), ``command`` (the command).
"""
