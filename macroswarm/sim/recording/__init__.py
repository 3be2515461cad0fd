"""What a run leaves behind: the sampler (:mod:`.recorder`), the metric file, and the
:class:`~.result.SimulationResult` read back from it.
"""
