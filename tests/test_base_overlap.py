"""Obstacles overlapping the arm's base link (docs/method.md#collisions): the base is fixed, so an obstacle inside it
collides at every configuration; a table the base stands on does not count. Whether an obstacle is inside the base
comes from coal on the URDF's own base collision mesh, placed by Pinocchio on the full model (not mag's collision
model)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import error_line, run_cli
from scene_geometry import link_geometry, placed_urdf_geometry

import mag
from mag.feasibility.base_overlap import lowest
from mag.feasibility.path_check import path_collisions
from mag.inputs.environment import Obstacle
from mag.reasons import ReasonKind


def _base_mesh(robot: str, link: str) -> tuple[coal.CollisionGeometry, coal.Transform3s]:
    """The collision mesh of ``link`` in the named robot's URDF and its world placement at the neutral pose."""
    full, geom, gdata = placed_urdf_geometry(robot)
    g = link_geometry(full, geom, link)
    return geom.geometryObjects[g].geometry, coal.Transform3s(gdata.oMg[g].rotation, gdata.oMg[g].translation)


def _box(name: str, size: tuple[float, float, float], centre: list[float]) -> Obstacle:
    return Obstacle(name=name, shape="box", size=size, pose=pin.SE3(np.eye(3), np.array(centre)))


def _collide(mesh: coal.CollisionGeometry, at: coal.Transform3s, ob: Obstacle) -> bool:
    box = coal.Box(*ob.size)
    return bool(coal.collide(mesh, at, box, coal.Transform3s(ob.pose.rotation, ob.pose.translation),
                             coal.CollisionRequest(), coal.CollisionResult()))


def test_an_obstacle_inside_the_base_link_makes_every_pair_collide_at_the_start(tmp_path):
    """A 10 cm crate 3-13 cm above the Panda's mount plane, inside panda_link0 (coal on the URDF's mesh): every path
    collides at its first sample, panda_link0 and the crate named, a note says so, and the CLI's one-line error
    ends with it. The same crate 0.6 m to the side, clear of the base (coal), changes nothing."""
    panda, box, task = mag.load_robot("panda"), mag.load_object("box"), mag.load_task("spatial_line")
    mesh, at = _base_mesh("panda", "panda_link0")
    crate = _box("crate", (0.1, 0.1, 0.1), [0.0, 0.0, 0.08])
    aside = _box("crate", (0.1, 0.1, 0.1), [0.0, -0.6, 0.08])
    assert _collide(mesh, at, crate) and not _collide(mesh, at, aside)
    path = task.sample()
    q = np.tile(pin.neutral(panda.model), (len(path.t), 1))
    model = path_collisions(panda, box, [crate])
    reason = model.base_overlap
    assert reason is not None and reason.kind is ReasonKind.COLLISION
    assert reason.bodies == (("panda_link0", "obstacle crate"),) and reason.depth > 0
    assert any("obstacle crate overlaps the arm's base link panda_link0" in n for n in model.notes)
    for got in (model.first_collision(q, path.p, path.R, path.t),
                model.start_collisions(q[:2], path.t, path.p, path.R, [None, None])[1],
                model.check_path(q, np.zeros_like(q), path.t, path.p, path.R).reason):
        assert got is not None and got.bodies == reason.bodies and got.t == path.t[0]
    assert path_collisions(panda, box, [aside]).base_overlap is None
    env = tmp_path / "crate.yaml"
    env.write_text("environment:\n  - {name: crate, shape: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0, 0, 0.08]}}\n")
    result = run_cli("evaluate", "--robot", "panda", "--object", "box", "--task", "spatial_line", "--environment",
                     str(env), "--out", str(tmp_path / "out.csv"))
    assert result.exit_code != 0
    line = error_line(result)
    assert "reasons: collision" in line and line.endswith(
        f"obstacle crate ({env}: environment[0]) overlaps the arm's base link panda_link0 (depth "
        f"{reason.depth * 1000:.3g} mm): every configuration collides with it; move the obstacle or the base "
        "(docs/method.md#collisions)")
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize(("robot", "link", "top"), [("ur5", "base_link", 0.0), ("ur5", "base_link", 0.01),
                                                   ("panda", "panda_link0", 0.0), ("xarm7", "link_base", 0.0)])
def test_a_table_the_base_stands_on_is_not_an_overlap_unless_the_base_sinks_into_it(robot, link, top):
    """The UR5's base mesh reaches 3 mm below its mount plane, so coal finds it in a table whose top is that plane:
    that table is what the base stands on, not an overlap, and the arm still has feasible grasps. A table 1 cm
    higher, with the base sunk into it, is an overlap naming base_link and the table. The Panda's and the xArm7's
    base meshes end on the plane (to 0.03 mm): touching a table there is no overlap either."""
    arm, box = mag.load_robot(robot), mag.load_object("box")
    mesh, at = _base_mesh(robot, link)
    table = _box("table", (1.0, 1.0, 0.1), [0.0, 0.0, top - 0.05])
    model = path_collisions(arm, box, [table])
    if top > 0:
        assert _collide(mesh, at, table)
        assert model.base_overlap is not None and model.base_overlap.bodies == ((link, "obstacle table"),)
        return
    assert model.base_overlap is None
    if robot == "ur5":
        assert _collide(mesh, at, table)  # the mesh is in the table by 3 mm
        assert mag.evaluate(arm, box, mag.load_task("spatial_line"), environment=[table]).feasible.any()


def _winding(mesh: coal.BVHModelBase, at: coal.Transform3s, point: np.ndarray) -> float:
    """The generalised winding number of a closed mesh about a world ``point`` (Van Oosterom and Strackee's solid
    angles over 4 pi): 1 inside, 0 outside (an independent test of containment, not ray crossings)."""
    v = np.asarray(mesh.vertices(), dtype=float) @ at.getRotation().T + at.getTranslation() - point
    tri = np.array([[mesh.tri_indices(i)[k] for k in range(3)] for i in range(mesh.num_tris)])
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la + \
        np.einsum("ij,ij->i", c, a) * lb
    return float(np.sum(2 * np.arctan2(num, den)) / (4 * np.pi))


def _gap(mesh: coal.CollisionGeometry, at: coal.Transform3s, ob: Obstacle) -> float:
    shape = coal.Sphere(ob.size[0]) if ob.shape == "sphere" else coal.Box(*ob.size)
    return float(coal.distance(mesh, at, shape, coal.Transform3s(ob.pose.rotation, ob.pose.translation),
                               coal.DistanceRequest(), coal.DistanceResult()))


def test_an_obstacle_wholly_inside_the_base_mesh_overlaps_it():
    """A 2 cm ball inside panda_link0 touches none of its surface (coal) and sits inside it (winding number 1): it
    overlaps the base, though coal sees a mesh as a surface. The same ball beside the base (winding number 0) does
    not."""
    panda, box = mag.load_robot("panda"), mag.load_object("box")
    mesh, at = _base_mesh("panda", "panda_link0")
    inside = Obstacle(name="ball", shape="sphere", size=(0.02,), pose=pin.SE3(np.eye(3), np.array([-0.04, 0, 0.07])))
    beside = Obstacle(name="ball", shape="sphere", size=(0.02,), pose=pin.SE3(np.eye(3), np.array([0, -0.2, 0.07])))
    assert _gap(mesh, at, inside) > 0 and _gap(mesh, at, beside) > 0
    assert abs(_winding(mesh, at, inside.pose.translation) - 1) < 1e-6
    assert abs(_winding(mesh, at, beside.pose.translation)) < 1e-6
    reason = path_collisions(panda, box, [inside]).base_overlap
    assert reason is not None and reason.bodies == (("panda_link0", "obstacle ball"),) and reason.depth > 0.02
    assert path_collisions(panda, box, [beside]).base_overlap is None


@pytest.mark.parametrize(("robot", "link", "obstacle"), [
    ("panda", "panda_link0", Obstacle(name="shelf", shape="box", size=(0.3, 0.3, 0.02),
                                      pose=pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1505])))),
    ("ur5", "base_link", Obstacle(name="cable tie", shape="sphere", size=(0.002,),
                                  pose=pin.SE3(np.eye(3), np.array([-0.0007, -0.11, 0.0147]))))])
def test_an_obstacle_just_above_the_base_is_no_overlap(robot, link, obstacle):
    """A shelf 0.5 mm above panda_link0 and a 2 mm ball 2 mm above the UR5's cable connector are clear of the base
    (coal on the URDF's meshes) though a base lifted by its reach below the mount plane would touch them: no
    overlap (the base is looked at as placed too)."""
    mesh, at = _base_mesh(robot, link)
    assert 0 < _gap(mesh, at, obstacle) < 0.004
    assert path_collisions(mag.load_robot(robot), mag.load_object("box"), [obstacle]).base_overlap is None


@pytest.mark.parametrize(("top", "overlap"), [(0.0, False), (0.025, True)])
def test_a_primitive_base_is_lifted_by_its_own_reach(top, overlap):
    """The Unitree Z1's base link is a cylinder standing on its mount plane: a table whose top is that plane is no
    overlap, one 2.5 cm higher is (a bounding sphere's bottom would lift the base by 28 mm and miss it)."""
    table = _box("table", (1.0, 1.0, 0.1), [0.0, 0.0, top - 0.05])
    reason = path_collisions(mag.load_robot("z1"), mag.load_object("box"), [table]).base_overlap
    assert (reason is not None) == overlap
    if overlap:
        assert reason.bodies == (("link00", "obstacle table"),) and reason.depth == pytest.approx(top, abs=1e-6)


def test_a_base_of_several_geometries_names_each_overlap_once():
    """The SO-101's base link has four collision geometries: a crate around them is one overlap, one note."""
    crate = _box("crate", (0.2, 0.2, 0.2), [0, 0, 0])
    model = path_collisions(mag.load_robot("so101"), mag.load_object("box"), [crate])
    assert model.base_overlap is not None and model.base_overlap.bodies == (("base_link", "obstacle crate"),)
    assert len(model.overlap_notes) == 1


@pytest.mark.parametrize("shape", [coal.Sphere(0.1), coal.Box(0.1, 0.2, 0.3), coal.Cylinder(0.1, 0.4),
                                   coal.Capsule(0.05, 0.3), coal.Cone(0.1, 0.3), coal.Ellipsoid(0.1, 0.2, 0.05)],
                         ids=["sphere", "box", "cylinder", "capsule", "cone", "ellipsoid"])
def test_the_lowest_point_of_a_shape_is_its_distance_to_a_plane_below(shape):
    """lowest() of a shape at random placements and heights against coal's distance to a plane far below it."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        up = rng.normal(size=3)
        up /= np.linalg.norm(up)
        floor = -10.0
        at = coal.Transform3s(placement.rotation, placement.translation)
        gap = coal.distance(shape, at, coal.Halfspace(up, floor), coal.Transform3s(), coal.DistanceRequest(),
                            coal.DistanceResult())
        assert lowest(shape, placement, up) == pytest.approx(floor + gap, abs=1e-6)


def test_a_pair_asked_for_is_shown_and_returned_when_none_is_feasible(tmp_path):
    """With the crate inside panda_link0 nothing is feasible: mag.evaluate raises by default and, with
    require_feasible=False, returns every pair with its reason; `mag view --id 5` draws candidate 5 at its start
    with the collision in its notes (a view of why nothing works), and without --id it is the one-line error."""
    env = tmp_path / "crate.yaml"
    env.write_text("environment:\n  - {name: crate, shape: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0, 0, 0.08]}}\n")
    with pytest.raises(mag.MagError, match="no \\(candidate, branch\\) pair is feasible"):
        mag.evaluate("panda", "box", "spatial_line", environment=env)
    ev = mag.evaluate("panda", "box", "spatial_line", environment=env, require_feasible=False)
    assert len(ev) > 0 and not ev.feasible.any() and np.all(np.isnan(ev.MAG))
    crate = [r for r in ev.reasons if "panda_link0 with obstacle crate" in r]
    assert crate and all(r.startswith("collision at t = 0 s") for r in crate)
    png = tmp_path / "v.png"
    result = run_cli("view", "--robot", "panda", "--object", "box", "--task", "spatial_line", "--environment",
                     str(env), "--id", "5", "--out", str(png))
    assert result.exit_code == 0, result.output
    assert "note: infeasible: collision at t = 0 s (panda_link0 with obstacle crate" in result.output
    assert "note: in red: panda_link0, obstacle crate, in contact at t = 0 s" in result.output  # both bodies red
    assert "not drawn" not in result.output
    assert png.stat().st_size > 10_000
    result = run_cli("view", "--robot", "panda", "--object", "box", "--task", "spatial_line", "--environment",
                     str(env), "--out", str(png))
    assert result.exit_code == 1 and "no (candidate, branch) pair is feasible" in error_line(result)


def test_a_mesh_obstacle_clear_of_the_base_is_no_overlap_though_its_box_centre_is_inside(tmp_path):
    """A tetrahedral wedge whose bounding box is centred inside panda_link0 but which stays 8.8 cm clear of it
    (coal on the URDF's mesh): no overlap (a review helper's case: the box centre was taken as a point inside
    it). A small cube wholly inside link0 still is one."""
    import trimesh
    from scene_geometry import bvh_of

    tet = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]],
                          faces=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    tet.export(tmp_path / "tet.stl")
    trimesh.creation.box(extents=(0.03, 0.03, 0.03)).export(tmp_path / "cube.stl")
    R, side = pin.rpy.rpyToMatrix(np.pi, 0, 0), 0.6
    wedge = Obstacle(name="wedge", shape="mesh", size=(side,), mesh=tmp_path / "tet.stl",
                     pose=pin.SE3(R, np.array([0, 0, 0.07]) - R @ (side / 2 * np.ones(3))))
    cube = Obstacle(name="cube", shape="mesh", size=(1.0,), mesh=tmp_path / "cube.stl",
                    pose=pin.SE3(np.eye(3), np.array([-0.04, 0, 0.07])))
    mesh, at = _base_mesh("panda", "panda_link0")
    hull = trimesh.load(tmp_path / "tet.stl").apply_scale(side)
    gap = coal.distance(mesh, at, bvh_of(hull), coal.Transform3s(wedge.pose.rotation, wedge.pose.translation),
                        coal.DistanceRequest(), coal.DistanceResult())
    assert gap > 0.05
    panda, box = mag.load_robot("panda"), mag.load_object("box")
    assert path_collisions(panda, box, [wedge]).base_overlap is None
    reason = path_collisions(panda, box, [cube]).base_overlap
    assert reason is not None and reason.bodies == (("panda_link0", "obstacle cube"),)


def test_the_overlap_note_names_the_file_it_came_from(tmp_path):
    """The same crate in two environment files, evaluated one after the other in one process: each error names its
    own file (the cached collision model is keyed by where an obstacle was given, its note says it)."""
    text = "environment:\n  - {name: crate, shape: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0, 0, 0.08]}}\n"
    for name in ("first.yaml", "second.yaml"):
        env = tmp_path / name
        env.write_text(text)
        with pytest.raises(mag.MagError) as err:
            mag.evaluate("panda", "box", "spatial_line", environment=env, rolls=1)
        assert f"obstacle crate ({env}: environment[0]) overlaps" in str(err.value)
