"""macroswarm: field-based compositional swarm programming (MacroSwarm), vectorised.

Layers (imports go one way, top to bottom of this list): ``core`` (the language),
``lib`` (general aggregate blocks), ``swarm`` (MacroSwarm blocks), ``sim`` (simulator),
``scenarios`` / ``cli`` on top.
"""

__version__ = "0.1.0"
