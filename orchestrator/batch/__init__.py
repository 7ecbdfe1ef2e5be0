"""``cosim batch``: many seeded episodes, here or on a Dask cluster, and the reports that compare them.
"""
