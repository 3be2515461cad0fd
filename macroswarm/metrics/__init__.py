"""Metrics of a recorded frame (formula and unit in each docstring).

The paper's (Sect. 6.1) are in :mod:`.paper`.
"""
