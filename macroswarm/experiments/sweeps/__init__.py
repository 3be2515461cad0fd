"""Sweeps: a grid of settings × seeds (:mod:`.grid`), batched into replicas (:mod:`.batching`),
run locally or on Dask (:mod:`.runners`), kept as a resumable dataset (:mod:`.dataset`),
aggregated and drawn (:mod:`.aggregate`, :mod:`.figures`); ``macroswarm sweep`` (:mod:`.cli`).
"""
