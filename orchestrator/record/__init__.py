"""The record of an episode: run.mcap and what is computed from it.

Doors: ``recorder`` (``Recorder`` writes run.mcap, ``read_log`` reads it back), ``metrics``
(``episode_summary``, ``summarize``: the numbers from the plant's record), ``summary`` (``Summary``:
summary.json as types), ``inspect`` (``inspect_log``, ``load_log``: what a run.mcap holds), ``plot``
(``plot_run``: trajectory.png and errors.png); ``command`` (``cosim inspect``, ``cosim plot`` of a run).
"""
