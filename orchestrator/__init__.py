"""The orchestrator: the cosim CLI that starts, supervises and logs runs.

- ``cli``: the commands; ``args``: the parser and argument types; ``config``: RunConfig, defaults, bounds
- ``host``: the participant processes and the session to them; ``procs``: starting and ending processes
- ``run``: one episode through a host (reset, follow, summary); ``follow``: the episode on the bus
- ``metrics``: the numbers, from the plant's record; ``summary``: summary.json as types
- ``recorder``: run.mcap; ``logview``: what a run.mcap holds (``cosim inspect``); ``plot``: its figures
- ``batch``: many episodes in parallel and their table; ``errors``: the error hierarchy
"""
