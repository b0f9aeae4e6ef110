"""Valid-input fuzzing (issue 22, "a test class that was missing"): random but valid inputs must give exit 0
or a domain reason, never an internal error.

tests/test_fuzz.py corrupts files and checks the exit codes; this file generates *valid* inputs (smooth
object trajectories of random length, duration and shape, written as CSV, NPZ or a task YAML around
them; random bases; random candidates taken from the object's own grasps) on the planar 3R, the UR5 and
the Panda, runs the real CLI in-process, and requires exit 0 with a result file, or exit 1 whose one line is
a domain reason (no feasible pair, out of reach). An internal error also exits 1: the message is checked,
not only the code.

Examples: :data:`DEFAULT_EXAMPLES` per arm (derandomized: the same inputs on every run, about 30 s in
all); ``MAG_FUZZ_EXAMPLES=500`` for the nightly profile (random, new inputs each night).
"""

from __future__ import annotations

import csv
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strict_helpers import Run, run_main

import mag
from mag.inputs.candidates import default_candidates, grid_candidates

DEFAULT_EXAMPLES = 6
EXAMPLES = int(os.environ.get("MAG_FUZZ_EXAMPLES", DEFAULT_EXAMPLES))
NIGHTLY = EXAMPLES != DEFAULT_EXAMPLES
VALID = settings(max_examples=EXAMPLES, deadline=None, derandomize=not NIGHTLY, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

DOMAIN_REASONS = ("no (candidate, branch) pair is feasible along the task", "no candidate is reachable from its base")
"""What a valid input may be refused for: the task is out of the arm's reach (exit 1)."""


@dataclass(frozen=True)
class Arm:
    """One fuzzed arm: its name, its object, the centre of its task [m] and the task's plane."""

    robot: str
    object: str
    centre: tuple[float, float, float]
    planar: bool
    gravity: tuple[float, float, float]


ARMS = {
    "planar_3r": Arm("planar_3r", "rectangle", (0.75, 1.0, 0.0), True, (0.0, -9.81, 0.0)),
    "ur5": Arm("ur5", "box", (0.5, 0.0, 0.4), False, (0.0, 0.0, -9.81)),
    "panda": Arm("panda", "box", (0.5, 0.0, 0.45), False, (0.0, 0.0, -9.81)),
}

PARAMS = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1),
    "samples": st.integers(8, 60),
    "duration": st.floats(0.5, 6.0),
    "reach": st.floats(0.0, 1.0),       # fraction of the largest displacement along the path
    "turn": st.floats(0.0, 1.0),        # fraction of the largest rotation along the path
    "wiggle": st.floats(0.0, 1.0),      # amplitude of a sinusoid on top of the main motion
    "base": st.floats(0.0, 1.0),        # how far the base is moved and turned
    "candidates": st.integers(1, 8),
    "form": st.sampled_from(["csv", "npz", "yaml", "waypoints"]),
})


def smooth_path(arm: Arm, p: dict, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (K,), positions (K, 3) [m] and unit quaternions (K, 4) ``x, y, z, w`` of a smooth random path: a
    rest-to-rest move with a sinusoid on top, and a rotation about a random axis (+z for a planar arm)."""
    K, T = p["samples"], p["duration"]
    t = np.linspace(0.0, T, K)
    u = t / T
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    direction = rng.normal(size=3)
    axis = rng.normal(size=3)
    if arm.planar:
        direction[2], axis = 0.0, np.array([0.0, 0.0, 1.0])
    direction /= np.linalg.norm(direction)
    axis /= np.linalg.norm(axis)
    span = (0.6 if arm.planar else 0.25) * p["reach"]
    start = np.asarray(arm.centre) - 0.5 * span * direction
    wiggle = 0.05 * p["wiggle"] * np.sin(2 * np.pi * rng.integers(1, 4) * u)[:, None] * np.cross(direction, axis
                                                                                                  if not arm.planar
                                                                                                  else [0, 0, 1])
    pos = start + span * s[:, None] * direction + wiggle
    angle = np.deg2rad(40.0) * p["turn"] * s
    R0 = pin.rpy.rpyToMatrix(0.0, 0.0, np.deg2rad(10.0)) if arm.planar else np.eye(3)
    quat = np.array([pin.Quaternion(R0 @ pin.exp3(a * axis)).coeffs() for a in angle])
    return t, pos, quat


def write_task(arm: Arm, p: dict, rng: np.random.Generator, d: Path) -> Path:
    """The path as a trajectory CSV or NPZ, a task YAML around one (``trajectory:``), or waypoints."""
    t, pos, quat = smooth_path(arm, p, rng)
    rows = np.hstack([t[:, None], pos, quat])
    space = "planar" if arm.planar else "spatial"
    if p["form"] == "waypoints":
        points = [{"t": float(tk), "position": [float(v) for v in pk], "quaternion": [float(v) for v in qk]}
                  for tk, pk, qk in zip(t[::4], pos[::4], quat[::4], strict=True)]
        if len(points) < 4:
            points = [{"t": float(tk), "position": [float(v) for v in pk], "quaternion": [float(v) for v in qk]}
                      for tk, pk, qk in zip(t, pos, quat, strict=True)]
        f = d / "task.yaml"
        f.write_text(yaml.safe_dump({"name": "fuzz", "space": space, "gravity": list(arm.gravity),
                                     "waypoints": points, "samples": p["samples"]}))
        return f
    if p["form"] == "npz" or (arm.planar and p["form"] == "csv"):  # a bare CSV is spatial
        f = d / "path.npz"
        np.savez(f, t=t, poses=rows[:, 1:], gravity=np.asarray(arm.gravity), space=np.array(space))
    else:
        f = d / "path.csv"
        with f.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "x", "y", "z", "qx", "qy", "qz", "qw"])
            w.writerows(rows.tolist())
    if p["form"] != "yaml":
        return f
    y = d / "task.yaml"
    y.write_text(f"name: fuzz\nspace: {space}\ngravity: {list(arm.gravity)}\ntrajectory: {f.name}\n")
    return y


def write_candidates(arm: Arm, p: dict, rng: np.random.Generator, d: Path) -> Path:
    """A random subset of the object's own grasps (grid points of the outline, or surface grasps of a
    solid with their orientation) as a candidates CSV."""
    obj = mag.load_object(arm.object)
    pool = grid_candidates(obj, 0.1) if arm.planar else default_candidates(obj, True, depth=0.02, rolls=4)
    chosen = rng.choice(len(pool), size=min(p["candidates"], len(pool)), replace=False)
    f = d / "candidates.csv"
    with f.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["rx", "ry", "rz", "qx", "qy", "qz", "qw"])
        for i in chosen.tolist():
            c = pool[i]
            w.writerow([*c.r_p.tolist(), *pin.Quaternion(np.asarray(c.R_g)).coeffs().tolist()])
    return f


def base_option(arm: Arm, p: dict, rng: np.random.Generator) -> str:
    """A random base: moved up to 0.15 m in the plane and turned about z (a spatial arm also tilted a little)."""
    x, y = 0.15 * p["base"] * rng.uniform(-1.0, 1.0, size=2)
    yaw = 0.5 * p["base"] * rng.uniform(-1.0, 1.0)
    roll, pitch = (0.0, 0.0) if arm.planar else 0.1 * p["base"] * rng.uniform(-1.0, 1.0, size=2)
    return ",".join(f"{v:.6f}" for v in (x, y, 0.0, roll, pitch, yaw))


def check_run(arm: Arm, p: dict) -> None:
    """One valid input through `mag evaluate`: exit 0 with a result, or exit 1 with a domain reason."""
    rng = np.random.default_rng(p["seed"])
    with tempfile.TemporaryDirectory(prefix="mag-valid-") as tmp:
        d = Path(tmp)
        task = write_task(arm, p, rng, d)
        cands = write_candidates(arm, p, rng, d)
        out = d / "out.csv"
        r = run_main("evaluate", "--robot", arm.robot, "--object", arm.object, "--task", str(task), "--candidates",
                     str(cands), "--base", base_option(arm, p, rng), "--out", str(out), "--top", "1")
        verdict(r, out, f"{arm.robot} {p}")


def verdict(r: Run, out: Path, where: str) -> None:
    """Exit 0 with the result file, or exit 1 with one line naming a domain reason (never an internal error)."""
    if r.code == 0:
        assert out.is_file() and out.read_text().startswith("id,"), where
        return
    line = r.error_line()
    assert "internal error" not in line, f"{where}: {line}"
    assert r.code == 1 and any(reason in line for reason in DOMAIN_REASONS), f"{where}: exit {r.code}: {line}"


@pytest.mark.parametrize("name", sorted(ARMS))
def test_valid_inputs_give_a_result_or_a_domain_reason(name):
    """Random valid trajectories, bases and candidates on the arm: exit 0, or 1 naming the reach, never an
    internal error (nor a usage or data error: the inputs are valid)."""

    @VALID
    @given(PARAMS)
    def run(p: dict) -> None:
        check_run(ARMS[name], p)

    run()


def test_the_verdict_refuses_an_internal_error_and_a_usage_error(tmp_path):
    """The check itself: an exit 1 that is an internal error, or an exit 2, fails it; a domain reason passes."""
    missing = tmp_path / "none.csv"
    with pytest.raises(AssertionError, match="internal error"):
        verdict(Run(1, "", "error: internal error (TypeError: x); please report it\n"), missing, "case")
    with pytest.raises(AssertionError, match="exit 2"):
        verdict(Run(2, "", "error: --base: got 'x'\n"), missing, "case")
    verdict(Run(1, "", f"error: t.yaml: {DOMAIN_REASONS[0]} (3 pairs; reasons: unreachable 3)\n"), missing,
            "case")
