"""Boxes, cylinders and meshes: inertias, surface candidates and oriented candidate files."""

from __future__ import annotations

import csv
import logging

import numpy as np
import pinocchio as pin
import pytest
import trimesh
from conftest import ROOT, run_cli

import mag
from mag.exceptions import InputFileError
from mag.inputs.candidates import read_candidates_csv, surface_candidates
from mag.inputs.objects import box_inertia, cylinder_inertia


def test_box_inertia_computed_from_size():
    """A box without an inertia gets the uniform-box formula m/12 (b^2 + c^2, ...)."""
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    a, b, c = 0.20, 0.06, 0.08
    np.testing.assert_allclose(np.diag(box.inertia), 2.0 / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]))


def test_cylinder_mass_and_inertia_from_density():
    """Density x volume gives the mass; inertia is the solid-cylinder formula."""
    cyl = mag.load_object(ROOT / "objects" / "cylinder.yaml")
    mass = 2700.0 * np.pi * 0.04**2 * 0.20
    assert cyl.mass == pytest.approx(mass)
    np.testing.assert_allclose(cyl.inertia, cylinder_inertia(mass, 0.04, 0.20))
    assert cyl.inertia[0, 0] == pytest.approx(mass * (3 * 0.04**2 + 0.2**2) / 12)


@pytest.mark.parametrize(("extra", "message"), [
    ("mass: 2\ndensity: 1000\n", "both mass and density given; expected one of them"),
    ("density: 1000\ninertia: {ixx: 1, iyy: 1, izz: 1}\n", "inertia without mass; expected mass with it"),
    ("", "missing; expected mass [kg] (and optionally inertia) or density [kg/m^3]")],
    ids=["mass-and-density", "inertia-with-density", "neither"])
def test_a_solid_takes_its_mass_or_its_density(tmp_path, extra, message):
    """docs/inputs.md: mass [kg] (+ inertia) or density, one of them; both was silently read as the mass."""
    path = tmp_path / "o.yaml"
    path.write_text("name: o\nshape: box\nsize: [0.1, 0.08, 0.2]\n" + extra)
    with pytest.raises(InputFileError) as err:
        mag.load_object(path)
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value)


def test_mesh_inertia_matches_the_box_formula(tmp_path):
    """A box exported as an STL mesh gets the same mass and inertia through trimesh as the formula."""
    trimesh.creation.box(extents=(0.3, 0.2, 0.1)).export(tmp_path / "box.stl")
    (tmp_path / "m.yaml").write_text("name: meshbox\nshape: mesh\nfile: box.stl\ndensity: 1000\n")
    obj = mag.load_object(tmp_path / "m.yaml")
    mass = 1000 * 0.3 * 0.2 * 0.1
    assert obj.mass == pytest.approx(mass)
    np.testing.assert_allclose(obj.inertia, box_inertia(mass, (0.3, 0.2, 0.1)), rtol=1e-6, atol=1e-9)  # STL float32
    cands = surface_candidates(obj, pitch=0.1)
    assert len(cands) >= 10
    for c in cands:
        on_face = np.isclose(np.abs(c.r_p), [0.15, 0.1, 0.05], atol=1e-6)
        assert on_face.any()
        np.testing.assert_allclose(c.R_g.T @ c.R_g, np.eye(3), atol=1e-12)


def test_mesh_surface_candidates_come_without_trimeshs_sampling_warning(tmp_path, caplog):
    """The even sampling of a mesh's surface keeps fewer points than asked when they would be closer than the
    pitch, by design: trimesh's warning ('only got 3/4 samples!') is not passed on (mag map printed it)."""
    trimesh.creation.cylinder(radius=0.03, height=0.15).export(tmp_path / "c.stl")
    (tmp_path / "c.yaml").write_text("name: c\nshape: mesh\nfile: c.stl\ndensity: 1000\n")
    obj = mag.load_object(tmp_path / "c.yaml")
    with caplog.at_level(logging.WARNING, logger="trimesh"):
        cands = surface_candidates(obj, pitch=0.1)
        assert logging.getLogger("trimesh").level == logging.WARNING  # the logger's level given back
    assert cands and not [r for r in caplog.records if "samples" in r.getMessage()]


def test_missing_mesh_file(tmp_path):
    """A mesh object whose file is missing names the YAML, the field and the path."""
    f = tmp_path / "m.yaml"
    f.write_text("shape: mesh\nfile: nowhere.stl\nmass: 1.0\n")
    with pytest.raises(InputFileError, match="file: mesh file .*nowhere.stl.* not found"):
        mag.load_object(f)


def test_box_surface_candidates_approach_along_inward_normal():
    """Box candidates lie on the faces with the EE z axis along the inward normal."""
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    cands = surface_candidates(box)
    assert len(cands) == 10
    half = np.array([0.10, 0.03, 0.04])
    for c in cands:
        axis = int(np.argmax(np.abs(c.r_p) / half))
        assert abs(c.r_p[axis]) == pytest.approx(half[axis])
        inward = -np.sign(c.r_p[axis]) * np.eye(3)[axis]
        np.testing.assert_allclose(c.R_g[:, 2], inward, atol=1e-12)
        assert np.linalg.det(c.R_g) == pytest.approx(1.0)


def test_candidates_with_orientations(tmp_path):
    """Candidate files may carry a quaternion (qx,qy,qz,qw) or roll-pitch-yaw [rad]."""
    q = tmp_path / "q.csv"
    q.write_text("rx,ry,rz,qx,qy,qz,qw\n0.1,0,0,0,0,0.7071067811865476,0.7071067811865476\n")
    r = tmp_path / "r.csv"
    r.write_text("rx,ry,rz,roll,pitch,yaw\n0.1,0,0,0,0,1.5707963267948966\n")
    Rq = read_candidates_csv(q)[0].R_g
    Rr = read_candidates_csv(r)[0].R_g
    np.testing.assert_allclose(Rq, pin.rpy.rpyToMatrix(0, 0, np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(Rr, Rq, atol=1e-12)
    bad = tmp_path / "b.csv"
    bad.write_text("rx,ry,rz,qx,qy,qz,qw\n0,0,0,0,0,0,2\n")
    with pytest.raises(InputFileError, match="expected a unit quaternion"):
        read_candidates_csv(bad)


def test_csv_points_alone_take_the_default_orientation_as_api_points_do(tmp_path):
    """A candidates CSV with rx,ry,rz only is oriented as (N, 3) points passed to mag.evaluate: on the box's top
    face, the approach axis along the inward normal (-z), on the CLI as in the API and in a scene. It got the
    identity (the hand inside the box, every pair colliding)."""
    from mag.inputs.candidates import read_candidate_points_or_poses

    points = tmp_path / "top.csv"
    points.write_text("rx,ry,rz\n0,0,0.04\n0.02,0,0.04\n")
    found = read_candidate_points_or_poses(points)
    np.testing.assert_array_equal(found, [[0, 0, 0.04], [0.02, 0, 0.04]])
    box, task = mag.load_object("box"), mag.load_task("spatial_line")
    api = mag.evaluate("ur5", box, task, candidates=found)
    assert api.feasible.any()
    down = np.array([api.grasp(i).grasp_in_object.rotation[:, 2] for i in range(len(api))])
    np.testing.assert_allclose(down, np.tile([0.0, 0.0, -1.0], (len(api), 1)), atol=1e-12)  # z into the top face
    out = tmp_path / "r.csv"
    result = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--candidates",
                     str(points), "--out", str(out), "--quiet")
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    assert [r["feasible"] for r in rows] == ["true" if f else "false" for f in api.feasible]
    assert read_candidates_csv(points)[0].R_g.tolist() == np.eye(3).tolist()  # the rows as written, for callers


def test_grasp_orientation_rotates_the_fused_inertia(arm, paper_task, objects):
    """A grasp orientation about z (R_g) keeps C but changes the EE path, hence q."""
    rect = objects["rectangle"]
    plain = mag.Candidate(id=1, r_p=np.zeros(3), is_com=True)
    turned = mag.Candidate(id=1, r_p=np.zeros(3), R_g=pin.rpy.rpyToMatrix(0, 0, 0.3), is_com=True)
    a = mag.evaluate(arm, rect, paper_task, candidates=[plain])
    b = mag.evaluate(arm, rect, paper_task, candidates=[turned])
    np.testing.assert_allclose(a.C, b.C)
    assert not np.allclose(a.q, b.q)
