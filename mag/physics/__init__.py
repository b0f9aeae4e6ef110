"""Physics of one arm along a task: kinematics and joint rates (chain rates), inverse dynamics with the
payload fused to the last link (RNEA), peaks between samples, angle wrapping, the distance from a start
state, and the IK solvers (``mag.physics.ik``).

May import: mag.inputs and the ground floor.
"""
