"""macroswarm: field-based compositional swarm programming (MacroSwarm), vectorised.

Layers, each importing only those below it (``tests/test_layering.py`` checks the directions):

- ``core``: the aggregate language (fields, ``rep``, ``share``, ``nbr``, ``branch``, ``align``);
- ``lib``: general aggregate blocks (gradients, spreading, accumulation, election, timers);
- ``swarm``: the MacroSwarm blocks (movement, flocking, leader, team, pattern, planning,
  consensus);
- ``engine``: the one round runtime every platform shares (environment, inboxes, commit);
- ``metrics``: ``Frame`` (what a metric sees of a recorded sample) and the metrics of a frame
  (the paper's in ``metrics.paper``);
- ``sim``: the simulator (``Network``, ``Simulation``, world models, neighbour search, recording);
- ``scenarios``: the registry and the ready scenarios;
- ``viz``: pictures, the browser viewer, animations, notebook displays;
- ``experiments`` (runs, sweeps, the paper's reproduction), ``runtime`` (real devices over
  Zenoh) and ``learn`` (gradients through a run, tuning, learned blocks, RL environments);
- ``cli``: the ``macroswarm`` command (parsing and printing only).
"""

__version__ = "0.1.0"
