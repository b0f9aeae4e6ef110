"""Benchmark: all manipulability measures per configuration (mag.scoring.measures, batched) against the reference
libraries' per-configuration calls, on 1000 random Panda configurations (docs/method.md#manipulability-measures).

mag: every measure of :data:`mag.scoring.measures.MEASURES` (arm alone and object fused) from J, M and g.
pycapacity: the calls giving the same ellipsoids (velocity, force, and acceleration twice: arm and fused).
robotics-toolbox: ``manipulability(J=..., q=...)`` for yoshikawa, invcondition and minsingular, plus asada on
10 configurations (its inertia runs in Python). Prints ``measures per configuration: X us (pycapacity Y us,
robotics-toolbox Z us)``.

Run: python benchmarks/bench_measures.py [--configurations 1000]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import time

import numpy as np
import pinocchio as pin
import pycapacity.robot as pycapacity
import roboticstoolbox as rtb

from mag.inputs.robot import load_robot_by_name_or_path
from mag.scoring.measures import measures


def main() -> None:
    """Time and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configurations", type=int, default=1000)
    n = parser.parse_args().configurations
    robot = load_robot_by_name_or_path("panda")
    model, data = robot.model, robot.data
    np.random.seed(0)
    q = np.array([pin.randomConfiguration(model) for _ in range(n)])
    J, M, g = np.empty((n, 6, 7)), np.empty((n, 7, 7)), np.empty((n, 7))
    for k in range(n):
        pin.computeJointJacobians(model, data, q[k])
        pin.framesForwardKinematics(model, data, q[k])
        J[k] = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        Mk = pin.crba(model, data, q[k])
        M[k] = np.triu(Mk) + np.triu(Mk, 1).T
        g[k] = pin.computeGeneralizedGravity(model, data, q[k])
    tau = model.effortLimit
    ours = min(_timed(lambda: measures(J, M, g, M, g, tau)) for _ in range(5)) / n

    def capacity() -> None:
        for k in range(n):
            pycapacity.velocity_ellipsoid(J[k], np.ones(7))
            pycapacity.force_ellipsoid(J[k], tau)
            pycapacity.acceleration_ellipsoid(J[k], M[k], tau)
            pycapacity.acceleration_ellipsoid(J[k], M[k], tau)

    ref_pc = _timed(capacity) / n
    panda = rtb_panda(robot)
    with contextlib.redirect_stdout(io.StringIO()):
        kin = _timed(lambda: [panda.manipulability(J=J[k], q=q[k], method=m) for k in range(n)
                              for m in ("yoshikawa", "invcondition", "minsingular")]) / n
        asada = _timed(lambda: [panda.manipulability(J=J[k], q=q[k], method="asada") for k in range(10)]) / 10
    print(f"  {n} configurations; pycapacity: velocity, force, 2 x acceleration ellipsoids; robotics-toolbox: "
          f"3 kinematic methods {1e6 * kin:.0f} us + asada {1e6 * asada:.0f} us")
    print(f"measures per configuration: {1e6 * ours:.1f} us (pycapacity {1e6 * ref_pc:.1f} us, "
          f"robotics-toolbox {1e6 * (kin + asada):.0f} us)")


def rtb_panda(robot: object) -> object:
    """robotics-toolbox's model of the same URDF, the finger links and joints removed (as mag locks them)."""
    import re
    import tempfile
    from pathlib import Path

    import xacrodoc.packages
    from roboticstoolbox.models.URDF.URDFRobot import URDF_file

    source = Path(robot.source)  # type: ignore[attr-defined]
    xacrodoc.packages.update_package_cache({"example-robot-data": str(source).split("/robots/")[0]})
    text = re.sub(r'<link name="panda_(left|right)finger">.*?</link>', "", source.read_text(), flags=re.S)
    text = re.sub(r'<joint name="panda_finger_joint\d".*?</joint>', "", text, flags=re.S)
    path = Path(tempfile.mkdtemp()) / "panda.urdf"
    path.write_text(text)
    links, name, *_ = URDF_file(str(path))
    return rtb.Robot(links, name=name)


def _timed(f: object) -> float:
    """Seconds of one call of ``f``."""
    t0 = time.perf_counter()
    f()  # type: ignore[operator]
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
