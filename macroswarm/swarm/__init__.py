"""MacroSwarm blocks: pure functions from sensing fields to velocity fields.

Families (one module each, named by intent; the paper's names are kept in snake_case):
:mod:`.movement` (``goTo``, ``explore``, ``obstacleAvoidance``...), :mod:`.flocking` and
:mod:`.neighbourhood` (``vicsek``, ``cuckerSmale``, ``reynolds``, ``OneHopNeighbourhood``...),
:mod:`.leader` (``alignWithLeader``, ``sinkAt``, ``spinAround``), :mod:`.team`
(``teamFormation``, ``isTeamFormed``, ``Team.insideTeam``), :mod:`.pattern` (``formShape``,
``line``, ``centeredCircle``, ``vShape``, ``isCircleFormed``), :mod:`.planning` (``plan``,
``execute.once`` / ``repeat``), :mod:`.consensus`. Every public name of those modules is also
available here, e.g. ``from macroswarm.swarm import v_shape, vicsek``. See ``docs/blocks.md``.
"""

from importlib import import_module

_FAMILIES = (
    "movement",
    "neighbourhood",
    "flocking",
    "leader",
    "team",
    "pattern",
    "planning",
    "consensus",
)

__all__: list[str] = []
for _name in _FAMILIES:
    _mod = import_module(f"{__name__}.{_name}")
    for _public in _mod.__all__:
        if _public not in globals():  # flocking re-exports the neighbourhood queries
            globals()[_public] = getattr(_mod, _public)
            __all__.append(_public)
del _name, _mod, _public
