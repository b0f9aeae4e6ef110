"""The `mag` command line: parse options, call the evaluator, print and write results (no physics here)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Optional

import typer

from mag.candidates import read_candidates_csv
from mag.data import PAPER_OBJECTS, paper_object, paper_robot, paper_task
from mag.evaluate import check_lc, evaluate
from mag.exceptions import MagError, UsageError
from mag.objects import load_object
from mag.results import Evaluation
from mag.robot import RobotOptions, load_robot_by_name_or_path
from mag.scoring import parse_weights
from mag.task import load_task

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Multi-Aspect Grasp (MAG) index: where an arm should grasp an object, and with which IK branch.",
)


class DelayedProgress:
    """A rich progress bar on stderr that appears only after ``delay`` seconds, on a terminal, unless quiet."""

    def __init__(self, label: str, quiet: bool = False, delay: float = 1.0) -> None:
        """Prepare (nothing is drawn yet)."""
        import time

        self.enabled = not quiet and sys.stderr.isatty()
        self.label = label
        self.delay = delay
        self.start = time.monotonic()
        self.bar: Any = None
        self.task: Any = None

    def __call__(self, done: int, total: int) -> None:
        """Report progress; starts the bar once the delay has passed."""
        import time

        if not self.enabled:
            return
        if self.bar is None:
            if time.monotonic() - self.start < self.delay:
                return
            from rich.console import Console
            from rich.progress import Progress

            self.bar = Progress(console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total)
        self.bar.update(self.task, completed=done, total=total)

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _fail(exc: MagError) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(exc.exit_code)


def format_ranking(ev: Evaluation, top: int = 10) -> str:
    """The ranking as a text table, best first; the COM row is marked."""
    ranked = ev.ranking()
    shown = ranked if top <= 0 else ranked[:top]
    w = ev.weights
    lines = [
        f"{ev.object_name} on {ev.robot}, task {ev.task}: weights (W1, W2, W3) = ({w.w1:g}, {w.w2:g}, {w.w3:g}), "
        f"Lc = {ev.lc if isinstance(ev.lc, str) else f'{ev.lc:g} m'}",
        f"{'rank':>4} {'id':>4} {'rx [m]':>9} {'ry [m]':>9} {'rz [m]':>7} {'branch':<10} "
        f"{'C':>7} {'D':>7} {'R':>7} {'MAG':>7} {'tau/eff':>7}",
    ]
    rank_of = {int(i): r + 1 for r, i in enumerate(ranked)}

    def line(i: int) -> str:
        mark = "  <- COM" if ev.is_com[i] else ""
        if ev.saturated[i]:
            mark += "  SATURATED"
        return (f"{rank_of[int(i)]:>4} {ev.ids[i]:>4} {ev.r_p[i, 0]:>9.4f} {ev.r_p[i, 1]:>9.4f} {ev.r_p[i, 2]:>7.3f} "
                f"{ev.branches[i]:<10} {ev.C[i]:>7.4f} {ev.D[i]:>7.4f} {ev.R[i]:>7.4f} {ev.MAG[i]:>7.4f} "
                f"{ev.max_tau_ratio[i]:>7.3f}{mark}")

    lines += [line(i) for i in shown]
    hidden_com = [i for i in ranked if ev.is_com[i] and i not in set(shown.tolist())]
    if hidden_com:
        lines.append("   ...")
        lines += [line(i) for i in hidden_com]
    n_bad = int((~ev.feasible).sum())
    n_sat = int((ev.saturated & ev.feasible).sum())
    lines.append(f"{len(ranked)} feasible pairs of {len(ev)} ({n_sat} saturated); {n_bad} infeasible "
                 "(reasons in --out)")
    return "\n".join(lines)


def _floats(text: str | None, sizes: tuple[int, ...], option: str, unit: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in sizes:
        from mag.exceptions import UsageError

        raise UsageError(f"got {text!r}; expected {' or '.join(str(n) for n in sizes)} comma-separated numbers "
                         f"({unit})", field=option)
    return values


def robot_options(ee_frame: str | None, tcp: str | None, base: str | None, lock: list[str] | None,
                  armature: str | None) -> RobotOptions:
    """RobotOptions from the CLI strings (None where not given)."""
    from mag.exceptions import UsageError

    tcp_v = _floats(tcp, (3, 6), "--tcp", "x,y,z [m][,roll,pitch,yaw [rad]]")
    base_v = _floats(base, (3, 6), "--base", "x,y,z [m][,roll,pitch,yaw [rad]]")
    arm_v = _floats(armature, tuple(range(1, 64)), "--armature", "kg m^2, one or one per joint")
    locked = None
    if lock:
        locked = {}
        for item in lock:
            name, sep, value = item.partition("=")
            try:
                locked[name.strip()] = float(value)
            except ValueError:
                raise UsageError(f"got {item!r}; expected JOINT=VALUE (rad or m)", field="--lock") from None
            if not sep:
                raise UsageError(f"got {item!r}; expected JOINT=VALUE (rad or m)", field="--lock")
    return RobotOptions(
        ee_frame=ee_frame,
        tcp_xyz=tcp_v[:3] if tcp_v else None,  # type: ignore[arg-type]
        tcp_rpy=(tcp_v[3:] if len(tcp_v) == 6 else (0.0, 0.0, 0.0)) if tcp_v else None,  # type: ignore[arg-type]
        base_xyz=base_v[:3] if base_v else None,  # type: ignore[arg-type]
        base_rpy=(base_v[3:] if len(base_v) == 6 else (0.0, 0.0, 0.0)) if base_v else None,  # type: ignore[arg-type]
        armature=(arm_v[0] if len(arm_v) == 1 else arm_v) if arm_v else None,
        locked_joints=locked,
    )


def _out_path(out: Path, name: str, several: bool) -> Path:
    return out.with_name(f"{out.stem}_{name}{out.suffix}") if several else out


@app.command("evaluate")
def evaluate_cmd(
    robot: Optional[str] = typer.Option(
        None, "--robot", help="Robot URDF path (its sidecar <stem>.yaml is read when present) or a name: "
        "planar_3r, panda, ur3, ur5, ur10, xarm7, kinova, z1, ... (see `mag robots`). "
        "Default: the paper's planar 3R arm, robots/planar_3r.urdf."),
    object_: Optional[list[str]] = typer.Option(
        None, "--object", help="Object YAML (mass [kg], inertia [kg m^2] about the COM, outline [m]); "
        "repeatable. Default: the paper's three objects (l_shape, rectangle, bar)."),
    task: Optional[str] = typer.Option(
        None, "--task", help="Task YAML: COM start/end pose [m, deg], duration T [s], samples K, gravity "
        "[m/s^2]. Default: the paper's line, tasks/paper_line.yaml."),
    weights: str = typer.Option(
        "default", "--weights", help="Weights (W1 on C, W2 on D, W3 on R), non-negative, summing to 1: "
        "default (0.33,0.33,0.34), static, kinematic, dynamic, or W1,W2,W3."),
    lc: str = typer.Option(
        "1.0", "--lc", help="Characteristic length Lc [m] dividing the grasp matrix's moment arms, or 'unit' "
        "(Lc = |r_p| per candidate, eq. 5/6; jumps at the COM). Default 1.0 m, the paper's raw G."),
    candidates: Optional[Path] = typer.Option(
        None, "--candidates", help="CSV of grasp points with header rx,ry or rx,ry,rz [m, object frame]. "
        "Default: a grid at <= 0.1 m pitch over the outline, plus the COM."),
    out: Optional[Path] = typer.Option(
        None, "--out", help="Write results CSV: id,rx,ry,rz [m],branch,feasible,reason,C,D,R,MAG, then "
        "max_tau_ratio,max_qd_ratio,saturated and the grasp quaternion. With several objects, one file per "
        "object: <stem>_<object>.csv."),
    trace: Optional[Path] = typer.Option(
        None, "--trace", help="Write per-sample CSV: t [s], q [rad], qd [rad/s], qdd [rad/s^2], tau [N m], CN, "
        "D, P [W] per candidate and branch."),
    top: int = typer.Option(10, "--top", help="Rows of the ranking to print (0: all)."),
    ee_frame: Optional[str] = typer.Option(None, "--ee-frame", help="Tool frame name (overrides the sidecar)."),
    tcp: Optional[str] = typer.Option(None, "--tcp", help="TCP offset in the tool frame: x,y,z [m][,roll,pitch,yaw "
                                      "[rad]]."),
    base: Optional[str] = typer.Option(None, "--base", help="Base pose in the world: x,y,z [m][,roll,pitch,yaw "
                                       "[rad]]."),
    lock: Optional[list[str]] = typer.Option(None, "--lock", help="Lock a joint: JOINT=VALUE [rad or m]; repeatable. "
                                             "Joints off the chain to the tool frame are locked at 0 by default."),
    armature: Optional[str] = typer.Option(None, "--armature", help="Reflected rotor inertia [kg m^2]: one value "
                                           "or one per joint."),
    reject_saturated: bool = typer.Option(False, "--reject-saturated", help="Make pairs whose peak |tau| or |qd| "
                                          "exceeds the URDF effort [N m] or velocity [rad/s] limit infeasible."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the object grasping map (PNG or SVG; planar "
                                        "objects). With several objects: <stem>_<object>.png. With --scene: the "
                                        "pair map of a two-arm scene."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    scene: Optional[str] = typer.Option(None, "--scene", help="Scene YAML: several arms (robot, base pose [m, rad]) "
                                        "holding one object along one task. Ranks tuples of grasps, one per arm."),
    load_sharing: Optional[str] = typer.Option(None, "--load-sharing", help="With --scene: equal (each arm carries "
                                               "1/n of the object) or min-norm (object wrench by G^+)."),
    min_distance: Optional[float] = typer.Option(None, "--min-distance", help="With --scene: minimum distance "
                                                 "between grasp points [m]."),
    max_tuples: Optional[int] = typer.Option(None, "--max-tuples", help="With --scene: keep the best N feasible "
                                             "tuples in the output (all are scored)."),
    prefilter: Optional[bool] = typer.Option(None, "--prefilter/--no-prefilter", help="With --scene: drop each "
                                             "arm's infeasible pairs before forming tuples (reported)."),
) -> None:
    """Rank grasp candidates and IK branches by the MAG index along a task.

    With no options, evaluates the paper's case study: the planar 3R arm (Table 2) carrying each
    of the three objects (Table 3) along the paper's path.
    """
    if scene is not None:
        if robot or object_ or task or candidates:
            _fail(UsageError("--scene names the robots, object, task and candidates; expected no --robot, "
                             "--object, --task or --candidates with it", field="--scene"))
        _evaluate_scene(scene, weights if weights != "default" else None, load_sharing, min_distance, max_tuples,
                        prefilter, out, trace, plot, top, quiet)
        return
    try:
        w = parse_weights(weights)
        lc_value = check_lc(lc)
        opts = robot_options(ee_frame, tcp, base, lock, armature)
        robot_model = load_robot_by_name_or_path(robot if robot else paper_robot(), opts)
        task_model = load_task(task if task else paper_task())
        paths = list(object_) if object_ else [paper_object(n) for n in PAPER_OBJECTS]
        objects = [load_object(p) for p in paths]
        cands = read_candidates_csv(candidates) if candidates is not None else None
        several = len(objects) > 1
        for obj in objects:
            bar = DelayedProgress(f"{obj.name}: IK", quiet)
            try:
                ev = evaluate(robot_model, obj, task_model, candidates=cands, weights=w, lc=lc_value,
                              reject_saturated=reject_saturated, progress=bar)
            finally:
                bar.close()
            typer.echo(format_ranking(ev, top))
            if plot is not None:
                from mag import plots

                target = _out_path(plot, obj.name, several)
                plots.save(plots.grasp_map(ev, obj), target)
                typer.echo(f"wrote {target}")
            if out is not None:
                target = _out_path(out, obj.name, several)
                ev.to_csv(target)
                typer.echo(f"wrote {target}")
            if trace is not None:
                target = _out_path(trace, obj.name, several)
                ev.trace_to_csv(target)
                typer.echo(f"wrote {target}")
            typer.echo("")
    except MagError as exc:
        _fail(exc)


def format_coop_ranking(ev, top: int = 10) -> str:
    """The cooperative ranking as a text table, best first."""
    ranked = ev.ranking()
    shown = ranked if top <= 0 else ranked[:top]
    w = ev.weights
    lines = [f"scene {ev.scene}: arms {', '.join(ev.arm_names)}; load sharing {ev.load_sharing.value}; weights "
             f"({w.w1:g}, {w.w2:g}, {w.w3:g})"]
    width = max(8, max((len(ev.label(i)[0]) for i in shown), default=8))
    bwidth = max(10, max((len(ev.label(i)[1]) for i in shown), default=10))
    lines.append(f"{'rank':>4} {'ids':<{width}} {'branches':<{bwidth}} {'C':>7} {'D':>7} {'R':>7} {'MAG':>7}")
    for rank, i in enumerate(shown, start=1):
        ids, branches = ev.label(i)
        lines.append(f"{rank:>4} {ids:<{width}} {branches:<{bwidth}} {ev.C[i]:>7.4f} {ev.D[i]:>7.4f} "
                     f"{ev.R[i]:>7.4f} {ev.MAG[i]:>7.4f}")
    lines.append(f"{len(ranked)} feasible tuples of {len(ev)} listed")
    lines += [f"note: {n}" for n in ev.notes]
    return "\n".join(lines)


def _evaluate_scene(path: str, weights: str | None, load_sharing: str | None, min_distance: float | None,
                    max_tuples: int | None, prefilter: bool | None, out: Path | None, trace: Path | None,
                    plot: Path | None, top: int, quiet: bool) -> None:
    from mag.coop import evaluate_scene
    from mag.scene import LoadSharing, load_scene

    try:
        if load_sharing is not None and load_sharing not in {m.value for m in LoadSharing}:
            raise UsageError(f"got {load_sharing!r}; expected equal or min-norm", field="--load-sharing")
        sc = load_scene(path)
        bar = DelayedProgress(f"{sc.name}: arms", quiet)
        try:
            ev = evaluate_scene(sc, weights=weights, load_sharing=load_sharing, min_distance=min_distance,
                                max_tuples=max_tuples, prefilter=prefilter, progress=bar)
        finally:
            bar.close()
        typer.echo(format_coop_ranking(ev, top))
        if out is not None:
            ev.to_csv(out)
            typer.echo(f"wrote {out}")
        if trace is not None:
            ev.trace_to_csv(trace)
            typer.echo(f"wrote {trace}")
        if plot is not None:
            from mag import plots

            plots.save(plots.pair_map(ev), plot)
            typer.echo(f"wrote {plot}")
    except MagError as exc:
        _fail(exc)


@app.command("map")
def map_cmd(
    out: Path = typer.Option(..., "--out", help="Image file to write: .png or .svg."),
    robot: Optional[str] = typer.Option(None, "--robot", help="Robot URDF path or name (default: the paper's 3R)."),
    object_: str = typer.Option("rectangle", "--object", help="Object YAML or a paper object name "
                                "(l_shape, rectangle, bar)."),
    task: Optional[str] = typer.Option(None, "--task", help="Task YAML (default: the paper's line)."),
    weights: str = typer.Option("default", "--weights", help="default, static, kinematic, dynamic or W1,W2,W3."),
    lc: str = typer.Option("1.0", "--lc", help="Characteristic length Lc [m] or 'unit'."),
    kind: str = typer.Option("mag", "--kind", help="mag (Fig. 6), indices (Fig. 7), weights (Fig. 8), time "
                             "(best pair over time) or arm (stick drawing of the best pair)."),
    branch: Optional[str] = typer.Option(None, "--branch", help="Only this IK branch (default: one panel each)."),
    ids: bool = typer.Option(False, "--ids", help="Write candidate ids on the map."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Draw a figure of an evaluation: grasp map, index comparison, weights maps, time series or arm."""
    from mag import plots

    kinds = ("mag", "indices", "weights", "time", "arm")
    try:
        if kind not in kinds:
            from mag.exceptions import UsageError

            raise UsageError(f"got {kind!r}; expected one of {', '.join(kinds)}", field="--kind")
        robot_model = load_robot_by_name_or_path(robot if robot else paper_robot())
        obj_path = paper_object(object_) if object_ in PAPER_OBJECTS else object_
        obj = load_object(obj_path)
        task_model = load_task(task if task else paper_task())
        bar = DelayedProgress(f"{obj.name}: IK", quiet)
        try:
            ev = evaluate(robot_model, obj, task_model, weights=parse_weights(weights), lc=check_lc(lc),
                          progress=bar)
        finally:
            bar.close()
        if branch is not None:
            if branch not in set(ev.branches.tolist()):
                from mag.exceptions import UsageError

                raise UsageError(f"got {branch!r}; expected one of {', '.join(plots.branch_names(ev))}",
                                 field="--branch")
            ev = ev.filter(branch=branch)
        best = ev.best()
        figure = {
            "mag": lambda: plots.grasp_map(ev, obj, show_ids=ids),
            "indices": lambda: plots.index_comparison(ev),
            "weights": lambda: plots.weights_maps(ev, obj),
            "time": lambda: plots.time_series(ev, best),
            "arm": lambda: plots.arm_drawing(robot_model, ev, best, obj),
        }[kind]()
        plots.save(figure, out)
        typer.echo(f"wrote {out}")
    except MagError as exc:
        _fail(exc)


@app.command("paper")
def paper_cmd(
    out: Path = typer.Option(Path("paper_figures"), "--out", help="Directory for the figures and report.md."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Regenerate every figure of the paper's section 4 for the three objects, and a Markdown report."""
    from mag.report import write_paper

    bar = DelayedProgress("paper figures", quiet)
    try:
        files = write_paper(out, progress=bar)
    except MagError as exc:
        _fail(exc)
    finally:
        bar.close()
    for f in files:
        typer.echo(f"wrote {f}")


@app.command("inspect")
def inspect_cmd(
    robot: str = typer.Argument(..., help="Robot URDF path or name (see `mag robots`)."),
    ee_frame: Optional[str] = typer.Option(None, "--ee-frame", help="Tool frame name (overrides the sidecar)."),
) -> None:
    """Joints, frames, the chain to the EE frame, mass, DoF and warnings of a robot."""
    from mag.inspect import inspect_robot

    try:
        typer.echo(inspect_robot(robot, RobotOptions(ee_frame=ee_frame)))
    except MagError as exc:
        _fail(exc)


@app.command("robots")
def robots_cmd() -> None:
    """List the robots known by name (mag's own and example-robot-data's fixed-base arms)."""
    from mag.robot_library import NAMED_ROBOTS

    for entry in NAMED_ROBOTS.values():
        where = "mag" if entry.bundled else "example-robot-data"
        typer.echo(f"{entry.name:<16} tool frame {entry.ee_frame:<24} ({where}: {entry.relative})")


@app.command("sweep")
def sweep_cmd(
    sweep_file: Optional[Path] = typer.Argument(None, help="Sweep YAML: lists of robots, objects, tasks, weights, "
                                                "bases [m, rad] and lc [m], and their product or a list of "
                                                "combinations (see the README)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output directory: results/<job_id>.parquet per job and "
                                       "the index sweep.parquet. Finished jobs found there are skipped."),
    jobs: Optional[int] = typer.Option(None, "--jobs", help="Worker processes (default: one per core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (tcp://HOST:8786), or "
                                            "'local' for a LocalCluster of --jobs workers on 127.0.0.1."),
    summary: Optional[Path] = typer.Option(None, "--summary", help="Print the best combination per object and a "
                                           "table of the jobs of a finished (or interrupted) sweep DIR."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run again the jobs recorded as failed."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar or job log."),
) -> None:
    """Evaluate many robots x objects x tasks x weights x bases, resumably, on all cores or a Dask cluster."""
    from mag.sweep import run_sweep
    from mag.sweep_report import make_progress
    from mag.sweep_report import summary as sweep_summary

    try:
        if summary is not None:
            if sweep_file is not None or out is not None:
                raise UsageError("--summary DIR reads a finished sweep; expected no SWEEP.yaml or --out with it",
                                 field="--summary")
            typer.echo(sweep_summary(summary))
            return
        if sweep_file is None or out is None:
            raise UsageError("expected SWEEP.yaml --out DIR (or --summary DIR)", field="sweep")
        run = run_sweep(sweep_file, out, jobs=jobs, scheduler=scheduler, retry_failed=retry_failed,
                        progress=make_progress(quiet))
    except MagError as exc:
        _fail(exc)
    except KeyboardInterrupt:
        typer.echo("interrupted before the jobs started", err=True)
        raise typer.Exit(130) from None
    typer.echo(f"{run.total} jobs: {run.done} done, {run.failed} failed, {run.skipped} skipped, {run.pending} "
               f"pending; index {run.index}")
    if run.interrupted:
        typer.echo("interrupted: the finished jobs are on disk; run the same command again to finish", err=True)
        raise typer.Exit(130)
    if run.failed:
        raise typer.Exit(1)


@app.command("version")
def version_cmd() -> None:
    """Print the mag version."""
    from mag import __version__

    typer.echo(__version__)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
