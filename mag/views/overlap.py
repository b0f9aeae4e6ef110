"""Where the arm's links pass through the object it holds (drawn links are straight joint-to-joint segments)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.results.evaluation import Evaluation
from mag.views.surfaces import inside_object


def chain_points(robot: Robot, data: pin.Data, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """World positions [m] of the base, the joints on the chain to the tool frame, then the tool frame."""
    pin.forwardKinematics(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    tool = robot.model.frames[robot.ee_frame_id]
    chain = list(robot.model.supports[tool.parentJoint])[1:]
    pts = [robot.base_in_world.translation] + [data.oMi[j].translation for j in chain]
    pts.append(data.oMf[robot.ee_frame_id].translation)
    return np.array(pts)


def object_pose(M_ee: pin.SE3, r_p: NDArray[np.float64], R_g: NDArray[np.float64]) -> pin.SE3:
    """World pose of the object held at grasp point ``r_p`` [m] with grasp orientation ``R_g``
    (EE axes in the object frame): R_obj = R_ee R_g^T, p_obj = p_ee - R_obj r_p."""
    R_obj = M_ee.rotation @ np.asarray(R_g).T
    return pin.SE3(R_obj, M_ee.translation - R_obj @ np.asarray(r_p))


def links_through_object(robot: Robot, ev: Evaluation, index: int, obj: GraspObject,
                         margin: float = 1e-3) -> dict[int, float]:
    """Links (1-based, from the base) that pass through the held object, with the share of samples
    (0..1] at which they do, for pair ``index`` of ``ev``. Each link is the straight segment between
    consecutive distinct chain points, tested at 20 points short of its far end (the tool point itself touches)."""
    data = robot.model.createData()
    s = np.linspace(0.0, 1.0, 21)[:-1]
    hits: dict[int, int] = {}
    K = len(ev.t)
    q = ev.joint_series(index).q[0]
    for k in range(K):
        pts = chain_points(robot, data, q[k])
        pose = object_pose(data.oMf[robot.ee_frame_id], ev.r_p[index], ev.R_g[index])
        pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]]
        for j in range(len(pts) - 1):
            seg = pts[j] + s[:, None] * (pts[j + 1] - pts[j])
            local = (seg - pose.translation) @ pose.rotation
            if inside_object(obj, local, margin).any():
                hits[j + 1] = hits.get(j + 1, 0) + 1
    return {j: n / K for j, n in sorted(hits.items())}
