"""Figures: expected axes and artists, value ranges, marked best points; `mag map` and `mag paper`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_OBJECTS, ROOT
from typer.testing import CliRunner

import mag
from mag.cli.commands import app
from mag.inputs.candidates import surface_candidates
from mag.inputs.robot import load_robot_by_name_or_path
from mag.views import plots

runner = CliRunner()


def _line(ax, label):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert found, f"no {label!r} marker"
    return found[0]


def _contour(ax):
    sets = [c for c in ax.collections if hasattr(c, "levels")]
    assert len(sets) == 1
    return sets[0]


@pytest.mark.parametrize("name", PAPER_OBJECTS)
def test_grasp_map_range_and_best(paper_results, objects, name):
    """One panel per branch on one colour scale spanning both branches' MAG; the star is each arg-max."""
    ev = paper_results[name]
    fig = plots.grasp_map(ev, objects[name])
    panels = [ax for ax in fig.axes if ax.get_title().startswith(name)]
    assert len(panels) == 2 and len(fig.axes) == 3  # two maps and one shared colour bar
    both = ev.MAG[ev.feasible]
    for ax, branch in zip(panels, ("positive", "negative"), strict=True):
        sel = (ev.branches == branch) & ev.feasible
        cs = _contour(ax)
        assert cs.levels[0] == pytest.approx(both.min()) and cs.levels[-1] == pytest.approx(both.max())
        assert (cs.norm.vmin, cs.norm.vmax) == pytest.approx((both.min(), both.max()))
        i = np.flatnonzero(sel)[np.argmax(ev.MAG[sel])]
        np.testing.assert_allclose(np.ravel(_line(ax, "best").get_data()), ev.r_p[i, :2])
        np.testing.assert_allclose(np.ravel(_line(ax, "COM").get_data()), [0.0, 0.0])
    _round_ticks(fig.axes[-1])
    _legend_has(fig, "best of the map", "COM", "outline")


def _round_ticks(bar_ax):
    """Colour-bar ticks inside the range at round values (k x 10^n, k in 1, 2, 2.5, 5)."""
    ticks = [t for t in bar_ax.get_yticks() if bar_ax.get_ylim()[0] - 1e-12 <= t <= bar_ax.get_ylim()[1] + 1e-12]
    assert len(ticks) >= 2
    step = np.diff(ticks)
    assert np.allclose(step, step[0])
    mant = step[0] / 10 ** np.floor(np.log10(step[0]))
    assert min(abs(mant - k) for k in (1, 2, 2.5, 5, 10)) < 1e-6
    assert np.allclose(np.asarray(ticks) / step[0], np.round(np.asarray(ticks) / step[0]))


def _legend_has(fig, *labels):
    texts = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    assert set(labels) <= texts, texts


def test_l_shape_notch_is_masked(paper_results, objects):
    """No filled region of the L-shape map reaches into the notch (drawing x > 0.3 and y > 0.3)."""
    fig = plots.grasp_map(paper_results["l_shape"], objects["l_shape"])
    com = objects["l_shape"].com_in_drawing
    assert fig.axes[0].get_title().startswith("l_shape") and fig.axes[1].get_title().startswith("l_shape")
    for ax in fig.axes[:2]:
        cs = _contour(ax)
        vertices = np.vstack([p.vertices for p in cs.get_paths() if len(p.vertices)])
        x, y = vertices[:, 0] + com[0], vertices[:, 1] + com[1]
        assert len(vertices) > 100
        assert not np.any((x > 0.3 + 1e-6) & (y > 0.3 + 1e-6))


def test_index_comparison_marks_best_of_each(paper_results):
    """C, D, R and MAG are drawn per branch, each with its arg-max marked."""
    ev = paper_results["rectangle"]
    fig = plots.index_comparison(ev)
    assert len(fig.axes) == 2
    for ax, branch in zip(fig.axes, ("positive", "negative"), strict=True):
        sel = (ev.branches == branch) & ev.feasible
        for key in ("C", "D", "R", "MAG"):
            v = getattr(ev, key)[sel]
            best_id = ev.ids[sel][np.argmax(v)]
            marker = _line(ax, f"best {key} (id {best_id})")
            assert marker.get_ydata()[0] == pytest.approx(v.max())


def test_weights_maps_best_points(paper_results, objects):
    """Fig. 8: three weight sets per branch, each map's star at its own arg-max."""
    ev = paper_results["bar"]
    ws = ((0.8, 0.1, 0.1), (0.1, 0.8, 0.1), (0.1, 0.1, 0.8))
    fig = plots.weights_maps(ev, objects["bar"], ws)
    maps = [ax for ax in fig.axes if ax.get_title().startswith("W =")]
    assert len(maps) == 6 and len(fig.axes) == 7  # six maps, one colour bar
    norms = {(_contour(ax).norm.vmin, _contour(ax).norm.vmax) for ax in maps}
    assert len(norms) == 1
    sel = (ev.branches == "positive") & ev.feasible
    for ax, w in zip(maps[:3], ws, strict=True):
        v = w[0] * ev.C + w[1] * ev.D + w[2] * ev.R
        i = np.flatnonzero(sel)[np.argmax(v[sel])]
        np.testing.assert_allclose(np.ravel(_line(ax, "best").get_data()), ev.r_p[i, :2])


def test_time_series_and_arm_drawing(paper_results, arm, objects):
    """The time series has six panels of K points; the arm drawing shows the chosen instants."""
    ev = paper_results["rectangle"]
    fig = plots.time_series(ev, ev.best_index())
    assert len(fig.axes) == 6
    assert all(len(ln.get_xdata()) == len(ev.t) for ax in fig.axes for ln in ax.get_lines())
    fig = plots.arm_drawing(arm, ev, ev.best_index(), objects["rectangle"], instants=4)
    arm_lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("t = ")]
    assert len(arm_lines) == 4
    # the drawn tool point is the EE target: object COM path point + R r_p (COM grasp: the COM itself)
    x, y = arm_lines[0].get_data()
    assert (x[-1], y[-1]) == pytest.approx((0.0, 1.0), abs=1e-9)


def test_arm_drawing_in_3d(box_panda):
    """For a spatial arm the drawing is 3D."""
    robot, ev, obj = box_panda
    fig = plots.arm_drawing(robot, ev, ev.best_index(), obj, instants=3)
    assert fig.axes[0].name == "3d"


@pytest.fixture(scope="module")
def box_panda():
    robot = load_robot_by_name_or_path("panda")
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    ev = mag.evaluate(robot, box, mag.load_task(ROOT / "tasks" / "spatial_line.yaml"),
                      candidates=surface_candidates(box)[6:8])
    return robot, ev, box


def _valid_image(path):
    data = path.read_bytes()
    assert len(data) > 1000
    if path.suffix == ".png":
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    elif path.suffix == ".pdf":
        assert data[:5] == b"%PDF-"
    else:
        assert b"<svg" in data[:2000]


def test_mag_map_png_and_svg(tmp_path):
    """`mag map` writes a valid PNG, SVG or PDF; a bad suffix is a usage error."""
    for suffix, kind in ((".png", "mag"), (".svg", "indices"), (".pdf", "weights")):
        out = tmp_path / f"m{suffix}"
        result = runner.invoke(app, ["map", "--object", "l_shape", "--kind", kind, "--out", str(out)])
        assert result.exit_code == 0, result.output
        _valid_image(out)
    result = runner.invoke(app, ["map", "--object", "bar", "--out", str(tmp_path / "m.jpg")])
    assert result.exit_code == 2 and "expected a .png, .svg or .pdf file" in result.output


def test_evaluate_plot_option(tmp_path):
    """`mag evaluate --plot` writes the grasp map next to the ranking."""
    out = tmp_path / "map.png"
    result = runner.invoke(app, ["evaluate", "--object", "objects/rectangle.yaml", "--plot", str(out)])
    assert result.exit_code == 0, result.output
    _valid_image(out)


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """One `mag paper --out DIR --quiet` run (the whole section 4: ~20 s), shared by the tests below; the
    progress calls that `write_paper` makes on the way are recorded (the real function runs, the recorder
    passes each call on to the command's own progress bar)."""
    from mag.views import report

    out, calls = tmp_path_factory.mktemp("paper") / "paper", []
    real = report.write_paper

    def recording(folder, progress=None):
        def both(done, total, stage):
            calls.append((done, total, stage))
            if progress is not None:
                progress(done, total, stage)
        return real(folder, progress=both)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(report, "write_paper", recording)
        result = runner.invoke(app, ["paper", "--out", str(out), "--quiet"])
    return out, result, calls


@pytest.mark.xdist_group("paper_run")  # one worker: one `mag paper` run for both tests
def test_mag_paper_writes_everything(paper_run):
    """`mag paper` writes 5 figures and a CSV per object and a report with the section 5 check."""
    out, result, _ = paper_run
    assert result.exit_code == 0, result.output
    for name in PAPER_OBJECTS:
        for stem in (f"fig6_{name}_map", f"fig7_{name}_indices", f"fig8_{name}_weights", f"time_{name}_best",
                     f"arm_{name}_best"):
            _valid_image(out / f"{stem}.png")
        assert (out / f"results_{name}.csv").stat().st_size > 1000
    report = (out / "report.md").read_text()
    assert "## Section 5 check" in report and "ranks first in 6 of 6" in report
    assert "## Cooperative grasps: two arms carrying the bar" in report
    for sharing in ("equal", "min-norm"):
        _valid_image(out / f"coop_two_3r_bar_{sharing}_pairs.png")
    assert report.count("| 1 | ") >= 6


@pytest.mark.xdist_group("paper_run")
def test_paper_report_embeds_images_and_warns(paper_run):
    """report.md embeds every figure it writes, warns where the 3R's links pass through the object,
    and the progress callback advances once per evaluation and per figure."""
    out, result, calls = paper_run
    written = [Path(line.removeprefix("wrote ")) for line in result.output.splitlines() if line.startswith("wrote ")]
    report = (out / "report.md").read_text()
    images = [f.name for f in written if f.suffix == ".png"]
    assert len(images) == 17
    for name in images:
        assert f"]({name})" in report, name
    assert report.count("**Warning:** in the arm drawing the links pass through the object") == 3
    assert "link 3 at 100% of the samples" in report
    assert [c[0] for c in calls] == list(range(1, 21)) and {c[1] for c in calls} == {20}
    assert calls[1][2] == "fig6_l_shape_map.png"


def test_a_7r_arms_indices_are_drawn_by_posture():
    """The Panda names a branch by posture and held value (``LUF@+1.13``), nearly one name per candidate: the
    figure drew one panel per name (95 for 109 pairs, a 35,000 px tall image); now one per posture, each
    candidate's best pair of that posture (the values, checked against the evaluation here), and at most
    MAX_PANELS; a two-Panda pair map draws one panel of each candidate pair's best branch pair (it drew 80,898)."""
    ev = mag.evaluate("panda", "box", "spatial_line")
    fig = plots.index_comparison(ev)
    postures = sorted({str(b).split("@")[0] for b, f in zip(ev.branches, ev.feasible, strict=True) if f})
    assert 1 < len(fig.axes) == len(postures) <= plots.MAX_PANELS
    for ax in fig.axes:
        name = ax.get_title().split(", ")[-1].removesuffix(" postures")
        assert name in postures
        mine = [i for i in np.flatnonzero(ev.feasible) if str(ev.branches[i]).split("@")[0] == name]
        best = {}
        for i in mine:
            best[int(ev.ids[i])] = max(best.get(int(ev.ids[i]), -np.inf), float(ev.MAG[i]))
        drawn = _line(ax, "MAG")
        assert dict(zip(drawn.get_xdata().tolist(), drawn.get_ydata().tolist(), strict=True)) == pytest.approx(best)
    scene = mag.load_scene(ROOT / "scenes" / "two_panda_box.yaml")
    pairs = plots.pair_map(mag.evaluate_scene(scene))
    assert len(pairs.axes) <= plots.MAX_PANELS + 2  # the panels, the outline and the colour bar
    rows = [(f"{a}@+{k / 100:.2f}", f"{b}@-{k / 100:.2f}") for k in range(100) for a in ("LUF", "RUF")
            for b in ("LUF", "RDF")]
    keys, panels = plots.panel_groups(rows, np.ones(len(rows), dtype=bool))
    assert panels == ["LUF | LUF", "LUF | RDF", "RUF | LUF", "RUF | RDF"] and keys[1] == "LUF | RDF"
    rows += [(f"{a}@+0.10", f"{b}@+0.20") for a in ("LDN", "LDF", "RDN") for b in ("LDN", "LDF")]  # 10 pairs
    assert plots.panel_groups(rows, np.ones(len(rows), dtype=bool))[1] == ["best branch pair"]
    assert plots.panel_groups([("b1",), ("b2",)] * 5, np.ones(10, dtype=bool))[1] == ["b1", "b2"]


def test_map_takes_the_options_of_evaluate(tmp_path, monkeypatch):
    """mag map takes evaluate's environment, collision, scoring, robot and performance options (it had none of
    --environment, --no-collisions, --rolls, --approach, --min-clearance, --jobs, so a map could not show a table's
    verdicts; found by a helper): with a table 0.35 m under the box's path and a TCP offset, the map draws the very
    pairs and verdicts mag.evaluate gives with them."""
    import mag.cli.commands as commands

    table = tmp_path / "table.yaml"
    table.write_text("environment:\n  - {name: table, shape: box, size: [0.6, 0.6, 0.1], "
                     "pose: {xyz: [0.5, 0, 0.05]}}\n")
    drawn = []
    real = commands._map_figure
    monkeypatch.setattr(commands, "_map_figure", lambda kind, ev, *a: drawn.append(ev) or real(kind, ev, *a))
    result = runner.invoke(app, ["map", "--robot", "ur5", "--object", str(ROOT / "objects" / "box.yaml"), "--task",
                                 str(ROOT / "tasks" / "spatial_line.yaml"), "--environment", str(table), "--tcp",
                                 "0,0,0.01", "--min-clearance", "0.005", "--jobs", "1", "--out",
                                 str(tmp_path / "m.png")])
    assert result.exit_code == 0, result.output
    want = mag.evaluate(mag.load_robot("ur5", mag.RobotOptions(tcp=[0, 0, 0.01])), "box", "spatial_line",
                        environment=table, min_clearance=0.005)
    np.testing.assert_array_equal(drawn[0].reasons, want.reasons)
    assert any("table" in r for r in want.reasons)
    np.testing.assert_array_equal(drawn[0].MAG, want.MAG)
