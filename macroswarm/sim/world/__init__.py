"""The world a swarm lives in: deployments, motion (kinematics), perception noise, faults
(message loss, failures), the environment's sensors and actuators, groups, and the
neighbour search (:mod:`.search`).
"""
