"""Campaigns: a base scenario and the keys a sweep varies (:mod:`.campaign`), run case by
case (:mod:`.runner`) by an executor (:mod:`.executor`: a local pool, :mod:`.pool`, or a
Dask cluster, :mod:`.dask_executor`) for a sweep (:mod:`.sweep`) into ``cases.csv`` (:mod:`.store`), then reported
(:mod:`.report`); the ``rendezvous sweep`` command (:mod:`.cli`).  The shipped campaign
files (``*.toml``) are here too."""
