"""One run of a scenario: ``macroswarm run`` / ``rerun`` (:mod:`.run`), progress and signals,
the live stream, the JAX compilation cache, and the fingerprint that names a configuration.
"""
