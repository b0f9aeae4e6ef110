"""Inverse kinematics along a path: the solver interface and the solvers (docs/method.md#ik-solvers).

``base`` holds the branch record and the limit check; ``analytic_3r``, ``eaik_ik`` and ``numerical``
are the solvers (each imports only ``base``); ``select`` picks one for an arm.
"""

from mag.physics.angles import continuous_path, wrap_to_pi
from mag.physics.ik.analytic_3r import Analytic3R, Planar3RGeometry, planar_3r_geometry
from mag.physics.ik.base import BranchPath, IKSolver, check_limits
from mag.physics.ik.eaik_ik import EAIKChain, EAIKSolver, chain_of
from mag.physics.ik.numerical import NumericalIK
from mag.physics.ik.select import IKChoice, choose_ik, solver_for

__all__ = [
    "Analytic3R",
    "BranchPath",
    "EAIKChain",
    "EAIKSolver",
    "IKChoice",
    "IKSolver",
    "NumericalIK",
    "Planar3RGeometry",
    "chain_of",
    "check_limits",
    "choose_ik",
    "continuous_path",
    "planar_3r_geometry",
    "solver_for",
    "wrap_to_pi",
]
