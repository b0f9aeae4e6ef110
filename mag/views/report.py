"""`mag paper`: every figure of the paper's section 4 for the three objects, plus a Markdown report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import mag.views.plots as plots
from mag._atomic import atomic_text
from mag.coop import evaluate_scene
from mag.evaluate import evaluate
from mag.inputs.data import PAPER_OBJECTS, data_root, paper_object, paper_robot, paper_task
from mag.inputs.objects import load_object
from mag.inputs.robot import load_robot
from mag.inputs.scene import load_scene
from mag.inputs.task import load_task
from mag.results.evaluation import Evaluation
from mag.views.overlap import links_through_object

FIG8_WEIGHTS = ((0.8, 0.1, 0.1), (0.1, 0.8, 0.1), (0.1, 0.1, 0.8))


def _table(ev: Evaluation, branch: str, top: int = 5) -> list[str]:
    sub = ev.filter(branch=branch, feasible=True)
    order = np.argsort(-sub.MAG, kind="stable")[:top]
    lines = ["| rank | id | rx [m] | ry [m] | C | D | R | MAG |", "|---|---|---|---|---|---|---|---|"]
    for rank, i in enumerate(order, start=1):
        com = " (COM)" if sub.is_com[i] else ""
        lines.append(f"| {rank} | {sub.ids[i]}{com} | {sub.r_p[i, 0]:.4f} | {sub.r_p[i, 1]:.4f} | {sub.C[i]:.4f} | "
                     f"{sub.D[i]:.4f} | {sub.R[i]:.4f} | {sub.MAG[i]:.4f} |")
    return lines


def section5_facts(ev: Evaluation) -> list[dict[str, Any]]:
    """Per branch: COM rank, margin to the runner-up, whether the COM also maximises C, D, R, and the
    best id with kinematic weights."""
    out = []
    for b in plots.branch_names(ev):
        sub = ev.filter(branch=b, feasible=True)
        order = np.argsort(-sub.MAG, kind="stable")
        com = int(np.flatnonzero(sub.is_com)[0])
        kin = sub.reweight("kinematic")
        out.append({
            "object": ev.object_name, "branch": b,
            "com_rank": int(np.flatnonzero(order == com)[0]) + 1,
            "margin": float(sub.MAG[order[0]] - sub.MAG[order[1]]),
            "best_D": int(sub.ids[int(np.argmax(sub.D))]), "best_R": int(sub.ids[int(np.argmax(sub.R))]),
            "com_best_C": bool(sub.is_com[int(np.argmax(sub.C))]),
            "com_best_D": bool(sub.is_com[int(np.argmax(sub.D))]),
            "com_best_R": bool(sub.is_com[int(np.argmax(sub.R))]),
            "kinematic_best": int(kin.ids[int(np.argmax(kin.MAG))]),
            "com_wins_kinematic": bool(kin.is_com[int(np.argmax(kin.MAG))]),
        })
    return out


def section5_text(facts: list[dict[str, Any]]) -> str:
    """The section 5 conclusion, stated from the numbers."""
    n = len(facts)
    first = sum(f["com_rank"] == 1 for f in facts)
    margins = [float(f["margin"]) for f in facts if f["com_rank"] == 1]
    best_d = sum(bool(f["com_best_D"]) for f in facts)
    best_r = sum(bool(f["com_best_R"]) for f in facts)
    kin = sum(bool(f["com_wins_kinematic"]) for f in facts)
    best_c = sum(bool(f["com_best_C"]) for f in facts)
    text = (f"The paper concludes that the COM is the best grasp point. With the default weights the COM ranks "
            f"first in {first} of {n} (object, branch) cases")
    if margins:
        text += f", by a margin of {min(margins):.4f} to {max(margins):.4f}"
    text += (f". It maximises C in {best_c}, D in {best_d} and R in {best_r} of {n} cases (with Lc = 1 m, CN = 1 "
             f"only at the COM). With kinematic weights it still wins in {kin} of {n}. ")
    if first == n and best_c == n and best_d == 0 and best_r == 0:
        text += "Its MAG lead comes from C alone. "
        text += ("So the conclusion holds for MAG, but the paper's argument that the COM is also the best point for "
                 "manipulability and energy does not.")
    return text


def section5_rows(ev: Evaluation) -> list[str]:
    """Section 5 check per branch: COM rank, margin, and where D and R peak instead."""
    return [f"| {f['object']} | {f['branch']} | {f['com_rank']} | {f['margin']:.4f} | {f['best_D']} | {f['best_R']} "
            f"| {f['kinematic_best']} |" for f in section5_facts(ev)]


def cooperative_section(out: Path, written: list[Path], step: Callable[[str], None] | None = None) -> list[str]:
    """Two Table 2 arms carrying the bar (scenes/two_3r_bar.yaml): pair map and both load-sharing models."""
    scene = load_scene(data_root() / "scenes" / "two_3r_bar.yaml")
    lines = ["## Cooperative grasps: two arms carrying the bar", "",
             f"Scene `two_3r_bar`: arms {', '.join(a.name for a in scene.arms)} with bases at "
             + ", ".join(f"{np.round(a.robot.base_in_world.translation[:2], 3).tolist()} m" for a in scene.arms)
             + f"; {len(scene.candidates)} candidates; ordered tuples of distinct candidates with a branch per arm.",
             ""]
    for sharing in ("equal", "min-norm"):
        ev = evaluate_scene(scene, load_sharing=sharing)
        fig = out / f"coop_two_3r_bar_{sharing}_pairs.png"
        plots.save(plots.pair_map(ev), fig)
        written.append(fig)
        if step is not None:
            step(fig.name)
        lines += [f"### Load sharing `{sharing}` (`{fig.name}`)", "",
                  f"![Pair map, load sharing {sharing}]({fig.name})", "",
                  f"{int(ev.feasible.sum())} feasible tuples of {len(ev)}.", "",
                  "| rank | ids | branches | C | D | R | MAG |", "|---|---|---|---|---|---|---|"]
        for rank, i in enumerate(ev.ranking()[:5], start=1):
            ids, branches = ev.label(i)
            lines.append(f"| {rank} | {ids} | {branches} | {ev.C[i]:.4f} | {ev.D[i]:.4f} | {ev.R[i]:.4f} | "
                         f"{ev.MAG[i]:.4f} |")
        lines.append("")
    return lines


def overlap_warning(robot, ev: Evaluation, index: int, obj) -> list[str]:
    """A report warning when links of the drawn arm pass through the object it holds (empty if none)."""

    hits = links_through_object(robot, ev, index, obj)
    if not hits:
        return []
    parts = ", ".join(f"link {j} at {100 * share:.0f}% of the samples" for j, share in hits.items())
    return [f"> **Warning:** in the arm drawing the links pass through the object they hold ({parts}). The paper's "
            "planar model ignores collisions between the arm and the object; treat this grasp as a kinematic "
            "idealisation.", ""]


def _paper_figure(kind: str, robot, ev: Evaluation, obj, best: int):
    """One figure of the paper's section 4 (drawn only when asked, to keep one figure in memory)."""
    if kind == "fig6":
        return plots.grasp_map(ev, obj)
    if kind == "fig7":
        return plots.index_comparison(ev)
    if kind == "fig8":
        return plots.weights_maps(ev, obj, FIG8_WEIGHTS)
    if kind == "time":
        return plots.time_series(ev, best)
    return plots.arm_drawing(robot, ev, best, obj)


def write_paper(out: Path, progress: Callable[..., None] | None = None) -> list[Path]:
    """Regenerate the paper's section 4 figures and ``report.md`` into ``out``; returns the files written.

    ``progress(done, total, stage)`` is called after the evaluation of each object and after each figure.
    """
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot(paper_robot())
    task = load_task(paper_task())
    written: list[Path] = []
    report = ["# The paper's case study, regenerated by mag", "",
              "Planar 3R arm (Table 2), objects of Table 3, the paper's path (docs/method.md); default "
              "weights (0.33, 0.33, 0.34), Lc = 1 m, 101 samples.", ""]
    checks = ["| object | branch | COM rank | margin to 2nd | best D id | best R id | best id, kinematic weights |",
              "|---|---|---|---|---|---|---|"]
    kinds = ("fig6", "fig7", "fig8", "time", "arm")
    steps = len(PAPER_OBJECTS) * (1 + len(kinds)) + 2
    done = 0

    def step(stage: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, steps, stage)

    facts: list[dict[str, Any]] = []
    for name in PAPER_OBJECTS:
        obj = load_object(paper_object(name))
        ev = evaluate(robot, obj, task)
        step(f"{name}: evaluated")
        best = ev.best_index()
        written += _object_files(out, name, robot, ev, obj, best, kinds, step)
        report += _object_section(name, robot, ev, obj, best)
        checks += section5_rows(ev)
        facts += section5_facts(ev)
    report += ["## Section 5 check", "", section5_text(facts), "", *checks, ""]
    report += cooperative_section(out, written, step)
    path = out / "report.md"
    with atomic_text(path) as fh:
        fh.write("\n".join(report))
    written.append(path)
    return written


def _object_files(out: Path, name: str, robot, ev: Evaluation, obj, best: int, kinds: tuple[str, ...],
                  step: Callable[[str], None]) -> list[Path]:
    """One paper object's results CSV and figures (``step`` after each figure); the files written."""
    csv_path = out / f"results_{name}.csv"
    ev.to_csv(csv_path)
    written = [csv_path]
    for kind, suffix in zip(kinds, ("map", "indices", "weights", "best", "best"), strict=True):
        fname = f"{kind}_{name}_{suffix}.png"
        plots.save(_paper_figure(kind, robot, ev, obj, best), out / fname)
        written.append(out / fname)
        step(fname)
    return written


def _object_section(name: str, robot, ev: Evaluation, obj, best: int) -> list[str]:
    """The report section of one paper object: best pair, figures, one subsection per branch, infeasible pairs."""
    report = [f"## {name}", "", f"Results: `results_{name}.csv`. Best pair: candidate {ev.ids[best]}, branch "
              f"{ev.branches[best]}, MAG {ev.MAG[best]:.4f}.", "",
              f"![Fig. 6, {name}: object grasping map](fig6_{name}_map.png)", "",
              f"![Fig. 7, {name}: C, D, R and MAG per candidate](fig7_{name}_indices.png)", "",
              f"![Fig. 8, {name}: maps for three weight sets](fig8_{name}_weights.png)", "",
              f"![{name}: the best pair over time](time_{name}_best.png)", "",
              f"![{name}: the arm holding the object at the best pair](arm_{name}_best.png)", "",
              *overlap_warning(robot, ev, best, obj)]
    for b in plots.branch_names(ev):
        report += _branch_section(name, ev, b)
    bad = ev.filter(feasible=False)
    if len(bad):
        report += ["Infeasible pairs: " + "; ".join(f"id {bad.ids[i]} {bad.branches[i]}: {bad.reasons[i]}"
                                                    for i in range(len(bad))), ""]
    return report


def _branch_section(name: str, ev: Evaluation, b: str) -> list[str]:
    """One branch of one object: its table, the MAG range of Fig. 6 and the bests of Figs. 7 and 8."""
    sub = ev.filter(branch=b, feasible=True)
    i = int(np.argmax(sub.MAG))
    report = [f"### Branch {b}", "", *_table(ev, b), "",
              f"Fig. 6 (`fig6_{name}_map.png`), branch {b}: MAG from {np.min(sub.MAG):.4f} to "
              f"{np.max(sub.MAG):.4f}; best candidate {sub.ids[i]} at ({sub.r_p[i, 0]:.4f}, "
              f"{sub.r_p[i, 1]:.4f}) m.", ""]
    for key in ("C", "D", "R", "MAG"):
        v = getattr(sub, key)
        k = int(np.argmax(v))
        report.append(f"- Fig. 7 (`fig7_{name}_indices.png`), best {key}: id {sub.ids[k]}, {v[k]:.4f}")
    for w in FIG8_WEIGHTS:
        rw = sub.reweight(w)
        k = int(np.argmax(rw.MAG))
        report.append(f"- Fig. 8 (`fig8_{name}_weights.png`), W = {w}: best id {rw.ids[k]} at "
                      f"({rw.r_p[k, 0]:.4f}, {rw.r_p[k, 1]:.4f}) m, MAG {rw.MAG[k]:.4f}")
    report.append("")
    return report
