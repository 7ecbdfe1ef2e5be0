"""``cosim bench``: what one lock-step costs.

Doors: ``suite`` (``run_bench``: everything, in one invocation), ``reference`` (the reference
scenario, ``MODES``), ``round_trips`` (the bare zenoh and TCP round trips; ``python -m
orchestrator.bench`` runs their child processes), ``inproc`` (the in-process step), ``bus_runs``
(``cosim run`` and ``cosim batch`` through the bus), ``table`` (the result as Markdown).
"""
