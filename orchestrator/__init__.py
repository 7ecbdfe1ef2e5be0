"""The orchestrator: the cosim CLI that starts, supervises and logs runs.

The front door: ``cli`` (the commands), ``args`` (argument types), ``config`` (RunConfig, defaults,
bounds), ``errors`` (the error hierarchy and exit codes), ``checks`` (the scenario and the controller
checked before a run), ``outdir`` (the output directories). Each job in its subpackage:

- ``episode``: start or attach to the participants, supervise them, one episode, follow it on the bus
- ``record``: run.mcap written and read, the metrics, summary.json, ``cosim inspect``, a run's figures
- ``batch``: the plan, the local and the cluster runner, the table and reports, the batch figures
- ``view``: the episode for Foxglove (view.mcap, the live server, the panel layout)
- ``bench``: ``cosim bench``
"""
