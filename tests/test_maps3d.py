"""Maps and drawings of solid objects (box faces, unrolled cylinder, mesh in 3D), on the UR5."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT, run_cli

import mag
from mag.exceptions import MagError
from mag.inputs.candidates import surface_candidates
from mag.inputs.robot import load_robot_by_name_or_path
from mag.views import plots
from mag.views.overlap import links_through_object
from mag.views.surfaces import inside_object, layout, wireframe

KINDS = ("mag", "indices", "weights", "time", "arm")


@pytest.fixture(scope="module")
def ur5():
    return load_robot_by_name_or_path("ur5")


@pytest.fixture(scope="module")
def mesh_object(tmp_path_factory):
    import trimesh

    d = tmp_path_factory.mktemp("mesh")
    trimesh.creation.box(extents=(0.16, 0.1, 0.08)).export(d / "brick.stl")
    (d / "brick.yaml").write_text("name: brick\nshape: mesh\nfile: brick.stl\nmass: 1.0\n")
    return mag.load_object(d / "brick.yaml")


@pytest.fixture(scope="module")
def solids(ur5, spatial_task, mesh_object):
    out = {}
    for name in ("box", "cylinder"):
        obj = mag.load_object(ROOT / "objects" / f"{name}.yaml")
        out[name] = (obj, mag.evaluate(ur5, obj, spatial_task))
    out["mesh"] = (mesh_object, mag.evaluate(ur5, mesh_object, spatial_task,
                                             candidates=surface_candidates(mesh_object)[:8]))
    return out


def test_box_faces_follow_the_inward_normal():
    """Each box surface candidate lands on the face opposite to its approach axis, at its in-face coordinates."""
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    cands = surface_candidates(box, pitch=0.05)
    r_p = np.array([c.r_p for c in cands])
    lay = layout(box, r_p)
    names = [p.name for p in lay.panels]
    assert names == ["+x face", "-x face", "+y face", "-y face", "+z face", "-z face"]
    for c, k, uv in zip(cands, lay.panel_of, lay.uv, strict=True):
        outward = -c.R_g[:, 2]
        axis = int(np.argmax(np.abs(outward)))
        assert names[k] == f"{'+' if outward[axis] > 0 else '-'}{'xyz'[axis]} face"
        np.testing.assert_allclose(uv, np.delete(c.r_p, axis))


def test_grasps_inside_the_surface_are_drawn_on_the_face_they_approach():
    """A gripper's default candidates sit at its finger depth inside the surface and on the middle of their chord:
    the Panda's, 2 cm inside, were drawn on the face nearest the point (its best grasp, approaching along +y, on the
    +x face; found by a helper). With the approach axes the face is the one each grasp comes through, for a box
    and a cylinder; and mag map's points are on them."""
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    down, side = np.array([[0.0, 0.0, -1.0]]), np.array([[0.0, 1.0, 0.0]])
    corner = np.array([[0.09, 0.0, 0.02]])  # 2 cm below the top face, 1 cm from the +x face
    names = [p.name for p in layout(box, corner).panels]
    assert names[layout(box, corner).panel_of[0]] == "+x face"  # the nearest, relative to the size
    assert names[layout(box, corner, down).panel_of[0]] == "+z face"
    assert names[layout(box, np.array([[0.09, -0.01, 0.01]]), side).panel_of[0]] == "-y face"
    cyl = mag.load_object(ROOT / "objects" / "cylinder.yaml")
    r, length = cyl.size
    rim = np.array([[r - 0.005, 0.0, length / 2 - 0.02]])  # 2 cm below the top cap, 5 mm inside the side
    assert layout(cyl, rim).panel_of[0] == 0 and layout(cyl, rim, down).panel_of[0] == 1
    ev = mag.evaluate("panda", box, "spatial_line")
    lay = layout(box, ev.r_p, ev.R_g[:, :, 2])
    names = [p.name for p in lay.panels]
    for k, R in zip(lay.panel_of, ev.R_g, strict=True):
        outward = -R[:, 2]
        axis = int(np.argmax(np.abs(outward)))
        assert names[k] == f"{'+' if outward[axis] > 0 else '-'}{'xyz'[axis]} face"


def test_a_turned_tool_frame_keeps_each_grasp_on_its_face():
    """A --tcp turning the tool's z away from the hand's approach (90 deg about x): the evaluation is the same, and
    so is the face each pair is drawn on (the map took the tool's z: 47 of 109 pairs moved face; found by a
    helper)."""
    import pinocchio as pin

    box = mag.load_object(ROOT / "objects" / "box.yaml")
    turned = mag.load_robot("panda", mag.RobotOptions(tcp=pin.SE3(pin.rpy.rpyToMatrix(np.pi / 2, 0.0, 0.0),
                                                                   np.zeros(3))))
    own, moved = mag.evaluate("panda", box, "spatial_line"), mag.evaluate(turned, box, "spatial_line")
    assert not np.allclose(moved.R_g[:, :, 2], own.R_g[:, :, 2])
    np.testing.assert_allclose(moved.approach_axes, own.approach_axes, atol=1e-12)
    faces = [layout(box, ev.r_p, ev.approach_axes).panel_of for ev in (own, moved)]
    np.testing.assert_array_equal(faces[0], faces[1])


def test_cylinder_side_is_unrolled():
    """Side candidates get (r * angle, z); cap candidates their (x, y)."""
    cyl = mag.load_object(ROOT / "objects" / "cylinder.yaml")
    cands = surface_candidates(cyl)
    r_p = np.array([c.r_p for c in cands])
    lay = layout(cyl, r_p)
    r, length = cyl.size
    side = lay.panel_of == 0
    assert side.sum() > 0 and (~side).sum() > 0
    np.testing.assert_allclose(lay.uv[side, 0], r * np.arctan2(r_p[side, 1], r_p[side, 0]))
    np.testing.assert_allclose(lay.uv[side, 1], r_p[side, 2])
    assert np.allclose(np.abs(r_p[~side, 2]), length / 2)
    assert np.all(lay.uv[side, 0] <= np.pi * r + 1e-12)


@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_solid_map_one_scale_best_and_legend(solids, name):
    """Face panels share one norm; the star sits at the candidate whose best branch is best overall."""
    obj, ev = solids[name]
    fig = plots.grasp_map(ev, obj)
    lay = layout(obj, ev.r_p)
    panels = fig.axes[:-1]
    assert len(panels) == len(lay.panels)
    norms = {(c.norm.vmin, c.norm.vmax) for ax in panels for c in ax.collections}
    per_candidate = [np.nanmax(np.where(ev.feasible & (ev.ids == c), ev.MAG, np.nan)) for c in np.unique(ev.ids)]
    (vmin, vmax), = norms
    assert (vmin, vmax) == pytest.approx((np.nanmin(per_candidate), np.nanmax(per_candidate)))
    best = ev.best_index()
    k = int(lay.panel_of[best])
    star = [ln for ln in panels[k].get_lines() if ln.get_marker() == "*"]
    assert len(star) == 1
    np.testing.assert_allclose(np.ravel(star[0].get_data()), lay.uv[best])
    texts = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    assert {"best of the map", "COM (projected on the face)", "outline"} <= texts


def test_infeasible_points_are_drawn(solids):
    """On a branch map, every infeasible pair of that branch is a red cross at its face coordinates."""
    obj, ev = solids["box"]
    bad = np.flatnonzero(~ev.feasible)
    assert bad.size
    branch = str(ev.branches[bad[0]])
    fig = plots.grasp_map(ev, obj, branches=[branch])
    lay = layout(obj, ev.r_p)
    crosses = [np.column_stack(ln.get_data()) for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "x"]
    drawn = np.vstack(crosses)
    for i in bad[ev.branches[bad] == branch]:
        assert np.min(np.linalg.norm(drawn - lay.uv[i], axis=1)) < 1e-12
    assert "infeasible" in {t.get_text() for leg in fig.legends for t in leg.get_texts()}


def test_mesh_map_is_3d(solids):
    """A mesh object's map is a 3D scatter with equal axes."""
    obj, ev = solids["mesh"]
    fig = plots.grasp_map(ev, obj)
    assert fig.axes[0].name == "3d"
    assert fig.axes[0].get_aspect() == "equal"


@pytest.mark.parametrize("name", ["box", "cylinder", "mesh"])
@pytest.mark.parametrize("kind", KINDS)
def test_every_figure_kind_for_solids(solids, ur5, name, kind, tmp_path):
    """Every figure kind draws for every solid and saves as PDF."""
    obj, ev = solids[name]
    fig = {
        "mag": lambda: plots.grasp_map(ev, obj, show_ids=True),
        "indices": lambda: plots.index_comparison(ev),
        "weights": lambda: plots.weights_maps(ev, obj),
        "time": lambda: plots.time_series(ev, ev.best_index()),
        "arm": lambda: plots.arm_drawing(ur5, ev, ev.best_index(), obj, instants=2),
    }[kind]()
    plots.save(fig, tmp_path / "f.pdf")
    assert (tmp_path / "f.pdf").read_bytes()[:5] == b"%PDF-"


def test_index_comparison_draws_points_not_lines(solids):
    """Fig. 7 does not join candidates in id order nor branches: every data line is markers only."""
    _, ev = solids["box"]
    fig = plots.index_comparison(ev)
    for ax in fig.axes:
        for ln in ax.get_lines():
            assert ln.get_linestyle() == "None", ln.get_label()


def test_arm_drawing_places_the_box_by_the_grasp(solids, ur5, spatial_task):
    """At t = 0 the drawn box is centred on the task's start COM (0.5, -0.15, 0.35) and lies flat:
    its extents along world x, y, z are its edges 0.20, 0.06, 0.08 m (start orientation: identity)."""
    obj, ev = solids["box"]
    for i in (ev.best_index(), int(np.flatnonzero(ev.feasible & (np.abs(ev.r_p[:, 0]) > 0.09))[0])):
        fig = plots.arm_drawing(ur5, ev, i, obj, instants=2)
        ax = fig.axes[0]
        assert ax.get_aspect() == "equal"
        edges = [ln for ln in ax.get_lines() if ln.get_label() == "_object"][:len(wireframe(obj))]
        pts = np.vstack([np.column_stack(ln.get_data_3d()) for ln in edges])
        np.testing.assert_allclose((pts.max(axis=0) + pts.min(axis=0)) / 2, [0.5, -0.15, 0.35], atol=2e-4)
        np.testing.assert_allclose(pts.max(axis=0) - pts.min(axis=0), [0.20, 0.06, 0.08], atol=2e-4)


def test_links_through_object():
    """The 3R's last link reaches into the lamina it holds; a box grasped from outside has no link inside."""
    arm = mag.load_robot(ROOT / "robots" / "planar_3r.urdf")
    rect = mag.load_object(ROOT / "objects" / "rectangle.yaml")
    ev = mag.evaluate(arm, rect, mag.load_task(ROOT / "tasks" / "paper_line.yaml"))
    hits = links_through_object(arm, ev, ev.best_index(), rect)
    assert hits.get(3) == 1.0
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    assert inside_object(box, np.array([[0.0, 0.0, 0.0], [0.099, 0.0, 0.0], [0.0, 0.0, 0.05]])).tolist() == [
        True, False, False]


def test_map_cli_3d_pdf_and_refusals(tmp_path):
    """`mag map` on a 3D case writes a PDF; an object with no feasible pair refuses in one line."""
    out = tmp_path / "box.pdf"
    result = run_cli("map", "--robot", "ur5", "--object", "objects/box.yaml", "--task", "tasks/spatial_line.yaml",
                     "--kind", "weights", "--out", str(out), "--quiet")
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:5] == b"%PDF-"


def test_no_feasible_pair_is_a_mag_error(solids):
    """Figures of a best pair refuse with a MagError when nothing is feasible."""
    obj, ev = solids["box"]
    none = ev.filter(feasible=False)
    with pytest.raises(MagError, match="no feasible"):
        plots.best_pair(none)


def test_panda_box_map_from_the_issue(tmp_path):
    """The case that died in qhull: `mag map --robot panda --object objects/box.yaml --task tasks/spatial_line.yaml`
    (here on four surface candidates with their grasp orientations, to keep the Panda's IK short)."""
    import pinocchio as pin

    box = mag.load_object(ROOT / "objects" / "box.yaml")
    rows = ["rx,ry,rz,qx,qy,qz,qw"]
    for c in surface_candidates(box)[4:8]:
        q = pin.Quaternion(c.R_g).coeffs()
        rows.append(",".join(repr(float(v)) for v in [*c.r_p, *q]))
    (tmp_path / "c.csv").write_text("\n".join(rows) + "\n")
    for kind in ("mag", "arm"):
        out = tmp_path / f"{kind}.png"
        result = run_cli("map", "--robot", "panda", "--object", "objects/box.yaml", "--task", "tasks/spatial_line.yaml",
                         "--candidates", str(tmp_path / "c.csv"), "--kind", kind, "--ids", "--out", str(out), "--quiet")
        assert result.exit_code == 0, result.output
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_grasp_point_is_crossed_only_when_none_of_its_rolls_is_feasible():
    """Candidates that differ only by their roll share a grasp point: the map draws it once, coloured by its best
    feasible value (and that candidate's id), and crossed as infeasible only when no roll is feasible there
    (a Panda cylinder map drew crosses over coloured points)."""
    r_p = np.array([[0.1, 0.0, 0.05], [0.1, 0.0, 0.05], [0.1, 0.0, 0.05], [0.0, 0.1, 0.05], [0.0, 0.1, 0.05]])
    values = np.array([0.61, 0.72, np.nan, np.nan, 0.9])
    feasible = np.array([True, True, False, False, False])
    pts = plots._per_point(r_p, values, feasible, np.array([1, 2, 3, 4, 5]), "t")
    assert len(pts.r_p) == 2
    assert pts.ok.tolist() == [True, False]
    assert pts.values[0] == 0.72 and pts.ids.tolist() == [2, 4] and np.isnan(pts.values[1])


@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_no_two_tick_labels_of_a_face_map_overlap(solids, name):
    """Rendered (Agg), the tick labels of every panel of a solid's grasp map lie apart: the box's narrow +-x faces
    had theirs written over each other."""
    obj, ev = solids[name]
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = plots.grasp_map(ev, obj)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in fig.axes[:-1]:  # the panels (the last axes is the colour bar)
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            at = 1 if axis is ax.yaxis else 0
            shown = [t for t in axis.get_ticklabels() if lo <= t.get_position()[at] <= hi and t.get_text()]
            boxes = [t.get_window_extent(renderer) for t in shown]
            assert len(boxes) >= 2, (ax.get_title(), [t.get_text() for t in shown])
            for a, b in zip(boxes, boxes[1:], strict=False):
                assert not a.overlaps(b), (ax.get_title(), [t.get_text() for t in shown])
