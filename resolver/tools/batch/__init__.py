"""Batches of paths: resolve_many on local processes or Dask, path sets, `resolver batch`."""
