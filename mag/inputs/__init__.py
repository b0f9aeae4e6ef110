"""Inputs: what a user hands mag. Robots (URDF + sidecar) and the robot library, grasped objects, tasks
and sampled trajectories, grasp candidates, scenes of several arms, poses, weights, the input schemas,
YAML reading and the bundled data files.

May import: the ground floor (mag.exceptions, mag.tolerances, mag.budget, ...) and nothing above it.
"""
