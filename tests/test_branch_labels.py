"""Branch labels from the posture: shoulder, elbow, wrist (docs/method.md#branch-labels)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.physics.ik.labels import branch_index, branch_labels, labels_apply, posture_signs


@pytest.fixture(scope="module")
def ur5_eval() -> mag.Evaluation:
    return mag.evaluate("ur5", "box", "spatial_line")


def test_the_ur5s_eight_branches_get_eight_labels_on_every_candidate(ur5_eval):
    for cid in np.unique(ur5_eval.ids):
        names = ur5_eval.branches[ur5_eval.ids == cid]
        assert len(names) == 8 and len(set(names)) == 8
        assert sorted(branch_index(str(n)) for n in names) == list(range(1, 9))


def test_labels_follow_the_joint_signs_the_same_way_on_every_candidate(ur5_eval):
    """A UR's eight solutions differ in the shoulder (two joint-1 angles), the elbow (sign of joint 3)
    and the wrist (sign of sin q5): the wrist letter is a function of sign(sin q5), and the elbow letter
    of sign(sin q3) and the shoulder letter, one function over every pair of every candidate."""
    robot = mag.load_robot("ur5")
    wrist: dict[bool, set[str]] = {}
    elbow: dict[tuple[bool, str], set[str]] = {}
    for i in np.flatnonzero(ur5_eval.feasible):
        q0, name = ur5_eval.q[i, 0], str(ur5_eval.branches[i])
        wrist.setdefault(bool(np.sin(q0[4]) > 0), set()).add(name[2])
        elbow.setdefault((bool(np.sin(q0[2]) > 0), name[0]), set()).add(name[1])
    assert len(wrist) == 2 and all(len(v) == 1 for v in wrist.values())
    assert wrist[True] != wrist[False]
    assert all(len(v) == 1 for v in elbow.values()) and len(elbow) == 4
    assert robot.nv == 6


def test_signs_by_hand_on_a_built_arm():
    """A 6R arm built here (z up; joint 1 about z, joints 2 and 3 about y, a spherical wrist): the signs
    computed by hand for two postures."""
    model = pin.Model()
    parent = 0
    spec = [(pin.JointModelRZ(), [0, 0, 0.3]), (pin.JointModelRY(), [0, 0, 0]), (pin.JointModelRY(), [0.4, 0, 0]),
            (pin.JointModelRX(), [0.4, 0, 0]), (pin.JointModelRY(), [0, 0, 0]), (pin.JointModelRX(), [0, 0, 0])]
    for k, (joint, offset) in enumerate(spec):
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), np.array(offset, dtype=float)), f"j{k + 1}")
        model.appendBodyToJoint(parent, pin.Inertia.FromSphere(1.0, 0.05), pin.SE3.Identity())
    assert labels_apply(model)
    data = model.createData()
    # Joint 2 at -0.5 rad about +y raises the upper arm (x-pointing link) by 0.5 rad, joint 3 at +1.0 brings
    # the forearm down by 0.5 rad, so the wrist o4 = o2 + 0.8 cos(0.5) x is level with the shoulder o2.
    q = np.array([0.0, -0.5, 1.0, 0.0, 0.7, 0.0])
    shoulder, elbow, wrist = posture_signs(model, data, q)
    # (w - o1) . (z2 x z1) = (0.8 cos 0.5 x + 0.3 z) . (y x z = x)
    assert shoulder == pytest.approx(0.8 * np.cos(0.5), abs=1e-12)
    # the elbow o3 = o2 + 0.4 (cos 0.5, 0, sin 0.5) sits 0.4 sin 0.5 above the level line o2 -> w
    assert elbow == pytest.approx(0.4 * np.sin(0.5), abs=1e-12)
    # z4 = Ry(0.5) x, z5 = y, z6 = Ry(1.2) x: (z4 x z6) . z5 = sin(1.2 - 0.5)
    assert wrist == pytest.approx(np.sin(0.7), abs=1e-12)
    assert branch_labels(model, q[None]) == ["RUN"]
    flipped = q.copy()
    flipped[3], flipped[4], flipped[5] = np.pi, -0.7, np.pi  # the other wrist solution of the same pose
    assert branch_labels(model, flipped[None]) == ["RUF"]
    mirrored = np.array([np.pi, -np.pi + 0.5, -1.0, 0.0, -0.7, 0.0])  # the same elbow height, reached backwards
    assert branch_labels(model, mirrored[None])[0][0] == "L"


def test_a_7r_label_carries_the_held_joint_value():
    ev = mag.evaluate("panda", "box", "spatial_line")
    for i in np.flatnonzero(ev.feasible):
        name = str(ev.branches[i])
        head, value = name.split("#")[0].split("@")
        assert len(head) == 3 and abs(float(value) - ev.q[i, 0, 6]) <= 0.005 + 1e-12


def test_branch_index_is_stable():
    assert branch_index("RUN") == 1 and branch_index("LDF") == 8 and branch_index("RDN@+0.52#2") == 3
    assert branch_index("b4") == 4 and branch_index("negative") == 2 and branch_index("other") == 0


@pytest.mark.parametrize("name,expected", [("ur5", "shoulder R/L, elbow U/D, wrist N/F (e.g. RUN); spatial"),
                                           ("panda", "held joint's value"), ("planar_3r", "positive, negative")])
def test_inspect_says_which_names_an_arm_gets(name, expected):
    from mag.cli.inspect import inspect_robot

    line = next(ln for ln in inspect_robot(name).splitlines() if ln.startswith("branch names: "))
    assert expected in line


def test_a_held_value_that_rounds_to_zero_reads_plus_zero():
    """A held joint at -0.001 rad is '@+0.00' (not '@-0.00', seen in the README's example); -0.006 is '@-0.01'."""
    panda = mag.load_robot("panda")
    q = pin.neutral(panda.model)
    held = [panda.nv - 1]
    for value, suffix in ((-0.001, "@+0.00"), (0.001, "@+0.00"), (-0.006, "@-0.01"), (0.52, "@+0.52")):
        q[-1] = value
        assert branch_labels(panda.model, q[None], held)[0].endswith(suffix)
