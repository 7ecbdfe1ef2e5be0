"""``cosim batch``: many seeded episodes, here or on a Dask cluster, and the reports that compare them.

Doors: ``runner`` (``run_batch``: the one place that picks the local or the cluster runner),
``plan`` (``Plan``, ``Episode``, ``Result``; resuming a batch), ``local`` and ``cluster`` (the two
runners), ``hosts`` (``Hosts``: one thread's plant and controller pairs), ``table`` and ``report``
(the table, results.csv, report.md), ``figures`` (``plot_batch``), ``command`` (the commands).
"""
