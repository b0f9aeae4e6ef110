"""Which IK solver applies to an arm: analytic 3R, then EAIK, then numerical (``ik: auto``)."""

from __future__ import annotations

from dataclasses import dataclass

from mag.exceptions import ModelError
from mag.inputs.robot import IKKind, Robot
from mag.physics.ik.analytic_3r import Analytic3R, planar_3r_geometry
from mag.physics.ik.base import IKSolver
from mag.physics.ik.eaik_ik import EAIKChain, EAIKSolver, chain_of
from mag.physics.ik.numerical import NumericalIK


@dataclass(frozen=True)
class IKChoice:
    """The solver an arm gets and why.

    Attributes:
        kind: The solver kind picked (never ``auto``).
        why: One line: why this solver applies (and why the earlier ones do not).
        chain: The arm's EAIK chain when ``kind`` is ``eaik`` (built once, used by the solver).
    """

    kind: IKKind
    why: str
    chain: EAIKChain | None = None


def choose_ik(robot: Robot) -> IKChoice:
    """The solver ``robot``'s ``ik`` setting resolves to, with the reason (for ``mag inspect``)."""
    where, field = robot.ik_field  # the sidecar's ik:, or the caller's option
    if robot.ik is IKKind.ANALYTIC_3R:
        try:
            planar_3r_geometry(robot)
        except ModelError as exc:  # what does not fit, named where the solver was asked for
            raise ModelError(exc.detail, source=where, field=field) from None
        return IKChoice(IKKind.ANALYTIC_3R, "the sidecar asks for analytic_3r")
    if robot.ik is IKKind.NUMERICAL:
        return IKChoice(IKKind.NUMERICAL, "the sidecar asks for numerical IK")
    chain, why_not = chain_of(robot)
    if robot.ik is IKKind.EAIK:
        if chain is None:
            raise ModelError(f"EAIK does not apply: {why_not}; expected ik: auto or numerical", source=where,
                             field=field)
        return IKChoice(IKKind.EAIK, _eaik_why(robot, chain), chain)
    if robot.model.njoints == 4:
        try:
            planar_3r_geometry(robot)
            return IKChoice(IKKind.ANALYTIC_3R, "a planar 3R chain (three revolute-z joints along +x): closed form")
        except ModelError as exc:
            not_3r = exc.detail
    else:
        not_3r = f"{robot.model.njoints - 1} joints, not 3"
    if chain is not None:
        return IKChoice(IKKind.EAIK, _eaik_why(robot, chain), chain)
    return IKChoice(IKKind.NUMERICAL, f"no analytic solver applies (analytic_3r: {not_3r}; EAIK: {why_not})")


def _eaik_why(robot: Robot, chain: EAIKChain) -> str:
    if chain.locked is None:
        return f"EAIK: 6R chain of family {chain.family}, all solutions exact"
    name = robot.joint_names[chain.locked]
    return (f"EAIK: 7R arm with joint {name} as redundancy parameter (the other six form the exact family "
            f"{chain.family})")


def solver_for(robot: Robot) -> IKSolver:
    """The IK solver for ``robot`` (see :func:`choose_ik`)."""
    choice = choose_ik(robot)
    if choice.kind is IKKind.ANALYTIC_3R:
        return Analytic3R()
    if choice.kind is IKKind.EAIK and choice.chain is not None:
        return EAIKSolver(choice.chain)
    return NumericalIK()
