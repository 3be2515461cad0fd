"""Experiments on top of the simulator: running and saving scenarios, progress."""
