"""Ensembles: many variants of a base scenario run as Dask tasks (docs/ensembles.md).

``schema`` (the ensemble file), ``expand`` (file -> member scenarios and their ids), ``run``
(the members on a local or remote Dask cluster), ``aggregate`` (members table, exceedance
rasters), ``plots``, ``cost`` (``snowmps check``), ``report`` and ``cli`` (the commands).
Importing this package imports neither Dask nor numba.
"""
