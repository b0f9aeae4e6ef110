"""Feasibility on the real robot beyond reach, limits, singularities and saturation: the arm against
itself, the held object and the world, and the gripper's opening (the collision and gripper checks land
here).

May import: mag.physics, mag.inputs and the ground floor.
"""

from mag.feasibility.collisions import ArmCollisions, arm_collisions
from mag.feasibility.shapes import object_shape

__all__ = ["ArmCollisions", "arm_collisions", "object_shape"]
