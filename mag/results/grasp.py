"""One scored (candidate, IK branch) pair as a planner consumes it: indices, poses and the joint path."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray


def se3_to_dict(M: pin.SE3) -> dict[str, list[float]]:
    """``{"position": [x, y, z] m, "quaternion": [qx, qy, qz, qw]}`` of a pose."""
    q = pin.Quaternion(M.rotation).coeffs()
    return {"position": [float(v) for v in M.translation], "quaternion": [float(v) for v in q]}


@dataclass(frozen=True)
class Grasp:
    """A (candidate, branch) pair of an :class:`~mag.results.evaluation.Evaluation`, with its poses and joint path.

    Arrays are read-only copies; for an infeasible pair the joint arrays and indices are NaN.

    Attributes:
        index: Row of the pair in the evaluation it came from.
        candidate_id: Candidate id (1-based). branch: IK branch name.
        C, D, R, MAG: Time-averaged indices in [0, 1] (NaN when infeasible).
        feasible: True when the arm follows the task with this pair. reason: "" or why not.
        saturated: True where ``max_tau_ratio`` or ``max_qd_ratio`` exceeds 1.
        max_tau_ratio, max_qd_ratio: Peak ``|tau| / effort`` and ``|qd| / velocity`` limit.
        grasp_in_object: EE (tool) frame in the object COM frame: rotation ``R_g``, translation ``r_p`` [m].
        ee_in_world: EE frame in the world at the first sample, ``object_in_world(t0) * grasp_in_object``
            [m]; equal to the forward kinematics of ``q[0]`` for a feasible pair.
        ee_path: (K, 4, 4) the EE frame in the world at every sample, ``object_in_world(t_k) *
            grasp_in_object`` (homogeneous transforms, translation [m]): the commanded tool path, equal
            to the forward kinematics of ``q[k]`` for a feasible pair; ``ee_path[0]`` is ``ee_in_world``.
        t: (K,) sample times [s].
        q: (K, nq) joint path [rad]. qd, qdd: (K, nv) rates [rad/s], [rad/s^2].
        tau: (K, nv) joint torques [N m] (object fused to the last link, task gravity).
        is_com: True for the candidate at the object COM.
        start_distance: Distance of ``q[0]`` from the ``q_start`` given to :func:`mag.evaluate` (norm of
            the wrapped joint differences, rad and m; NaN when none was given).
        clearance: Least distance [m] of the path to the environment and to the arm itself (NaN: not checked).
        measures: The manipulability measures' time averages and minima over the path, by column name
            (``"yoshikawa_mean"``, ``"asada_fused_min"``, ...: :data:`mag.scoring.measures.MEASURE_COLUMNS`,
            docs/method.md#manipulability-measures); NaN when infeasible or not computed.
    """

    index: int
    candidate_id: int
    branch: str
    C: float
    D: float
    R: float
    MAG: float
    feasible: bool
    reason: str
    saturated: bool
    max_tau_ratio: float
    max_qd_ratio: float
    grasp_in_object: pin.SE3
    ee_in_world: pin.SE3
    ee_path: NDArray[np.float64]
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    tau: NDArray[np.float64]
    is_com: bool
    start_distance: float = float("nan")
    clearance: float = float("nan")
    measures: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """Plain Python values: scalars, poses as ``{"position", "quaternion" (x, y, z, w)}`` (``ee_path``:
        a list of K of them), arrays as nested lists (NaN stays ``float("nan")``)."""
        out: dict[str, object] = {}
        for name in ("index", "candidate_id", "branch", "C", "D", "R", "MAG", "feasible", "reason", "saturated",
                     "max_tau_ratio", "max_qd_ratio", "is_com", "start_distance",
                     "clearance"):
            out[name] = getattr(self, name)
        out["measures"] = dict(self.measures)
        out["grasp_in_object"] = se3_to_dict(self.grasp_in_object)
        out["ee_in_world"] = se3_to_dict(self.ee_in_world)
        out["ee_path"] = [se3_to_dict(pin.SE3(M[:3, :3], M[:3, 3])) for M in self.ee_path]
        for name in ("t", "q", "qd", "qdd", "tau"):
            out[name] = np.asarray(getattr(self, name)).tolist()
        return out
