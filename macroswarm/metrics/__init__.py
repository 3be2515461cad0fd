"""Metrics of a recorded frame (formula and unit in each docstring); the paper's in :mod:`.paper`."""
