"""One episode: start or attach to the participants, supervise them, drive and follow the episode.

Doors: ``host`` (``Host``: the plant and controller processes and the session to them),
``run`` (``run``: one ``cosim run``; ``run_episode``: one episode through a host), ``follow``
(``Follower``: the episode on the bus, what enters its log), ``procs`` (starting and ending
processes, ``free_loopback_port``); ``inprocess`` (``run_inprocess``: the one in-process master, the
plant and a controller in one process in the bus's order); ``command`` (``cosim run``).
"""
