"""Collisions along the task in the evaluation (docs/method.md#collisions): the arm against the held object
and a table, checked independently with the links' own mesh vertices (trimesh), and the 3R left alone."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh  # reads the links' meshes independently of coal
from conftest import run_cli
from scene_geometry import coal_contacts

import mag
from mag.feasibility.path_check import _HULLS, EXACT_WITHIN
from mag.inputs.environment import Obstacle
from mag.scoring.series import collision_model

TABLE = Obstacle(name="table", shape="plane", size=(), pose=pin.SE3.Identity())

SAMPLING = 2e-3
"""[m] Spacing of 20 000 points sampled on a UR5 link's surface: a contact shallower than this may fall
between them."""


@pytest.fixture(scope="module")
def ur5_runs():
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    free = mag.evaluate(robot, box, "spatial_line", collisions=False)
    checked = mag.evaluate(robot, box, "spatial_line", environment=[TABLE])
    return robot, box, free, checked


def _box_at_tool(robot: mag.Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The held box's pose (p, R) in the world with the arm at ``q``: 5 cm along the tool frame's z."""
    pin.framesForwardKinematics(robot.model, robot.data, q)
    tool = robot.data.oMf[robot.ee_frame_id]
    return tool.translation + tool.rotation @ np.array([0.0, 0.0, 0.05]), tool.rotation


def _world_vertices(model, robot: mag.Robot, q: np.ndarray, link: str, surface: int = 0) -> np.ndarray:
    """(V, 3) world vertices of ``link``'s collision meshes at ``q`` (the URDF's meshes, scaled, placed), and
    ``surface`` points sampled evenly on their surfaces (fixed seed)."""
    geom, data = model.geom_model, model.geom_data
    pin.forwardKinematics(model.arm.model, model.arm.data, q)
    pin.updateGeometryPlacements(model.arm.model, model.arm.data, geom, data)
    out = []
    for g in range(geom.ngeoms):
        if model.names[g] == link and geom.geometryObjects[g].meshPath:
            go = geom.geometryObjects[g]
            mesh = trimesh.load(go.meshPath, force="mesh")
            v = np.asarray(mesh.vertices)
            if surface:
                v = np.vstack([v, trimesh.sample.sample_surface(mesh, surface, seed=7)[0]])
            v = v * np.asarray(go.meshScale)
            M = data.oMg[g]
            out.append(v @ M.rotation.T + M.translation)
    return np.concatenate(out)


def test_collisions_drop_pairs_and_say_which_bodies(ur5_runs):
    _, _, free, checked = ur5_runs
    dropped = free.feasible & ~checked.feasible
    assert dropped.sum() >= 20  # about half of the UR5's feasible pairs on this task (issue 21)
    assert np.array_equal(checked.feasible, free.feasible & ~dropped)
    assert all(r.startswith("collision at t = ") for r in checked.reasons[dropped])
    assert any("held object" in r for r in checked.reasons[dropped])
    assert any("obstacle table" in r for r in checked.reasons[dropped])


def _dropped_for(free, checked, body: str):
    """(pair, sample, link) of each pair dropped for a collision of a link with ``body``, at the reported time."""
    for i in np.flatnonzero(free.feasible & ~checked.feasible):
        reason = str(checked.reasons[i])
        if f" with {body}" in reason:
            t = float(reason.split("t = ")[1].split(" s")[0])
            link = reason.split("(")[1].split(f" with {body}")[0].split("; ")[-1]
            yield int(i), int(np.argmin(np.abs(free.t - t))), link


def test_a_link_below_the_table_has_a_vertex_below_it(ur5_runs):
    """Every pair dropped for the table has, at the reported time, a vertex of the named link below z = 0."""
    robot, box, free, checked = ur5_runs
    model = collision_model(robot, box, (TABLE,))
    seen = 0
    for i, k, link in _dropped_for(free, checked, "obstacle table"):
        assert _world_vertices(model, robot, free.q[i, k], link)[:, 2].min() < 0.0, checked.reasons[i]
        seen += 1
    assert seen >= 5


def test_a_link_through_the_box_has_a_vertex_inside_it(ur5_runs):
    """Every pair dropped for the held object has, at the reported time, a point of the named link's surface
    (vertices and 20 000 points sampled on it) inside the box (the box's own frame and half-sizes)."""
    robot, box, free, checked = ur5_runs
    model = collision_model(robot, box, (TABLE,))
    half = np.asarray(box.size) / 2
    seen = total = 0
    for i, k, link in _dropped_for(free, checked, "held object"):
        v = _world_vertices(model, robot, free.q[i, k], link, surface=20000)
        local = (v - free.object_path.p[k]) @ free.object_path.R[k]
        total += 1
        seen += bool(np.any(np.all(np.abs(local) <= half + SAMPLING, axis=1)))
    assert total >= 3 and seen == total, (seen, total)


def test_the_3r_keeps_its_results_and_says_collisions_are_not_checked(paper_results, arm, objects, paper_task):
    ev = paper_results["rectangle"]
    assert any("collisions are not checked" in n for n in ev.notes)
    again = mag.evaluate(arm, objects["rectangle"], paper_task, collisions=False)
    np.testing.assert_array_equal(ev.MAG, again.MAG)


def test_cli_environment_and_no_collisions(tmp_path):
    env = tmp_path / "table.yaml"
    env.write_text("environment:\n  - {name: table, shape: plane}\n")
    base = ["evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--quiet", "--jobs", "1"]
    with_table = run_cli(*base, "--environment", str(env), "--out", str(tmp_path / "a.csv"))
    without = run_cli(*base, "--no-collisions", "--out", str(tmp_path / "b.csv"))
    assert with_table.exit_code == 0 and without.exit_code == 0, (with_table.output, without.output)
    a = (tmp_path / "a.csv").read_text().count(",true,")
    b = (tmp_path / "b.csv").read_text().count(",true,")
    assert a < b
    assert "obstacle table" in (tmp_path / "a.csv").read_text()


def test_the_plane_shortcut_agrees_with_coal():
    """A mesh against a plane obstacle is decided from its vertices (mag.feasibility.path_check._below):
    the same verdict as coal's mesh-halfspace collision on 300 random UR5 configurations."""
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    model = collision_model(robot, box, (TABLE,))
    rng = np.random.default_rng(3)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert model._mesh_below
    hits = 0
    for _ in range(300):
        q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        model._place(q)
        for c in model._mesh_below:
            coal_says = pin.computeCollision(model.geom_model, model.geom_data, c)
            assert model._below(c) == coal_says
            hits += coal_says
    assert hits > 20  # both verdicts occur


def test_the_first_bounds_are_bounds_of_coal_distances():
    """The first bounds at the samples (PathCollisions._gaps, batched) against coal on the UR5's own meshes,
    holding the box over a table, at 200 random configurations: every bound is at most coal's distance of the
    pair (to 1e-9 m); a mesh or box against a plane is exactly coal's distance where it is marked exact, which
    it is wherever its bounding sphere comes within EXACT_WITHIN of the plane; a box's gap to the other
    geometry's sphere is at most their distance; near pairs occur (the bounds are not vacuous). The bounding spheres'
    gaps at one configuration (PathCollisions._sphere_gaps, the collision reason's) are at most the first bounds."""
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    model = collision_model(robot, box, (TABLE,))
    rng = np.random.default_rng(5)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q0 = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
    model.hold(q0, *_box_at_tool(robot, q0))
    q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi), size=(200, robot.model.nq))
    boxes = {int(c) for pairs, _ in model._box_pairs.values() for c in pairs.tolist()}
    assert model._on_plane and boxes
    close = planes = 0
    for k in range(len(q)):
        lb, exact, box_gap = model._gaps(model._joint_placements(q[k:k + 1])[None], model._local[None],
                                         {g: model.geom_model.geometryObjects[g].placement.homogeneous[None]
                                          for g in model._varying})
        lb, exact, box_gap = lb[0], exact[0], box_gap[0, 0]
        spheres = model._sphere_gaps(q[k])  # the collision reason's, at one configuration
        model._place(q[k])
        for c in range(len(model._pairs)):
            pin.computeDistance(model.geom_model, model.geom_data, c)
            d = float(model.geom_data.distanceResults[c].min_distance)
            if d <= 0:
                continue  # coal's distance of intersecting meshes is not a depth
            assert lb[0, c] <= d + 1e-9, (k, model._pair_names(c))
            assert spheres[c] <= lb[0, c] + 1e-9, (k, model._pair_names(c))
            if c in model._on_plane:
                g, normal, offset = model._on_plane[c]
                sphere = float(normal @ model.geom_data.oMg[g].act(model._centre[g])) - offset - model._radius[g]
                assert exact[0, c] == (sphere <= EXACT_WITHIN + 1e-12), (k, model._pair_names(c))
                if exact[0, c]:
                    assert lb[0, c] == pytest.approx(d, abs=1e-9), (k, model._pair_names(c))
                    planes += 1
            if c in boxes:
                assert box_gap[c] <= d + 1e-9, (k, model._pair_names(c))
            close += d < 0.05
    assert close > 50 and planes > 50


def test_the_hulls_bounds_are_bounds_of_coal_mesh_distances():
    """The hull level of the bounds (PathCollisions._lower_one on two meshes: their convex hulls' GJK distance at
    HULL_TOLERANCE, less hull_lower's margin) against coal's distance of the Panda's own meshes at 150 random
    configurations holding the box: never above it; and the raw GJK distance of the hulls is above the meshes'
    in many pairs (where the hulls' nearest points lie on the meshes, GJK stops within its tolerance above the
    true distance), so the margin is needed."""
    robot, box = mag.load_robot("panda"), mag.load_object("box")
    model = collision_model(robot, box, (TABLE,))
    rng = np.random.default_rng(11)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q0 = rng.uniform(lo, hi)
    model.hold(q0, *_box_at_tool(robot, q0), opening=0.06)
    meshes = [c for c in range(len(model._pairs)) if model._kinds[c] == _HULLS]
    assert len(meshes) > 20 and not model._pieces  # the Panda's meshes are convex: no pieces (nearly_convex)
    checked = above = 0
    for q in rng.uniform(lo, hi, size=(150, robot.model.nq)):
        model._place(q)
        for c in meshes:
            pin.computeDistance(model.geom_model, model.geom_data, c)
            d = float(model.geom_data.distanceResults[c].min_distance)
            if d <= 0:
                continue  # coal's distance of intersecting meshes is not a depth
            lower, exact = model._lower_one(c)
            assert not exact and lower <= d, (model._pair_names(c), lower - d)
            above += float(model._hull_data.distanceResults[c].min_distance) > d
            checked += 1
    assert checked > 3000 and above > 100


def test_the_convex_pieces_contain_the_mesh_and_bound_its_distance():
    """The convex pieces of the UR5's link meshes (convex_bounds.mesh_pieces): every triangle of a mesh lies in
    one piece (its three vertices satisfy that piece's facet inequalities, from scipy's own hull of the piece's
    points); and PairPieces.lower, at 200 random configurations holding the box, is never above coal's distance
    of the meshes, is far tighter than the whole hull's bound where the box comes near the forearm's hollow,
    and is the meshes' distance to 1e-6 m in most of those."""
    from scipy.spatial import ConvexHull

    from mag.feasibility.convex_bounds import mesh_pieces

    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    model = collision_model(robot, box, (TABLE,))
    for g in range(model.arm.geom_model.ngeoms):
        mesh = model.geom_model.geometryObjects[g].geometry
        if not isinstance(mesh, coal.BVHModelBase):
            continue
        pieces = mesh_pieces(mesh, model._hulls.geometryObjects[g].geometry)
        assert len(pieces) > 1
        facets = [ConvexHull(np.asarray(p.points())).equations for p in pieces]
        vertices = np.asarray(mesh.vertices())
        for i in range(mesh.num_tris):
            tri = vertices[[mesh.tri_indices(i)[j] for j in range(3)]]
            assert any(np.all(tri @ f[:, :3].T + f[:, 3] <= 1e-9) for f in facets), (model.names[g], i)
    rng = np.random.default_rng(3)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q0 = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
    model.hold(q0, *_box_at_tool(robot, q0))
    pieced = {model._pair_names(c) for c in model._pieces}
    assert ("forearm_link", "held object") in pieced and ("wrist_1_link", "held object") not in pieced  # 0.64, 0.93
    tighter = equal = 0
    for q in rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi), size=(200, robot.model.nq)):
        model._place(q)
        for c in model._pieces:
            pin.computeDistance(model.geom_model, model.geom_data, c)
            d = float(model.geom_data.distanceResults[c].min_distance)
            if d <= 0:
                continue
            bound = model._pieces_lower(c)
            assert bound <= d, (model._pair_names(c), bound - d)
            hull = model._lower_one(c)[0]
            if d < 0.1 and bound > hull + 1e-3:
                tighter += 1
                equal += abs(bound - d) < 1e-6
    assert tighter > 20 and equal > tighter / 2


def test_a_capsule_contains_its_points():
    """convex_bounds.capsule_of on random clouds (long, flat and round) and on the UR5 forearm's hull points:
    every point lies within the radius of the segment (the distance computed here, point to segment); a long
    link gets a radius well under its bounding sphere's (what makes it worth using)."""
    from mag.feasibility.convex_bounds import capsule_of

    rng = np.random.default_rng(2)
    clouds = [rng.normal(size=(300, 3)) * scale for scale in ([0.2, 0.03, 0.04], [0.1, 0.1, 0.001], [0.05] * 3)]
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    model = collision_model(robot, box, ())
    forearm = next(g for g in range(len(model.names)) if model.names[g] == "forearm_link")
    clouds.append(model._points[forearm])
    for points in clouds:
        start, end, radius = capsule_of(points)
        span = end - start
        s = np.clip((points - start) @ span / max(span @ span, 1e-300), 0.0, 1.0)
        assert np.all(np.linalg.norm(points - start - s[:, None] * span, axis=1) <= radius)
    assert radius < 0.5 * model._radius[forearm] and forearm in model._capsules


def test_a_large_mesh_hull_needs_no_memory_of_the_vertex_count_squared():
    """solid_hull on 6000 vertices (the Kinova's meshes have up to 22 000) stays within 20 MB of Python-tracked
    memory: its principal axes come from a thin SVD (the full one made a 6000 x 6000 U, 288 MB; for 22 000
    vertices 3.9 GB and 34 s)."""
    import tracemalloc

    from mag.feasibility.convex_bounds import solid_hull

    points = np.random.default_rng(5).normal(size=(6000, 3))
    tracemalloc.start()
    try:
        hull = solid_hull(points)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6, peak
    assert hull.num_points >= 4


def test_a_flat_point_set_gets_a_thin_solid_hull():
    """convex_bounds.solid_hull on point sets that are flat (exactly, and to 1e-8 or 3e-9 of their width: qhull
    crashes the process on those), straight, a single point, and 1e-3 thick: a hull every point lies in (its
    facet inequalities, from scipy's own hull of the hull's points), at most 2e-5 of the width (or 2 um)
    thicker than the set; and the pieces of a mesh made of two such flat sheets 3 m apart contain every one of its
    triangles."""
    from scipy.spatial import ConvexHull

    from mag.feasibility.convex_bounds import mesh_pieces, solid_hull

    rng = np.random.default_rng(4)
    sheet = np.c_[rng.uniform(size=(30, 2)), np.zeros(30)]
    sets = [sheet + np.array([0.0, 0.0, eps]) * rng.uniform(size=(30, 1)) for eps in (0.0, 1e-8, 3e-9, 1e-3)]
    sets += [np.outer(rng.uniform(size=10), [1.0, 2.0, 3.0]), np.array([[0.1, 0.2, 0.3]])]
    for points in sets:
        facets = ConvexHull(np.asarray(solid_hull(points).points())).equations
        assert np.all(points @ facets[:, :3].T + facets[:, 3] <= 1e-12)
        width = float(np.linalg.norm(np.ptp(points, axis=0)))
        assert np.ptp(np.asarray(solid_hull(points).points())[:, 2]) <= np.ptp(points[:, 2]) + 2e-5 * width + 2.1e-6
    n = 12  # two parallel grids of n x n vertices, each cell two triangles
    grid = np.array([[i / (n - 1), j / (n - 1)] for i in range(n) for j in range(n)])
    vertices = np.vstack([np.c_[grid, np.zeros(len(grid))], np.c_[grid, np.full(len(grid), 3.0)]])
    vertices[:, 2] += 1e-9 * rng.uniform(size=len(vertices))  # flat to 1e-9 m, not exactly
    cells = [(i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1)
             for i in range(n - 1) for j in range(n - 1)]
    triangles = np.array([t for off in (0, n * n) for a, b, c, d in cells for t in ((a + off, b + off, c + off),
                                                                                     (b + off, d + off, c + off))])
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(triangles), len(vertices))
    mesh.addVertices(vertices)
    mesh.addTriangles(triangles)
    mesh.endModel()
    pieces = mesh_pieces(mesh, solid_hull(vertices))
    facets = [ConvexHull(np.asarray(p.points())).equations for p in pieces]
    assert len(pieces) > 2
    for tri in vertices[triangles]:
        assert any(np.all(tri @ f[:, :3].T + f[:, 3] <= 1e-9) for f in facets)


def test_an_arm_with_a_flat_link_mesh_is_checked(tmp_path):
    """A user arm whose second link's collision mesh is a flat square (two triangles; qhull crashed the process
    on its hull before solid_hull): the collision model builds, a configuration that swings the square through
    a box obstacle collides with it, one that keeps it clear does not."""
    square = trimesh.Trimesh(vertices=[[0, -0.1, -0.1], [0, 0.1, -0.1], [0, 0.1, 0.1], [0, -0.1, 0.1]],
                             faces=[[0, 1, 2], [0, 2, 3]], process=False)
    square.export(tmp_path / "square.stl")
    inertial = ('<inertial><mass value="1"/><origin xyz="0 0 0"/>'
                '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>')
    (tmp_path / "flat.urdf").write_text(
        f'<robot name="flat"><link name="base"/><link name="l1">{inertial}</link>'
        f'<link name="l2">{inertial}<collision><origin xyz="0.3 0 0"/><geometry><mesh filename="square.stl"/>'
        '</geometry></collision></link><link name="tip"/>'
        '<joint name="j1" type="revolute"><limit lower="-3" upper="3" effort="10" velocity="1"/><parent link="base"/>'
        '<child link="l1"/><origin xyz="0 0 0.5"/><axis xyz="0 0 1"/></joint>'
        '<joint name="j2" type="revolute"><limit lower="-3" upper="3" effort="10" velocity="1"/><parent link="l1"/>'
        '<child link="l2"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/></joint>'
        '<joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.5 0 0"/></joint></robot>')
    robot = mag.load_robot(tmp_path / "flat.urdf")
    crate = Obstacle(name="crate", shape="box", size=(0.1, 0.1, 0.4),
                     pose=pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.5])))
    model = collision_model(robot, mag.load_object("box"), (crate,))
    assert model.checked
    t = np.array([0.0, 1.0])
    held = np.tile([0.0, 0.0, 1.5], (2, 1))  # the box well above the arm and the mount plane
    through = model.first_collision(np.zeros((2, 2)), held, np.tile(np.eye(3), (2, 1, 1)), t)
    assert through is not None and any("l2" in pair and "obstacle crate" in pair for pair in through.bodies)
    q = np.array([[1.5, 0.0], [1.5, 0.1]])
    assert model.first_collision(q, held, np.tile(np.eye(3), (2, 1, 1)), t) is None


def test_paths_colliding_at_their_first_sample_get_the_full_checks_verdict():
    """check_paths decides the paths that collide at their first sample from that sample alone: on 40 random
    smooth UR5 paths holding the box over a table (many start through the table or the mount plane), its
    verdicts are the full check's (PathCollisions._full_checks: reason, time, bodies, clearance), and both
    kinds occur."""
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    model = collision_model(robot, box, (TABLE,))
    rng = np.random.default_rng(8)
    lo, hi = np.maximum(robot.model.lowerPositionLimit, -np.pi), np.minimum(robot.model.upperPositionLimit, np.pi)
    t = np.linspace(0.0, 1.0, 21)
    q0, amp = rng.uniform(lo, hi, size=(40, 6)), rng.uniform(-0.3, 0.3, size=(40, 6))
    q = q0[:, None] + amp[:, None] * np.sin(np.pi * t)[None, :, None]
    qd = amp[:, None] * np.pi * np.cos(np.pi * t)[None, :, None]
    p, R = next(at for at in (_box_at_tool(robot, q) for q in q0) if at[0][2] > 0.3)  # the box above the table
    p, R = np.tile(p, (len(t), 1)), np.tile(R, (len(t), 1, 1))
    fast = list(model.check_paths(q, qd, t, p, R, [None] * 40))
    full = list(model._full_checks(q, qd, t, p, R, [None] * 40))
    assert [(str(a.reason), a.t, a.bodies, a.clearance) for a in fast] == [
        (str(b.reason), b.t, b.bodies, b.clearance) for b in full]
    at_start = sum(v.reason is not None and v.reason.t == 0.0 for v in fast)
    assert at_start > 5 and sum(v.reason is None for v in fast) + sum(
        v.reason is not None and v.reason.t > 0.0 for v in fast) > 5


def test_a_collision_depth_does_not_depend_on_the_queries_before_it():
    """The Panda's link 5 through a cylinder obstacle: the reason's penetration depth at one configuration is the
    same whatever was checked before it (Pinocchio's requests would start coal's GJK from the pair's last guess,
    which moved that depth by about 1e-6 m: convex_bounds.geometry_data starts every query cold)."""
    robot, box = mag.load_robot("panda"), mag.load_object("box")
    pole = Obstacle(name="pole", shape="cylinder", size=(0.05, 1.0),
                    pose=pin.SE3(np.eye(3), np.array([-0.3, 0.3, 0.5])))
    model = collision_model(robot, box, (TABLE, pole))
    rng = np.random.default_rng(100)
    lo, hi = np.maximum(robot.model.lowerPositionLimit, -np.pi), np.minimum(robot.model.upperPositionLimit, np.pi)
    qs = rng.uniform(lo, hi, size=(100, robot.model.nq))
    p, R = _box_at_tool(robot, qs[0])
    depths = []
    for q in qs:
        model.hold(q, p, R)
        reason = model._reason(q, 0.0, model.world_pairs)
        if any("obstacle pole" in pair for pair in reason.bodies) and reason.depth:
            depths.append((q, reason.depth))
    assert len(depths) >= 2
    for q, depth in depths:  # again, after all the others
        model.hold(q, p, R)
        assert model._reason(q, 0.0, model.world_pairs).depth == depth


def _reasons_at(model, q: np.ndarray, p: np.ndarray, R: np.ndarray) -> list[set[tuple[str, str]]]:
    """The bodies of the collision reason at ``q`` holding the box at (p, R), from the first lower bounds there (a
    sample) and from the bounding spheres (between samples)."""
    walk = model._starts(q[None, None], None, np.zeros(1), p[None], R[None], [None])[0]
    model.hold(q, p, R)
    return [set(model._reason(q, 0.0, None, gap=gap).bodies) for gap in (walk.lb[0], None)]


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_a_collision_reason_names_every_pair_coal_finds_in_contact(name):
    """At random configurations holding the box over a table, a collision's reason names exactly the pairs coal
    finds in collision (:func:`scene_geometry.coal_contacts`)."""
    robot, box = mag.load_robot(name), mag.load_object("box")
    model = collision_model(robot, box, (TABLE,))
    rng = np.random.default_rng(21)
    lo, hi = np.maximum(robot.model.lowerPositionLimit, -np.pi), np.minimum(robot.model.upperPositionLimit, np.pi)
    hits = 0
    for q in rng.uniform(lo, hi, size=(60, robot.model.nq)):
        p, R = _box_at_tool(robot, q)
        model.hold(q, p, R)
        found = coal_contacts(model, q)
        assert _reasons_at(model, q, p, R) == [found, found]
        hits += bool(found)
    assert hits >= 10


def test_a_contact_a_micrometre_deep_is_named():
    """A table placed 1 um above the UR5 forearm's lowest mesh vertex (trimesh, the URDF's mesh): the reason names
    the forearm with the table, as coal does; the pairs the reason leaves out for their lower bounds
    (REASON_SLACK) are only those that cannot collide."""
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    q = np.array([0.3, -1.2, 1.4, -0.8, 1.2, 0.1])
    p, R = _box_at_tool(robot, q)
    lowest = float(_world_vertices(collision_model(robot, box, ()), robot, q, "forearm_link")[:, 2].min())
    table = Obstacle(name="table", shape="plane", size=(), pose=pin.SE3(np.eye(3), np.array([0.0, 0.0, lowest + 1e-6])))
    model = collision_model(robot, box, (table,))
    model.hold(q, p, R)
    found = coal_contacts(model, q)
    assert ("forearm_link", "obstacle table") in found or ("obstacle table", "forearm_link") in found, found
    assert _reasons_at(model, q, p, R) == [found, found]
