"""The simulator's driver: the configuration (:class:`~.simulation.Simulation`), the state
(:mod:`.state`), one tick written once for numpy and JAX (:mod:`.tick`), chunks of ticks
(:mod:`.chunks`), the first state (:mod:`.initial`) and the fixed-topology engine
(:mod:`.network`).
"""
