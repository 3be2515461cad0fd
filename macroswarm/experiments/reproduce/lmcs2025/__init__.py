"""MacroSwarm (Aguzzi, Casadei, Viroli, LMCS 2025), Sect. 6: the studies and presets
(:mod:`.studies`), the claims and their verdicts (:mod:`.claims`) and the figures
(:mod:`.figures`).
"""
