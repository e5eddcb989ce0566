"""The benchmark runner: experiment files into jobs, isolated worker processes, local pool and Dask, the SQLite store."""
