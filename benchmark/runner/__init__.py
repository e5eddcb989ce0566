"""The benchmark runner: experiment files into jobs, isolated workers, local pool or Dask, the store."""
