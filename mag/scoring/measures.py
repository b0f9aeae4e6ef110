"""Standard manipulability measures beside MAG, per sample, batched (docs/method.md#manipulability-measures).

Every function here takes plain arrays with leading batch axes: task Jacobians ``J`` (..., m, nv) (rows
of the task space, world-aligned, at the tool frame: [v; omega] spatial, [vx, vy, omega_z] planar),
joint-space inertia matrices ``M`` (..., nv, nv) [kg m^2, kg m, kg], gravity torques ``g`` (..., nv)
[N m] and the effort limits ``tau_max`` (nv,) [N m]. :func:`state_dynamics` is the one Pinocchio
stage: M and g at every state, for the arm alone and with the object fused to its last link.

The measures (Yoshikawa 1985, Klein and Blaho 1987, Asada 1983, Chiacchio 1992):

=======================  ====================================================================
``yoshikawa``            ``sqrt(det(J J^T))``: the velocity ellipsoid's volume over the unit ball's
``inv_condition``        ``sigma_min(J) / sigma_max(J)`` (1: isotropic)
``min_singular``         ``sigma_min(J)``: the shortest semi-axis of the velocity ellipsoid
``force_volume``         volume of the force ellipsoid ``{f : |W^-1 J^T f| <= 1}``, ``W = diag(tau_max)``:
                         ``V_m / sqrt(det(J W^-2 J^T))`` with ``V_m`` the unit m-ball's volume
``asada``                ``lambda_min / lambda_max`` of the Cartesian inertia ``J^+T M J^+``
``dynamic``              ``sqrt(det(A A^T))``, ``A = J M^-1 W``: product of the semi-axes of the
                         acceleration ellipsoid ``{J M^-1 tau : |W^-1 tau| <= 1}`` (at rest)
``dynamic_gravity``      radius of the largest ball about zero acceleration inside that ellipsoid
                         once gravity shifts its centre to ``-J M^-1 g`` (0 when the shifted ellipsoid
                         does not contain zero: the limits cannot hold the load in some direction);
                         without gravity it is the shortest semi-axis ``sigma_min(A)``
=======================  ====================================================================

The inertial ones come twice: for the arm alone and, suffixed ``_fused``, with the object fused to the
last link (as mag's torques are). The kinematic ones do not see the payload. The paper's D
(eq. 8, before the normalisation over pairs) is ``yoshikawa``: ``det(J* J*^T) = det(J J^T)`` as
``det G = 1``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.inputs.candidates import Candidate
from mag.inputs.robot import Robot, clear_payload, payload_inertia
from mag.physics.dynamics import BatchedRNEA, held_in_tool, payload_torques
from mag.scoring.terms import time_average

if TYPE_CHECKING:
    from mag.physics.chain_inertia import ChainModel

KINEMATIC = ("yoshikawa", "inv_condition", "min_singular", "force_volume")
"""Measures of J and the effort limits only (the payload does not enter)."""
INERTIAL = ("asada", "dynamic", "dynamic_gravity")
"""Measures of J, M and g, for the arm alone and (suffix ``_fused``) with the object fused."""
MEASURES = KINEMATIC + INERTIAL + tuple(f"{name}_fused" for name in INERTIAL)
"""Every measure, in the order of the last axis of :attr:`mag.scoring.series.PairSeries.measures`."""
MEASURE_COLUMNS = tuple(f"{name}_{stat}" for name in MEASURES for stat in ("mean", "min"))
"""Per-pair columns: the time average (trapezoid over the samples) and the minimum of each measure."""


def ball_volume(m: int) -> float:
    """Volume of the unit ball of dimension ``m``: ``pi^(m/2) / Gamma(m/2 + 1)``."""
    return math.pi ** (m / 2) / math.gamma(m / 2 + 1)


BLOCK = 256
"""States the kernel takes at once (:func:`mag.scoring.measure_kernels.measure_block`): a block's matrices
stay in the processor's cache."""


def _batch(*arrays: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """C-contiguous float copies (views where already so) of the kernel's inputs."""
    return [np.ascontiguousarray(a, dtype=float) for a in arrays]


def measures(J: NDArray[np.float64], M: NDArray[np.float64], g: NDArray[np.float64], M_fused: NDArray[np.float64],
             g_fused: NDArray[np.float64], tau_max: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., len(MEASURES)) every measure, in :data:`MEASURES` order, at each state.

    Args:
        J: (..., m, nv) task Jacobians at the tool frame, world-aligned rows of the task space (m <= nv).
        M, M_fused: (..., nv, nv) joint-space inertia of the arm alone and with the object fused (armature in).
        g, g_fused: (..., nv) gravity torques [N m] of the arm alone and with the object, the task's gravity.
        tau_max: (nv,) effort limits [N m].

    Units: ``force_volume`` in N^a (N m)^b for a force and b moment rows; ``dynamic`` in the acceleration
    units of J's rows (m/s^2, rad/s^2) to the power m, ``dynamic_gravity`` in those units; the others
    unitless or J's. The ones using the limits are NaN when a joint has no finite positive effort limit.
    """
    from mag.scoring.measure_kernels import measure_block

    J = np.asarray(J, dtype=float)
    lead, (m, nv) = J.shape[:-2], J.shape[-2:]
    flat = (np.broadcast_to(x, lead + np.shape(x)[-k:]).reshape((-1,) + np.shape(x)[-k:])
            for x, k in ((J, 2), (M, 2), (g, 1), (M_fused, 2), (g_fused, 1)))
    arrays = [np.asarray(x, dtype=float) for x in flat]
    limits = np.array(np.broadcast_to(np.asarray(tau_max, dtype=float), (nv,)))  # writable: one compiled signature
    out = np.empty((arrays[0].shape[0], len(MEASURES)))
    for start in range(0, len(out), BLOCK):
        block = [np.ascontiguousarray(np.moveaxis(x[start:start + BLOCK], 0, -1)) for x in arrays]
        values = np.empty((len(MEASURES), block[0].shape[-1]))
        measure_block(*block, limits, ball_volume(m), values)
        out[start:start + BLOCK] = values.T
    return out.reshape(lead + (len(MEASURES),))


def kinematic_measures(J: NDArray[np.float64], tau_max: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 4) ``yoshikawa, inv_condition, min_singular, force_volume`` of task Jacobians J (..., m, nv)."""
    J = np.asarray(J, dtype=float)
    eye = np.eye(J.shape[-1])
    return measures(J, eye, np.zeros(J.shape[-1]), eye, np.zeros(J.shape[-1]), tau_max)[..., :4]


def inertial_measures(J: NDArray[np.float64], M: NDArray[np.float64], g: NDArray[np.float64],
                      tau_max: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 3) ``asada, dynamic, dynamic_gravity`` of J (..., m, nv), M (..., nv, nv), g (..., nv)."""
    return measures(J, M, g, M, g, tau_max)[..., 4:7]


def asada(J: NDArray[np.float64], M: NDArray[np.float64]) -> NDArray[np.float64]:
    """``lambda_min / lambda_max`` of ``Mx = J^+T M J^+`` (J^+ = J^T (J J^T)^-1, robotics-toolbox's
    ``cinertia``), batched; unitless, 1 when the end effector's inertia is the same in every direction."""
    J = np.asarray(J, dtype=float)
    return inertial_measures(J, M, np.zeros(J.shape[-1]), np.ones(J.shape[-1]))[..., 0]


def inscribed_radius(s: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Radius of the largest ball about the point ``z`` inside the ellipsoid ``sum x_i^2 / s_i^2 <= 1``,
    0 when ``z`` lies outside (:func:`mag.scoring.measure_kernels.inscribed_radius`).

    Args:
        s: (..., m) semi-axes, ascending. z: (..., m) the point, in the ellipsoid's axes.
    """
    from mag.scoring.measure_kernels import inscribed_radii

    s, z = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(z, dtype=float))
    out = np.empty(s.shape[:-1])
    inscribed_radii(*_batch(s.reshape(-1, s.shape[-1]), z.reshape(-1, z.shape[-1])), out.reshape(-1))
    return out


def compile_kernels() -> None:
    """Compile the measure kernels now (numba; about 25 s the first time after installation, then loaded
    from the cache beside :mod:`mag.scoring.measure_kernels` in about a second)."""
    J = np.eye(3, 4)[None]
    measures(J, np.eye(4)[None], np.zeros((1, 4)), np.eye(4)[None], np.zeros((1, 4)), np.ones(4))
    inscribed_radius(np.ones((1, 3)), np.zeros((1, 3)))
    from mag.physics.chain_inertia import ChainModel, chain_dynamics

    model = pin.Model()
    model.appendBodyToJoint(model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j"), pin.Inertia.Random(),
                            pin.SE3.Identity())
    chain = ChainModel.of(model)
    if chain is not None:
        chain_dynamics(chain, np.zeros((1, 1)), 1, np.ones(1), np.zeros((1, 3)), np.eye(3)[None])


@dataclass(frozen=True)
class StateDynamics:
    """M (S, nv, nv) and gravity torques g (S, nv) [N m] at S states, for the arm alone and with the object."""

    M: NDArray[np.float64]
    g: NDArray[np.float64]
    M_fused: NDArray[np.float64]
    g_fused: NDArray[np.float64]


def _crba(carrier: Robot, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(S, nv, nv) symmetric joint-space inertia (armature included) at (S, nq) q, and (S, 6, nv) the Jacobian
    of the payload joint in its own frame (``crba`` in the WORLD convention leaves it in ``data.J``)."""
    model, data, joint = carrier.model, carrier.data, carrier.payload_joint
    M, Jp = np.empty((len(q), model.nv, model.nv)), np.empty((len(q), 6, model.nv))
    for k in range(len(q)):
        M[k] = pin.crba(model, data, q[k], pin.Convention.WORLD)
        Jp[k] = pin.getJointJacobian(model, data, joint, pin.LOCAL)
    upper = np.triu(M)
    return upper + np.swapaxes(np.triu(M, 1), -1, -2), Jp


def dynamics_chain(carrier: Robot, rnea: BatchedRNEA) -> ChainModel | None:
    """The arrays of the compiled M and g pass (:mod:`mag.physics.chain_inertia`) of ``carrier``'s model under
    the gravity of ``rnea``'s, made once per work unit; None where a joint is not a 1-DoF one (the looped
    route of :func:`state_dynamics`)."""
    from mag.physics.chain_inertia import ChainModel  # numba: only when measures are asked for

    chain = ChainModel.of(carrier.model)
    return None if chain is None else dataclasses.replace(chain, a0=-np.asarray(rnea.carrier.model.gravity.linear,
                                                                                float))


def state_dynamics(carrier: Robot, rnea: BatchedRNEA, share_mass: float, share_inertia: NDArray[np.float64],
                   grasps: Sequence[Candidate], owner: NDArray[np.int64], q: NDArray[np.float64],
                   chain: ChainModel | None | Literal["build"] = "build") -> StateDynamics:
    """M and g at (S, nq) states ``q``, state k held by ``grasps[owner[k]]``: the arm alone, then with its
    share of the object (``share_mass`` [kg], ``share_inertia`` about the COM [kg m^2]) fused as
    :func:`mag.physics.dynamics.payload_torques` fuses it, under the gravity of ``rnea``'s model.

    For a chain of 1-DoF joints (every fixed-base URDF arm), all four come from one compiled pass over the
    states (:mod:`mag.physics.chain_inertia`: CRBA and gravity in the world frame, the object's share one more
    body on the payload joint); other models take one ``crba`` per state (:func:`_looped_dynamics`).
    ``chain``: :func:`dynamics_chain` of ``carrier`` and ``rnea`` when the caller made it (``"build"``: made here).
    """
    from mag.physics.chain_inertia import chain_dynamics  # numba: only when measures are asked for

    if chain == "build":
        chain = dynamics_chain(carrier, rnea)
    if chain is None:
        return _looped_dynamics(carrier, rnea, share_mass, share_inertia, grasps, owner, q)
    com, inertia = np.empty((len(grasps), 3)), np.empty((len(grasps), 3, 3))
    for c in np.unique(owner).tolist():  # the object's share in the payload joint's frame, per candidate
        in_joint = payload_inertia(carrier, share_mass, *held_in_tool(grasps[c], share_inertia))
        com[c], inertia[c] = in_joint.lever, in_joint.inertia
    M, g, M_f, g_f = chain_dynamics(chain, q, carrier.payload_joint, np.full(len(q), float(share_mass)),
                                    com[owner], inertia[owner])
    return StateDynamics(M, g, M_f, g_f)


def _looped_dynamics(carrier: Robot, rnea: BatchedRNEA, share_mass: float, share_inertia: NDArray[np.float64],
                     grasps: Sequence[Candidate], owner: NDArray[np.int64], q: NDArray[np.float64]
                     ) -> StateDynamics:
    """:func:`state_dynamics` for a model with other joints than 1-DoF ones: one ``crba`` per state, the
    object added as ``J_p^T Phi J_p``, g and the fused g from ``rnea`` at rest."""
    M, Jp = _crba(carrier, q)
    rest = np.zeros((len(q), carrier.nv))
    clear_payload(rnea.carrier)
    g = rnea(q, rest, rest).T
    g_f = payload_torques(rnea, share_mass, share_inertia, grasps, owner, q, rest, rest)
    clear_payload(rnea.carrier)
    M_f = M.copy()
    for c in np.unique(owner).tolist():
        rows = np.flatnonzero(owner == c)
        Phi = payload_inertia(carrier, share_mass, *held_in_tool(grasps[c], share_inertia)).matrix()
        M_f[rows] += np.swapaxes(Jp[rows], 1, 2) @ Phi @ Jp[rows]
    return StateDynamics(M, g, M_f, g_f)


def pair_statistics(values: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 2 * n) per pair the time average (trapezoid over ``t`` [s]) and the minimum over the samples of
    each measure of ``values`` (N, K, n), in :data:`MEASURE_COLUMNS` order; NaN rows stay NaN."""
    N, K, n = values.shape
    out = np.full((N, 2 * n), np.nan)
    if K == 0 or N == 0:
        return out
    series = np.moveaxis(values, -1, 1)  # (N, n, K)
    out[:, 0::2] = time_average(series, t) if K > 1 else series[..., 0]
    out[:, 1::2] = np.min(series, axis=-1)
    return out


__all__ = ["INERTIAL", "KINEMATIC", "MEASURES", "MEASURE_COLUMNS", "StateDynamics", "asada", "ball_volume",
           "compile_kernels", "dynamics_chain",
           "inertial_measures", "inscribed_radius", "kinematic_measures", "measures", "pair_statistics",
           "state_dynamics"]
