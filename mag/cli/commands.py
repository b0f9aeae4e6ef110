"""The `mag` command line: parse options, call the evaluator, print and write results (no physics here)."""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional

import numpy as np
import typer
from numpy.typing import NDArray
from rich.console import Console
from rich.progress import Progress

import mag.cli.guard as guard
from mag import __version__
from mag._atomic import Interrupted, atomic_path, atomic_text
from mag.allocator import tune_allocator
from mag.budget import parse_size
from mag.cli.inspect import inspect_robot
from mag.coop import evaluate_scene
from mag.evaluate import check_lc, check_length, evaluate
from mag.exceptions import MagError, UsageError
from mag.inputs._yaml import load_yaml_mapping
from mag.inputs.candidates import Candidate, read_candidate_points_or_poses
from mag.inputs.data import PAPER_OBJECTS, data_root, paper_object, paper_robot, paper_task
from mag.inputs.environment import Obstacle, besides_the_task
from mag.inputs.objects import GraspObject, load_object
from mag.inputs.pose import parse_pose_option
from mag.inputs.robot import IKKind, Robot, RobotOptions, load_robot_by_name_or_path
from mag.inputs.robot_library import NAMED_ROBOTS
from mag.inputs.scene import LoadSharing, load_scene
from mag.inputs.task import Task, TaskSpace, load_task
from mag.inputs.weights import Weights, parse_weights
from mag.options import check_effects
from mag.physics.start_state import check_q_start
from mag.reasons import ReasonKind
from mag.results.evaluation import OUTPUT_FORMATS, Evaluation
from mag.scoring.indices import LcOption
from mag.scoring.measures import MEASURES

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from mag.views.viewer import GraspView

app = typer.Typer(
    add_completion=True,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    rich_markup_mode="markdown",
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Multi-Aspect Grasp (MAG) index: where an arm should grasp an object, and with which IK branch.",
)

# Help panels of `mag evaluate`.
PANEL_INPUTS = "Inputs"
PANEL_TASK = "Task"
PANEL_SCORING = "Scoring"
PANEL_PERFORMANCE = "Performance"
PANEL_OUTPUTS = "Outputs"
PANEL_ROBOT = "Robot overrides"
PANEL_SCENE = "Several arms (--scene)"
FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mag {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", metavar="", callback=_version, is_eager=True,
                                 help="Print the mag version and exit."),
) -> None:
    """Multi-Aspect Grasp (MAG) index: where an arm should grasp an object, and with which IK branch."""


class DelayedProgress:
    """A rich progress bar on stderr that appears only after ``delay`` seconds, on a terminal, unless quiet."""

    def __init__(self, label: str, quiet: bool = False, delay: float = 1.0, stages: tuple[str, str] | None = None
                 ) -> None:
        """Prepare (nothing is drawn yet). ``stages``: the stage named while progress runs and the one
        named once it is complete (for the evaluator: IK, then physics and scoring)."""
        self.enabled = not quiet and sys.stderr.isatty()
        self.label = label
        self.stages = stages
        self.delay = delay
        self.start = time.monotonic()
        self.bar: Any = None
        self.task: Any = None

    def describe(self, done: int, total: int, stage: str | None = None) -> str:
        """The bar's text: label and the stage it is in."""
        if stage is None and self.stages is not None:
            stage = self.stages[1] if done >= total else self.stages[0]
        return f"{self.label}: {stage}" if stage else self.label

    def __call__(self, done: int, total: int, stage: str | None = None) -> None:
        """Report progress (and the stage it is in); starts the bar once the delay has passed."""
        if not self.enabled:
            return
        if self.bar is None:
            if time.monotonic() - self.start < self.delay:
                return
            self.bar = Progress(console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.describe(done, total, stage), total=total)
        self.bar.update(self.task, completed=done, total=total, description=self.describe(done, total, stage))

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _fail(exc: MagError) -> None:
    typer.echo("error: " + guard.error_text(exc), err=True)
    raise typer.Exit(exc.exit_code)


def format_ranking(ev: Evaluation, top: int = 10, by: str = "MAG", notes: list[str] | None = None) -> str:
    """The ranking as a text table, best first (``by``: see :meth:`Evaluation.ranking_indices`), with each pair's
    peak torque and joint speed over their URDF limits (``tau/eff``, ``qd/lim``: above 1, ``SATURATED``); the COM
    row is marked; a ``dq0`` column [rad, m] when a ``q_start`` was given; ``notes`` (default: the
    evaluation's) as ``note:`` lines at the end."""
    ranked = ev.ranking_indices(by=by)
    dist = ev.start_distances()
    with_start = bool(np.isfinite(dist).any())
    by_measure = by not in ("MAG", "start_distance")
    value = ev.measure(by) if by_measure else None
    shown = ranked if top <= 0 else ranked[:top]
    w = ev.weights
    lines = [
        f"{ev.object_name} on {ev.robot}, task {ev.task}: weights (W1, W2, W3) = ({w.w1:g}, {w.w2:g}, {w.w3:g}), "
        f"Lc = {ev.lc if isinstance(ev.lc, str) else f'{ev.lc:g} m'}",
        f"{'rank':>4} {'id':>4} {'rx [m]':>9} {'ry [m]':>9} {'rz [m]':>7} {'branch':<10} "
        f"{'C':>7} {'D':>7} {'R':>7} {'MAG':>7} {'tau/eff':>7} {'qd/lim':>6}" + (f" {'dq0':>7}" if with_start else "")
        + (f" {by:>10}" if by_measure else ""),
    ]
    rank_of = {int(i): r + 1 for r, i in enumerate(ranked)}

    def line(i: int) -> str:
        mark = "  <- COM" if ev.is_com[i] else ""
        if ev.saturated[i]:
            mark += "  SATURATED"
        return (f"{rank_of[int(i)]:>4} {ev.ids[i]:>4} {ev.r_p[i, 0]:>9.4f} {ev.r_p[i, 1]:>9.4f} {ev.r_p[i, 2]:>7.3f} "
                f"{ev.branches[i]:<10} {ev.C[i]:>7.4f} {ev.D[i]:>7.4f} {ev.R[i]:>7.4f} {ev.MAG[i]:>7.4f} "
                f"{ev.max_tau_ratio[i]:>7.3f} {ev.max_qd_ratio[i]:>6.3f}" + (f" {dist[i]:>7.3f}" if with_start else "")
                + (f" {value[i]:>10.4g}" if value is not None else "") + mark)

    lines += [line(i) for i in shown]
    hidden_com = [i for i in ranked if ev.is_com[i] and i not in set(shown.tolist())]
    if hidden_com:
        lines.append("   ...")
        lines += [line(i) for i in hidden_com]
    n_bad = int((~ev.feasible).sum())
    n_sat = int((ev.saturated & ev.feasible).sum())
    reasons = ev.reasons.astype(str)
    n_rejected = int((ev.saturated & ~ev.feasible & np.char.startswith(reasons, "saturated")).sum())
    n_farther = int((~ev.feasible & np.char.startswith(reasons, ReasonKind.NOT_NEAREST.value)).sum())
    rejected = (f", {n_rejected} of them saturated" if n_rejected else "") + \
        (f", {n_farther} of them not the branch nearest q_start" if n_farther else "")
    lines.append(f"{len(ranked)} feasible pairs of {len(ev)} ({n_sat} saturated); {n_bad} infeasible{rejected}"
                 + (" (--out lists their reasons)" if n_bad else ""))
    lines += [f"note: {n}" for n in (ev.notes if notes is None else notes)]
    return "\n".join(lines)


def _floats(text: str | None, sizes: tuple[int, ...], option: str, unit: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in sizes or not all(math.isfinite(v) for v in values):
        counts = (f"{sizes[0]} to {sizes[-1]}" if len(sizes) > 2 and sizes == tuple(range(sizes[0], sizes[-1] + 1))
                  else " or ".join(str(n) for n in sizes))
        raise UsageError(f"got {text!r}; expected {counts} comma-separated finite numbers ({unit})", field=option)
    return values


def robot_options(ee_frame: str | None, tcp: str | None, base: str | None, lock: list[str] | None,
                  armature: str | None, ik: str | None = None) -> RobotOptions:
    """RobotOptions from the CLI strings (None where not given)."""
    arm_v = _floats(armature, tuple(range(1, 65)), "--armature", "kg m^2, one or one per joint")
    kinds = [kind.value for kind in IKKind]
    if ik is not None and ik not in kinds:
        raise UsageError(f"got {ik!r}; expected one of {', '.join(kinds)}", field="--ik")
    locked = None
    if lock:
        locked = {}
        for item in lock:
            name, sep, value = item.partition("=")
            try:
                locked[name.strip()] = float(value)
            except ValueError:
                raise UsageError(f"got {item!r}; expected JOINT=VALUE (rad or m)", field="--lock") from None
            if not sep or not math.isfinite(locked[name.strip()]):
                raise UsageError(f"got {item!r}; expected JOINT=VALUE (rad or m)", field="--lock")
    try:
        return RobotOptions(
            ee_frame=ee_frame,
            tcp=parse_pose_option(tcp, "--tcp"),
            base=parse_pose_option(base, "--base"),
            armature=(arm_v[0] if len(arm_v) == 1 else arm_v) if arm_v else None,
            locked_joints=locked,
            ik=None if ik is None else IKKind(ik),
        )
    except UsageError as exc:  # RobotOptions names its own fields: here they are the options
        if exc.field in ("armature", "ee_frame", "locked_joints"):
            option = {"armature": "--armature", "ee_frame": "--ee-frame", "locked_joints": "--lock"}[exc.field]
            raise UsageError(exc.detail, field=option) from None
        raise


TABLE_SUFFIXES = (".csv", ".txt", ".json", ".parquet", ".pq")
"""Suffixes ``--out`` writes (CSV for .csv, .txt and none; :data:`mag.results.evaluation.OUTPUT_FORMATS`): another
(``r.xlsx``) would be CSV under a name that promises a format it is not."""

TRACE_SUFFIXES = (".csv", ".txt")
"""Suffixes ``--trace`` writes (CSV; none is CSV too)."""


def check_output(path: Path | None, option: str, suffixes: tuple[str, ...] | None = None, csv: bool = False) -> None:
    """Refuse an output path before any computation: its directory must exist, its suffix be known; ``csv``: a
    table or trace of ``mag evaluate``, which may also have no suffix (CSV) or be ``-`` (standard output)."""
    if path is None or (csv and str(path) == "-"):
        return
    if csv and path.suffix == "":
        suffixes = None
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise UsageError(f"got {path.name!r}; expected a {', '.join(suffixes[:-1])} or {suffixes[-1]} file"
                         if len(suffixes) > 1 else f"got {path.name!r}; expected a {suffixes[0]} file", field=option)
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise UsageError(f"{str(parent)!r} is not a directory; expected a path inside a directory", field=option)
    if not parent.is_dir():
        raise UsageError(f"directory {str(parent)!r} does not exist; expected an existing directory", field=option)


def spatial_tasks() -> list[str]:
    """Bundled tasks whose ``space`` is spatial, as ``tasks/NAME.yaml``."""
    out = []
    for f in sorted((data_root() / "tasks").glob("*.yaml")):
        try:
            if load_yaml_mapping(f).get("space") == "spatial":
                out.append(f"tasks/{f.name}")
        except MagError:
            continue
    return out


def _require_task_for_spatial(robot_model, task: str | None) -> None:
    """A spatial arm has no default task (the paper's line is planar): ask for one by name."""
    if task is None and robot_model.task_space is TaskSpace.SPATIAL:
        raise UsageError(f"{robot_model.name} is a spatial arm and the default task (the paper's line) is planar; "
                         f"expected --task with a spatial task, e.g. {', '.join(spatial_tasks())}", field="--task")


def _evaluation_bar(name: str, quiet: bool) -> DelayedProgress:
    return DelayedProgress(name, quiet, stages=("IK", "physics and scoring"))


# Options of `mag evaluate`, defined here so that the command's signature reads one line per option.
EV_ROBOT = typer.Option(
    None, "--robot", metavar="PATH|NAME", rich_help_panel=PANEL_INPUTS,
    help="Robot URDF path (its sidecar STEM.yaml is read when present) or a name: "
    "planar_3r, panda, ur3, ur5, ur10, xarm7, kinova, z1, ... (see `mag robots`). "
    "Default: the paper's planar 3R arm, robots/planar_3r.urdf.")
EV_OBJECT = typer.Option(
    None, "--object", metavar="PATH", rich_help_panel=PANEL_INPUTS,
    help="Object YAML (mass [kg], inertia [kg m^2] about the COM, outline [m] or a solid shape); "
    "repeatable. Default: the paper's three objects (l_shape, rectangle, bar).")
EV_CANDIDATES = typer.Option(
    None, "--candidates", metavar="PATH", rich_help_panel=PANEL_INPUTS,
    help="CSV of grasp points with header rx,ry or rx,ry,rz [m, object frame]; rx,ry,rz optionally followed by "
    "the grasp orientation in the object frame: qx,qy,qz,qw (unit quaternion) or roll,pitch,yaw [rad]. "
    "Default: a grid at <= 0.1 m pitch over the outline, plus the COM (surface cells for solids).")
EV_TASK = typer.Option(
    None, "--task", metavar="PATH", rich_help_panel=PANEL_TASK,
    help="Task of the object COM: a line YAML (start/end pose [m, deg], duration T [s], samples K), a "
    "waypoints YAML (t [s], position [m], rpy_deg or quaternion per waypoint), both with gravity [m/s^2], or "
    "a trajectory CSV (t,x,y,z,qx,qy,qz,qw [s, m], optionally then vx,vy,vz,wx,wy,wz and "
    "ax,ay,az,alphax,alphay,alphaz) or NPZ. "
    "Default for planar arms: the paper's line, tasks/paper_line.yaml; spatial arms need one.")
EV_WEIGHTS = typer.Option(
    None, "--weights", metavar="NAME|W1,W2,W3", rich_help_panel=PANEL_SCORING,
    help="Weights (W1 on C, W2 on D, W3 on R), non-negative, summing to 1: "
    "default (0.33,0.33,0.34), static, kinematic, dynamic, or W1,W2,W3. With --scene: overrides the "
    "scene's weights. Default: default (or the scene's).")
EV_LC = typer.Option(
    None, "--lc", metavar="M|unit", rich_help_panel=PANEL_SCORING,
    help="Characteristic length Lc [m] dividing the grasp matrix's moment arms, or 'unit' "
    "(Lc = |r_p| per candidate, eq. 5/6; jumps at the COM). Default 1.0 m, the paper's raw G.")
EV_Q_START = typer.Option(None, "--q-start", metavar="Q1,Q2,...", rich_help_panel=PANEL_ROBOT,
                          help="The arm's current joint state [rad, m], one value per joint in the order "
                          "`mag inspect` lists: each pair's start distance is reported (console column dq0, "
                          "CSV column start_distance).")
EV_NEAREST_BRANCH = typer.Option(False, "--nearest-branch", metavar="", rich_help_panel=PANEL_ROBOT,
                                 help="With --q-start: keep per candidate only the branch that starts nearest it.")
EV_ENVIRONMENT = typer.Option(None, "--environment", metavar="PATH", rich_help_panel=PANEL_INPUTS,
                              help="Environment YAML: obstacles (box, cylinder, sphere, plane, mesh; name and pose "
                              "[m, rad], world frame) the arm must not touch, besides the task's environment:.")
EV_COLLISIONS = typer.Option(True, "--collisions/--no-collisions", metavar="", rich_help_panel=PANEL_SCORING,
                             help="Check each path against the arm itself, the held object and the obstacles "
                             "(arms with collision geometry in their URDF).")
EV_ROLLS = typer.Option(None, "--rolls", metavar="N", rich_help_panel=PANEL_SCORING,
                        help="Default candidates on solids: N turns about the approach axis per surface point "
                        "(every 360/N deg; default 4 for an arm with an opening gripper, else 1).")
EV_APPROACH = typer.Option(None, "--approach", metavar="M", rich_help_panel=PANEL_SCORING,
                           help="Pre-grasp distance [m] (e.g. 0.10): the arm reaches the pose this far back along "
                           "the tool's approach axis on the same branch and the straight approach with the fingers "
                           "open is collision-free (reason: approach).")
EV_MIN_CLEARANCE = typer.Option(None, "--min-clearance", metavar="M", rich_help_panel=PANEL_SCORING,
                                help="Least distance [m] a feasible path keeps to the obstacles, the mount plane and "
                                "the arm itself, arm and held object alike (reason: clearance); the CSV's clearance "
                                "column has each pair's.")
EV_MEASURES = typer.Option(False, "--measures", metavar="", rich_help_panel=PANEL_SCORING,
                           help="Also compute the manipulability measures beside MAG (their time averages and "
                           "minima in --out, per sample in --trace; --rank-by a measure turns them on). Their "
                           "kernels compile on first use: about 25 s once after installation.")
EV_RANK_BY = typer.Option("mag", "--rank-by", metavar="mag|start-distance|MEASURE", rich_help_panel=PANEL_SCORING,
                          help="Order of the printed ranking: highest MAG first, (with --q-start) nearest "
                          "the current joint state first, or highest time average of a manipulability measure "
                          "first (yoshikawa, inv-condition, min-singular, force-volume, asada, dynamic, "
                          "dynamic-gravity, the last three also -fused; a -min suffix: its minimum over the path).")
EV_REJECT_SATURATED = typer.Option(
    False, "--reject-saturated", metavar="", rich_help_panel=PANEL_SCORING,
    help="Make pairs whose peak |tau| or |qd| exceeds the URDF effort [N m] or velocity [rad/s] limit "
    "infeasible.")
EV_OUT = typer.Option(
    None, "--out", metavar="PATH", rich_help_panel=PANEL_OUTPUTS,
    help="Write results CSV: id,rx,ry,rz [m],branch,feasible,reason,C,D,R,MAG, then "
    "max_tau_ratio,max_qd_ratio,saturated, the grasp quaternion, is_com, start_distance [rad], clearance [m] "
    "and each measure's _mean and _min (empty without --measures); .csv, .txt or no suffix CSV, .json JSON, "
    ".parquet Parquet, '-' CSV to stdout (another suffix is refused). With several objects, one file per object: "
    "STEM_OBJECT.csv.")
EV_TRACE = typer.Option(
    None, "--trace", metavar="PATH", rich_help_panel=PANEL_OUTPUTS,
    help="Write per-sample CSV, one row per (candidate, branch, sample): id, branch, feasible, the grasp, "
    "k, t [s], q [rad], qd [rad/s], qdd [rad/s^2], tau [N m], CN, D, P [W], the measures, the EE pose "
    "ee_x..ee_z [m], ee_qx..ee_qw in the world.")
EV_PLOT = typer.Option(
    None, "--plot", metavar="PATH", rich_help_panel=PANEL_OUTPUTS,
    help="Write the object grasping map (PNG, SVG or PDF; outline, box faces, unrolled cylinder or 3D "
    "points). With several objects: STEM_OBJECT.png. With --scene: the pair map of a two-arm scene.")
EV_TOP = typer.Option(10, "--top", metavar="N", rich_help_panel=PANEL_OUTPUTS,
                      help="Rows of the ranking to print (0: all).")
EV_QUIET = typer.Option(False, "--quiet", metavar="", rich_help_panel=PANEL_OUTPUTS, help="No progress bar.")
EV_EE_FRAME = typer.Option(None, "--ee-frame", metavar="NAME", rich_help_panel=PANEL_ROBOT,
                           help="Tool frame name (overrides the sidecar).")
EV_TCP = typer.Option(None, "--tcp", metavar="X,Y,Z[,R,P,Y]", rich_help_panel=PANEL_ROBOT,
                      help="TCP offset in the tool frame: x,y,z [m][,roll,pitch,yaw [rad]].")
EV_BASE = typer.Option(None, "--base", metavar="X,Y,Z[,R,P,Y]", rich_help_panel=PANEL_ROBOT,
                       help="Base pose in the world: x,y,z [m][,roll,pitch,yaw [rad]].")
EV_LOCK = typer.Option(None, "--lock", metavar="JOINT=VALUE", rich_help_panel=PANEL_ROBOT,
                       help="Lock a joint at VALUE [rad or m]; repeatable. Joints off the "
                       "chain to the tool frame are locked at 0 by default.")
EV_ARMATURE = typer.Option(None, "--armature", metavar="KG_M2[,...]", rich_help_panel=PANEL_ROBOT,
                           help="Reflected rotor inertia [kg m^2]: one value or one per joint.")
EV_IK = typer.Option(None, "--ik", metavar="auto|analytic_3r|eaik|numerical", rich_help_panel=PANEL_ROBOT,
                     help="IK solver (overrides the sidecar's ik:): auto takes the first that applies, analytic "
                     "3R, then EAIK, then numerical. The Panda's EAIK holds joint 7 along the task; numerical holds "
                     "another joint, for tasks that turn the object about the tool axis.")
EV_JOBS = typer.Option(None, "--jobs", "-j", metavar="N", rich_help_panel=PANEL_PERFORMANCE,
                       help="Worker processes over the candidates (default: all cores). Results "
                       "are byte-identical whatever N is.")
EV_SCENE = typer.Option(None, "--scene", metavar="PATH", rich_help_panel=PANEL_SCENE,
                        help="Scene YAML: several arms (robot, base pose [m, rad]) holding one "
                        "object along one task. Ranks tuples of grasps, one per arm.")
EV_LOAD_SHARING = typer.Option(None, "--load-sharing", metavar="equal|min-norm", rich_help_panel=PANEL_SCENE,
                               help="With --scene: equal (each arm carries 1/n of the object) "
                               "or min-norm (object wrench by G^+).")
EV_MIN_DISTANCE = typer.Option(None, "--min-distance", metavar="M", rich_help_panel=PANEL_SCENE,
                               help="With --scene: minimum distance between grasp points [m].")
EV_MAX_TUPLES = typer.Option(None, "--max-tuples", metavar="N", rich_help_panel=PANEL_SCENE,
                             help="With --scene: keep the best N feasible tuples in the output "
                             "(all are scored).")
EV_PREFILTER = typer.Option(None, "--prefilter/--no-prefilter", metavar="", rich_help_panel=PANEL_SCENE,
                            help="With --scene: drop each arm's infeasible pairs before forming "
                            "tuples (reported).")
EV_MAX_MEMORY = typer.Option(None, "--max-memory", metavar="SIZE", rich_help_panel=PANEL_PERFORMANCE,
                             help=guard.MAX_MEMORY_HELP)


EVALUATE_HELP = """Rank grasp candidates and IK branches by the MAG index along a task.

With no options: the paper's case study (the 3R arm of Table 2, each object of Table 3, the paper's path)."""


@app.command("evaluate", help=EVALUATE_HELP)
def evaluate_cmd(
    robot: Optional[str] = EV_ROBOT,
    object_: Optional[list[str]] = EV_OBJECT,
    candidates: Optional[Path] = EV_CANDIDATES,
    task: Optional[str] = EV_TASK,
    weights: Optional[str] = EV_WEIGHTS,
    lc: Optional[str] = EV_LC,
    reject_saturated: bool = EV_REJECT_SATURATED,
    out: Optional[Path] = EV_OUT,
    trace: Optional[Path] = EV_TRACE,
    plot: Optional[Path] = EV_PLOT,
    top: int = EV_TOP,
    quiet: bool = EV_QUIET,
    ee_frame: Optional[str] = EV_EE_FRAME,
    tcp: Optional[str] = EV_TCP,
    base: Optional[str] = EV_BASE,
    lock: Optional[list[str]] = EV_LOCK,
    armature: Optional[str] = EV_ARMATURE,
    ik: Optional[str] = EV_IK,
    jobs: Optional[int] = EV_JOBS,
    scene: Optional[str] = EV_SCENE,
    load_sharing: Optional[str] = EV_LOAD_SHARING,
    min_distance: Optional[float] = EV_MIN_DISTANCE,
    max_tuples: Optional[int] = EV_MAX_TUPLES,
    prefilter: Optional[bool] = EV_PREFILTER,
    max_memory: Optional[str] = EV_MAX_MEMORY,
    q_start: Optional[str] = EV_Q_START,
    nearest_branch: bool = EV_NEAREST_BRANCH,
    rank_by: str = EV_RANK_BY,
    environment: Optional[Path] = EV_ENVIRONMENT,
    collisions: bool = EV_COLLISIONS,
    rolls: Optional[int] = EV_ROLLS,
    approach: Optional[float] = EV_APPROACH,
    min_clearance: Optional[float] = EV_MIN_CLEARANCE,
    measures: bool = EV_MEASURES,
) -> None:
    """`mag evaluate` (:data:`EVALUATE_HELP`): one arm, or several with ``--scene``."""
    try:
        _check_evaluate_options(out, trace, plot, max_memory, scene, single_arm={
            "--robot": robot, "--object": object_, "--task": task, "--candidates": candidates, "--lc": lc, "--tcp": tcp,
            "--ee-frame": ee_frame, "--base": base, "--lock": lock, "--armature": armature, "--ik": ik,
            "--q-start": q_start,
            "--reject-saturated": reject_saturated or None, "--nearest-branch": nearest_branch or None,
            "--measures": measures or None, "--rolls": rolls, "--approach": approach, "--min-clearance": min_clearance,
            "--environment": environment, "--rank-by": None if rank_by == "mag" else rank_by}, scene_only={
            "--load-sharing": load_sharing, "--min-distance": min_distance, "--max-tuples": max_tuples,
            "--prefilter/--no-prefilter": prefilter})
        if scene is not None:
            with guard.budget(max_memory):
                return _evaluate_scene(scene, weights, load_sharing, min_distance, max_tuples, prefilter, out, trace,
                                       plot, top, quiet, jobs, collisions)
        run = _single_arm_inputs(robot, object_, task, candidates, weights, lc,
                                 (ee_frame, tcp, base, lock, armature, ik), top, out, trace, plot)
        run = dataclasses.replace(_with_start(run, q_start, nearest_branch, rank_by, (environment, collisions),
                                              (rolls, approach, min_clearance)), measures=measures)
        with guard.budget(max_memory), guard.all_or_nothing():
            wrote = [line for obj in run.objects for line in _evaluate_object(run, obj, reject_saturated, quiet, jobs)]
        guard.echo_written(wrote, run.to_err)
    except MagError as exc:
        _fail(exc)


SCENE_NAMES = ("--robot", "--object", "--task", "--candidates", "--lc", "--tcp", "--ee-frame", "--base", "--lock",
               "--armature", "--ik", "--environment")
"""`mag evaluate`'s single-arm options whose values a scene file gives (for its error with --scene)."""


def _check_evaluate_options(out: Path | None, trace: Path | None, plot: Path | None, max_memory: str | None,
                            scene: str | None, single_arm: dict[str, Any], scene_only: dict[str, Any]) -> None:
    """Output suffixes, the memory size, and no option of the other mode (single arm vs ``--scene``)."""
    check_output(out, "--out", TABLE_SUFFIXES, csv=True)
    check_output(trace, "--trace", TRACE_SUFFIXES, csv=True)
    check_output(plot, "--plot", FIGURE_SUFFIXES)
    if max_memory is not None:
        parse_size(max_memory)
    if scene is not None:
        clash = [k for k, v in single_arm.items() if v]
        named = [k for k in clash if k in SCENE_NAMES]
        if named:
            raise UsageError(f"{', '.join(named)} would be ignored: the scene file names the robots (with their "
                             "tool, base and locks), object, task, candidates, Lc and environment; expected none of "
                             "them with --scene", field="--scene")
        if clash:
            what = "a single arm's option" if len(clash) == 1 else "single-arm options"
            raise UsageError(f"{', '.join(clash)}: {what}, not available for a scene; expected none of them with "
                             "--scene", field="--scene")
    else:
        clash = [k for k, v in scene_only.items() if v is not None]
        if clash:
            verb = "applies" if len(clash) == 1 else "apply"
            raise UsageError(f"{verb} only to several arms; expected --scene with {', '.join(clash)}",
                             field=clash[0])


@dataclass(frozen=True)
class _SingleArmRun:
    """The loaded inputs of a single-arm `mag evaluate`, and where its text goes."""

    robot: Robot
    task: Task
    objects: list[GraspObject]
    candidates: tuple[Candidate, ...] | NDArray[np.float64] | None  # (N, 3) points: oriented per object
    weights: Weights
    lc: LcOption
    several: bool
    to_err: bool  # stdout carries only the CSV with --out -
    top: int
    out: Path | None
    trace: Path | None
    plot: Path | None
    q_start: NDArray[np.float64] | None = None
    nearest_branch: bool = False
    rank_by: str = "MAG"
    obstacles: tuple[Obstacle, ...] = ()
    collisions: bool = True
    executable: tuple[int | None, float | None, float | None] = (None, None, None)  # rolls, approach, min clearance
    measures: bool = False
    said: set[str] = dataclasses.field(default_factory=set)


def _with_start(run: _SingleArmRun, q_start: str | None, nearest: bool, rank_by: str,
                world: tuple[Path | None, bool] = (None, True),
                executable: tuple[int | None, float | None, float | None] = (None, None, None)) -> _SingleArmRun:
    """The run with ``--q-start`` (checked against the arm), ``--nearest-branch``, ``--rank-by``, ``world``:
    the ``--environment`` file and ``--collisions/--no-collisions``, and ``executable``: ``--rolls``,
    ``--approach`` and ``--min-clearance``."""
    measure = rank_by.replace("-", "_")
    if rank_by not in ("mag", "start-distance") and measure.removesuffix("_mean").removesuffix("_min") not in MEASURES:
        raise UsageError(f"got {rank_by!r}; expected mag, start-distance or a measure "
                         f"({', '.join(m.replace('_', '-') for m in MEASURES)}, optionally with -min)",
                         field="--rank-by")
    if q_start is None and (nearest or rank_by == "start-distance"):
        raise UsageError(f"{'--nearest-branch' if nearest else '--rank-by start-distance'} needs the current "
                         "joint state; expected --q-start too", field="--q-start")
    start = None
    if q_start is not None:
        try:
            values = [float(x) for x in q_start.split(",")]
        except ValueError:
            raise UsageError(f"got {q_start!r}; expected comma-separated joint values [rad, m] in the order "
                             f"{', '.join(run.robot.joint_names)}", field="--q-start") from None
        start = check_q_start(run.robot, values, field="--q-start")
    check_effects(world[1], executable[1], executable[2], executable[0], run.candidates is not None,
                  run.task.space is TaskSpace.SPATIAL, ("--approach", "--min-clearance", "--rolls", "--no-collisions"),
                  environment=None if world[0] is None else "--environment")
    return dataclasses.replace(run, q_start=start, nearest_branch=nearest,
                               rank_by="MAG" if rank_by == "mag" else measure,
                               obstacles=besides_the_task(run.task, world[0]), collisions=world[1],
                               executable=(executable[0], check_length(executable[1], "--approach"),
                                           check_length(executable[2], "--min-clearance")))


def _single_arm_inputs(robot: str | None, object_: list[str] | None, task: str | None, candidates: Path | None,
                       weights: str | None, lc: str | None, overrides: tuple[Any, ...], top: int,
                       out: Path | None, trace: Path | None, plot: Path | None) -> _SingleArmRun:
    """Parse the scoring options, load robot (with the ``robot_options`` overrides), task, objects and
    candidates, and check the output paths."""
    guard.check_top(top)
    w = parse_weights(weights if weights is not None else "default")
    lc_value = check_lc(lc if lc is not None else "1.0")
    opts = robot_options(*overrides)
    robot_model = load_robot_by_name_or_path(robot if robot else paper_robot(), opts)
    _require_task_for_spatial(robot_model, task)
    task_model = load_task(task if task else paper_task())
    paths = list(object_) if object_ else [paper_object(n) for n in PAPER_OBJECTS]
    objects = [load_object(p) for p in paths]
    cands = read_candidate_points_or_poses(candidates) if candidates is not None else None
    several = len(objects) > 1
    if several and (out, trace, plot) != (None, None, None):
        _distinct_object_names(objects, paths)
    to_stdout = out is not None and str(out) == "-"
    if to_stdout and several:
        raise UsageError("--out - writes one CSV to stdout; expected one --object", field="--out")
    to_err = guard.check_run_outputs({"--out": out, "--trace": trace, "--plot": plot},
                                     [o.name for o in objects], several,
                                     guard.robot_inputs(robot_model) + [o.source for o in objects]
                                     + [task_model.source, candidates]) or to_stdout
    return _SingleArmRun(robot_model, task_model, objects, cands, w, lc_value, several, to_err, top, out, trace, plot)


def _distinct_object_names(objects: list[GraspObject], paths: Sequence[str | Path]) -> None:
    """Raise :class:`UsageError` when two objects of one run have the same name: each writes
    ``<stem>_<name><suffix>``, so the second would overwrite the first's files."""
    seen: dict[str, str] = {}
    for obj, path in zip(objects, paths, strict=True):
        if obj.name in seen:
            raise UsageError(f"{seen[obj.name]} and {path} are both objects named {obj.name!r}: with several objects "
                             "each writes <stem>_<name> files, and the second would overwrite the first's; expected "
                             "objects with different names", field="--object")
        seen[obj.name] = str(path)


def _evaluate_object(run: _SingleArmRun, obj: GraspObject, reject_saturated: bool, quiet: bool,
                     jobs: int | None) -> list[str]:
    """Evaluate one object, print its ranking, write its outputs; the ``wrote ...`` lines."""
    bar = _evaluation_bar(obj.name, quiet)
    try:
        ev = evaluate(run.robot, obj, run.task, candidates=run.candidates, weights=run.weights, lc=run.lc,
                      reject_saturated=reject_saturated, progress=bar, jobs=jobs, q_start=run.q_start,
                      nearest_branch=run.nearest_branch, environment=run.obstacles, collisions=run.collisions,
                      rolls=run.executable[0], approach=run.executable[1], min_clearance=run.executable[2],
                      measures=run.measures or run.rank_by not in ("MAG", "start_distance"))  # or ranked by one
    finally:
        bar.close()
    if obj is run.objects[0]:  # once a run, when it got this far (an error stays one line)
        for line in dict.fromkeys(run.robot.warnings):  # the tool frame picked, zero limits, locked joints
            typer.echo(f"warning: {run.robot.name}: {line}", err=True)
    notes = [line for line in ev.notes if line not in run.said]  # collisions not checked, ...: once a run each
    run.said.update(notes)
    guard.echo(format_ranking(ev, run.top, run.rank_by, notes), err=run.to_err)
    wrote: list[str] = []
    if run.plot is not None:
        import mag.views.plots as plots  # matplotlib only when a figure is asked for

        target = guard.derived(run.plot, obj.name, run.several)
        plots.save(plots.grasp_map(ev, obj), target)
        wrote.append(f"wrote {target}")
    if run.out is not None:
        target = guard.derived(run.out, obj.name, run.several)
        ev.write(target)
        wrote.append(f"wrote {target}")
    if run.trace is not None:
        target = guard.derived(run.trace, obj.name, run.several)
        ev.trace_to_csv(target)
        wrote.append(f"wrote {target}")
    guard.echo("", err=run.to_err)
    return wrote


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


def write_scene_table(ev: Any, out: Path) -> str:
    """Write a scene's tuples in the format of ``out``'s suffix, as ``mag evaluate --out`` does for one arm
    (:data:`mag.results.evaluation.OUTPUT_FORMATS`): ``.json`` (scene, arms, load sharing, weights,
    ``columns`` and ``rows``, NaN as null), ``.parquet``/``.pq``, else CSV (``-``: CSV on standard output).
    Returns the format name."""
    kind = "csv" if str(out) == "-" else OUTPUT_FORMATS.get(out.suffix.lower(), "csv")
    if kind == "csv":
        ev.to_csv(out)
        return kind
    rows = [ev.row(i) for i in range(len(ev))]
    if kind == "json":
        w = ev.weights
        doc = {"scene": ev.scene, "arms": list(ev.arm_names), "load_sharing": ev.load_sharing.value,
               "weights": [w.w1, w.w2, w.w3], "columns": ev.columns(),
               "rows": [{k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in r.items()}
                        for r in rows]}
        with atomic_text(out) as fh:
            json.dump(doc, fh, indent=1, allow_nan=False)
            fh.write("\n")
        return kind
    import pandas as pd

    frame = pd.DataFrame(rows, columns=ev.columns()).astype({"ids": "str", "branches": "str", "feasible": "bool",
                                                             "reason": "str"})
    with atomic_path(out) as tmp:
        frame.to_parquet(tmp, index=False)
    return kind


def _evaluate_scene(path: str, weights: str | None, load_sharing: str | None, min_distance: float | None,
                    max_tuples: int | None, prefilter: bool | None, out: Path | None, trace: Path | None,
                    plot: Path | None, top: int, quiet: bool, jobs: int | None = None, collisions: bool = True) -> None:
    try:
        if load_sharing is not None and load_sharing not in {m.value for m in LoadSharing}:
            raise UsageError(f"got {load_sharing!r}; expected equal or min-norm", field="--load-sharing")
        guard.check_top(top)
        sc = load_scene(path)
        if plot is not None and len(sc.arms) != 2:  # before the work, as the other outputs' checks
            raise UsageError(f"a pair map needs two arms; the scene has {len(sc.arms)}", field="--plot")
        to_err = guard.check_run_outputs({"--out": out, "--trace": trace, "--plot": plot}, [], False,
                                         guard.scene_inputs(sc))
        bar = DelayedProgress(f"{sc.name}: candidates of all arms", quiet)
        wrote: list[str] = []
        with guard.all_or_nothing():
            try:
                ev = evaluate_scene(sc, weights=weights, load_sharing=load_sharing, min_distance=min_distance,
                                    max_tuples=max_tuples, prefilter=prefilter, progress=bar, jobs=jobs,
                                    collisions=collisions)
            finally:
                bar.close()
            guard.echo(format_coop_ranking(ev, top), err=to_err)
            if out is not None:
                write_scene_table(ev, out)
                wrote.append(f"wrote {out}")
            if trace is not None:
                ev.trace_to_csv(trace, top=top)
                wrote.append(f"wrote {trace}")
            if plot is not None:
                import mag.views.plots as plots

                plots.save(plots.pair_map(ev), plot)
                wrote.append(f"wrote {plot}")
        guard.echo_written(wrote, to_err)
    except MagError as exc:
        _fail(exc)


@app.command("map")
def map_cmd(
    out: Path = typer.Option(..., "--out", metavar="PATH", help="Image file to write: .png, .svg or .pdf."),
    robot: Optional[str] = typer.Option(None, "--robot", metavar="PATH|NAME",
                                        help="Robot URDF path or name (default: the paper's 3R)."),
    object_: str = typer.Option("rectangle", "--object", metavar="PATH|NAME",
                                help="Object YAML or a bundled object's name: l_shape, rectangle, bar (the paper's), "
                                "box, long_box, cylinder (default: rectangle)."),
    task: Optional[str] = typer.Option(None, "--task", metavar="PATH",
                                       help="Task YAML (default for planar arms: the paper's line)."),
    candidates: Optional[Path] = typer.Option(None, "--candidates", metavar="PATH",
                                              help="CSV of grasp points (as for `mag evaluate`)."),
    weights: str = typer.Option("default", "--weights", metavar="NAME|W1,W2,W3",
                                help="default, static, kinematic, dynamic or W1,W2,W3."),
    lc: str = typer.Option("1.0", "--lc", metavar="M|unit", help="Characteristic length Lc [m] or 'unit'."),
    kind: str = typer.Option("mag", "--kind", metavar="KIND",
                             help="mag (Fig. 6), indices (Fig. 7), weights (Fig. 8), time "
                             "(best pair over time) or arm (drawing of the best pair holding the object)."),
    branch: Optional[str] = typer.Option(None, "--branch", metavar="NAME",
                                         help="Only this IK branch (default: one panel each for named branches, "
                                         "each point's best branch for numerical IK's b1, b2, ...)."),
    ids: bool = typer.Option(False, "--ids", metavar="", help="Write candidate ids on the map."),
    quiet: bool = typer.Option(False, "--quiet", metavar="", help="No progress bar."),
    max_memory: Optional[str] = typer.Option(None, "--max-memory", metavar="SIZE", help=guard.MAX_MEMORY_HELP),
    ee_frame: Optional[str] = EV_EE_FRAME, tcp: Optional[str] = EV_TCP, base: Optional[str] = EV_BASE,
    lock: Optional[list[str]] = EV_LOCK, armature: Optional[str] = EV_ARMATURE, ik: Optional[str] = EV_IK,
    environment: Optional[Path] = EV_ENVIRONMENT, collisions: bool = EV_COLLISIONS, rolls: Optional[int] = EV_ROLLS,
    approach: Optional[float] = EV_APPROACH, min_clearance: Optional[float] = EV_MIN_CLEARANCE,
    jobs: Optional[int] = EV_JOBS,
) -> None:
    """Draw a figure of an evaluation: grasp map, index comparison, weights maps, time series or arm.

    Planar objects are mapped over their outline; boxes face by face, cylinders unrolled, meshes in 3D. The robot,
    input and scoring options are `mag evaluate`'s: with the same ones the same pairs and verdicts.
    """
    import mag.views.plots as plots

    kinds = ("mag", "indices", "weights", "time", "arm")
    try:
        if kind not in kinds:
            raise UsageError(f"got {kind!r}; expected one of {', '.join(kinds)}", field="--kind")
        check_output(out, "--out", FIGURE_SUFFIXES)
        with guard.budget(max_memory):
            robot_model, obj, _, _, ev = _view_evaluation(
                (robot, object_, task, candidates, environment), (ee_frame, tcp, base, lock, armature, ik), out, quiet,
                dict(weights=parse_weights(weights), lc=check_lc(lc), collisions=collisions, rolls=rolls,
                     approach=check_length(approach, "--approach"), jobs=jobs,
                     min_clearance=check_length(min_clearance, "--min-clearance")))
        plots.save(_map_figure(kind, ev, robot_model, obj, branch, ids), out)
        guard.echo(f"wrote {out}")
    except MagError as exc:
        _fail(exc)


def _view_evaluation(inputs: tuple[str | None, str, str | None, Path | None, Path | None],
                     overrides: tuple[Any, ...], out: Path | None, quiet: bool, options: dict[str, Any]
                     ) -> tuple[Robot, GraspObject, Task, tuple[Obstacle, ...], Evaluation]:
    """The evaluation `mag view` shows a pair of (and `mag map` draws): ``inputs`` (robot, object, task,
    candidates, environment file), the robot ``overrides`` and the scoring ``options`` of :func:`mag.evaluate`;
    also the environment file's obstacles (besides the task's)."""
    robot, object_, task, candidates, environment = inputs
    robot_model, obj, task_model, cands = _one_object_inputs(robot, object_, task, candidates,
                                                             robot_options(*overrides))
    check_effects(options.get("collisions", True), options.get("approach"), options.get("min_clearance"),
                  options.get("rolls"), cands is not None, task_model.space is TaskSpace.SPATIAL,
                  ("--approach", "--min-clearance", "--rolls", "--no-collisions"))
    obstacles = besides_the_task(task_model, environment)
    if out is not None:
        guard.check_run_outputs({"--out": out}, [], False, guard.robot_inputs(robot_model)
                                + [obj.source, task_model.source, candidates, environment])
    bar = _evaluation_bar(obj.name, quiet)
    try:
        ev = evaluate(robot_model, obj, task_model, candidates=cands, progress=bar, environment=obstacles, **options)
    finally:
        bar.close()
    return robot_model, obj, task_model, obstacles, ev


def _one_object_inputs(robot: str | None, object_: str, task: str | None, candidates: Path | None,
                       options: RobotOptions | None = None
                       ) -> tuple[Robot, GraspObject, Task, tuple[Candidate, ...] | NDArray[np.float64] | None]:
    """Robot (with the ``options`` overrides), object (a path or a paper object's name), task and candidates of
    `mag map` and `mag view`."""
    robot_model = load_robot_by_name_or_path(robot if robot else paper_robot(), options)
    _require_task_for_spatial(robot_model, task)
    obj = load_object(paper_object(object_) if object_ in PAPER_OBJECTS else object_)
    task_model = load_task(task if task else paper_task())
    cands = read_candidate_points_or_poses(candidates) if candidates is not None else None
    return robot_model, obj, task_model, cands


def _map_figure(kind: str, ev: Evaluation, robot_model: Robot, obj: GraspObject, branch: str | None,
                ids: bool) -> Figure:
    """The `mag map --kind` figure of an evaluation, restricted to ``branch`` when one is given."""
    import mag.views.plots as plots

    if branch is not None:
        if branch not in set(ev.branches.tolist()):
            raise UsageError(f"got {branch!r}; expected one of {', '.join(plots.branch_names(ev))}",
                             field="--branch")
        ev = ev.filter(branch=branch)
    chosen = [branch] if branch is not None else None
    return {
        "mag": lambda: plots.grasp_map(ev, obj, show_ids=ids, branches=chosen),
        "indices": lambda: plots.index_comparison(ev),
        "weights": lambda: plots.weights_maps(ev, obj, branches=chosen),
        "time": lambda: plots.time_series(ev, plots.best_pair(ev)),
        "arm": lambda: plots.arm_drawing(robot_model, ev, plots.best_pair(ev), obj),
    }[kind]()


@app.command("paper")
def paper_cmd(
    out: Path = typer.Option(Path("paper_figures"), "--out", metavar="PATH",
                             help="Directory for the figures and report.md."),
    quiet: bool = typer.Option(False, "--quiet", metavar="", help="No progress bar."),
) -> None:
    """Regenerate every figure of the paper's section 4 for the three objects, and a Markdown report."""
    from mag.views.report import write_paper

    bar = DelayedProgress("paper", quiet)
    try:
        guard.check_output_dir(out)
        with guard.folder_of_the_run(out), guard.all_or_nothing(), guard.os_errors(out):
            files = write_paper(out, progress=bar)
    except MagError as exc:
        _fail(exc)
    finally:
        bar.close()
    for f in files:
        guard.echo(f"wrote {f}")


VW_ROBOT = typer.Option(None, "--robot", metavar="PATH|NAME", help="Robot URDF path or name (default: the paper's 3R).")
VW_OBJECT = typer.Option("rectangle", "--object", metavar="PATH|NAME",
                         help="Object YAML or a bundled object's name: l_shape, rectangle, bar (the paper's), box, "
                         "long_box, cylinder (default: rectangle).")
VW_TASK = typer.Option(None, "--task", metavar="PATH", help="Task YAML (default for planar arms: the paper's line).")
VW_CANDIDATES = typer.Option(None, "--candidates", metavar="PATH", help="CSV of grasp points (as for `mag evaluate`).")
VW_WEIGHTS = typer.Option("default", "--weights", metavar="NAME|W1,W2,W3", help="Weights that pick the best grasp.")
VW_ID = typer.Option(None, "--id", metavar="ID", help="Candidate id to show (default: the best pair's).")
VW_BRANCH = typer.Option(None, "--branch", metavar="NAME",
                         help="IK branch to show (default: the candidate's best). With --id, an infeasible pair is "
                         "shown too: its reason, colliding bodies in red.")
VW_OUT = typer.Option(None, "--out", metavar="PATH", help="Write a static view instead of serving: .png (three "
                      "instants, collision meshes) or .glb (the start pose, for any glTF viewer).")
VW_PORT = typer.Option(8080, "--port", metavar="N", help="Port of the viewer on 127.0.0.1.")
VW_COLLISION = typer.Option(False, "--collision", metavar="",
                            help="Show the collision meshes instead of the visual ones.")
VW_QUIET = typer.Option(False, "--quiet", metavar="", help="No progress bar.")


@app.command("view")
def view_cmd(
    robot: Optional[str] = VW_ROBOT, object_: str = VW_OBJECT, task: Optional[str] = VW_TASK,
    candidates: Optional[Path] = VW_CANDIDATES, weights: str = VW_WEIGHTS, candidate: Optional[int] = VW_ID,
    branch: Optional[str] = VW_BRANCH, out: Optional[Path] = VW_OUT, port: int = VW_PORT,
    collision: bool = VW_COLLISION, quiet: bool = VW_QUIET,
    lc: Optional[str] = EV_LC, ee_frame: Optional[str] = EV_EE_FRAME, tcp: Optional[str] = EV_TCP,
    base: Optional[str] = EV_BASE, lock: Optional[list[str]] = EV_LOCK, armature: Optional[str] = EV_ARMATURE,
    ik: Optional[str] = EV_IK,
    environment: Optional[Path] = EV_ENVIRONMENT, collisions: bool = EV_COLLISIONS, rolls: Optional[int] = EV_ROLLS,
    approach: Optional[float] = EV_APPROACH, min_clearance: Optional[float] = EV_MIN_CLEARANCE,
) -> None:
    """Show the arm holding the object at a grasp, animated along the task, in the browser (viser).

    Serves on 127.0.0.1 only; stop with Ctrl-C. Needs the optional extra: pip install -e '.[view]' in mag's folder. The
    robot, input and scoring options are `mag evaluate`'s: with the same ones the same pairs and verdicts (the best
    by MAG; --reject-saturated, --q-start and --rank-by are evaluate's only).
    """
    import mag.views.viewer as view

    try:
        if out is not None:
            check_output(out, "--out", view.STATIC_FORMATS)
        else:
            view.check_serving(port)
        robot_model, obj, task_model, obstacles, ev = _view_evaluation(
            (robot, object_, task, candidates, environment), (ee_frame, tcp, base, lock, armature, ik), out, quiet,
            dict(weights=parse_weights(weights), lc=check_lc(lc if lc is not None else "1.0"), collisions=collisions,
                 rolls=rolls, approach=check_length(approach, "--approach"),
                 min_clearance=check_length(min_clearance, "--min-clearance"),
                 require_feasible=candidate is None))  # a pair asked for is shown even when none is feasible
        index = view.view_pair(ev, candidate, branch)
        index = pick_pair(ev, candidate, branch) if index is None else index
        light = out is not None and out.suffix.lower() == ".png"  # matplotlib draws the coarser collision meshes
        scene = view.grasp_scene(robot_model, ev, index, obj, geometry="collision" if collision or light else "visual",
                                 every=1 if out is None else 5, task=task_model, environment=obstacles)
        for note in scene.notes:
            guard.echo(f"note: {note}")
        if out is not None:
            view.write_static(scene, out)
            guard.echo(f"wrote {out}")
            return
        viewer = view.GraspView(scene, port=port)
    except MagError as exc:
        _fail(exc)
    _serve_until_interrupted(viewer, scene.title, port)


def _serve_until_interrupted(viewer: GraspView, title: str, port: int) -> None:
    """Say what is shown and where (and that the port moved, if ``port`` was busy), play the viewer's animation
    until Ctrl-C (another signal propagates), then stop the server."""
    if viewer.port != port:
        guard.echo(f"note: port {port} is busy: the viewer uses port {viewer.port}")
    guard.echo(f"{title}\nviewer at {viewer.url} (Ctrl-C to stop)")
    viewer.play()
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    except Interrupted as exc:  # guard.run's signal handler: Ctrl-C is the viewer's normal stop
        if exc.signum != signal.SIGINT:
            raise
    finally:
        viewer.stop()


def pick_pair(ev: Evaluation, candidate: int | None, branch: str | None) -> int:
    """Index of the pair to show: the best overall, or the best of a candidate id and/or a branch."""
    sel = ev.feasible.copy()
    if candidate is not None:
        if candidate not in set(ev.ids.tolist()):
            raise UsageError(f"got {candidate}; expected a candidate id from {int(ev.ids.min())} to "
                             f"{int(ev.ids.max())}", field="--id")
        sel &= ev.ids == candidate
    if branch is not None:
        mine = ev.branches if candidate is None else ev.branches[ev.ids == candidate]  # the candidate's own
        names = list(dict.fromkeys(str(b) for b in mine))
        if branch not in names:
            whose = "" if candidate is None else f" (candidate {candidate}'s branches)"
            raise UsageError(f"got {branch!r}; expected one of {', '.join(names)}{whose}", field="--branch")
        sel &= ev.branches == branch
    if not sel.any():
        raise UsageError("no feasible pair matches; expected a feasible candidate and branch (see `mag evaluate`)",
                         field="--id" if candidate is not None else "--branch")
    idx = np.flatnonzero(sel)
    return int(idx[np.argmax(ev.MAG[idx])])


@app.command("inspect")
def inspect_cmd(
    robot: str = typer.Argument(..., metavar="ROBOT", help="Robot URDF path or name (see `mag robots`)."),
    ee_frame: Optional[str] = typer.Option(None, "--ee-frame", metavar="NAME",
                                           help="Tool frame name (overrides the sidecar)."),
) -> None:
    """Joints, frames, the chain to the EE frame, mass, DoF and warnings of a robot."""
    try:
        guard.echo(inspect_robot(robot, RobotOptions(ee_frame=ee_frame)))
    except MagError as exc:
        if exc.field == "robot":  # the robot is this command's argument, not the option --robot
            exc = type(exc)(exc.detail, source=exc.source, field="ROBOT")
        _fail(exc)


@app.command("robots")
def robots_cmd() -> None:
    """List the robots known by name (mag's own and example-robot-data's fixed-base arms)."""
    for entry in NAMED_ROBOTS.values():
        where = "mag" if entry.bundled else "example-robot-data"
        guard.echo(f"{entry.name:<16} tool frame {entry.ee_frame:<24} ({where}: {entry.relative})")


@app.command("sweep")
def sweep_cmd(
    sweep_file: Optional[Path] = typer.Argument(None, help="Sweep YAML: lists of robots, objects, tasks, weights, "
                                                "bases [m, rad] and lc [m], and their product or a list of "
                                                "combinations (see docs/cli.md)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output directory: results/<job_id>.parquet per job and "
                                       "the index sweep.parquet. Finished jobs found there are skipped."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", help="Worker processes (default: one per core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (tcp://HOST:8786), or "
                                            "'local' for a LocalCluster of --jobs workers on 127.0.0.1."),
    summary: Optional[Path] = typer.Option(None, "--summary", help="Print the best combination per object and a "
                                           "table of the jobs of a finished (or interrupted) sweep DIR."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run again the jobs recorded as failed."),
    fresh: bool = typer.Option(False, "--fresh", help="Delete DIR's previous results and index, then run every "
                               "job (needed once an input file, the sweep file or the mag version changed)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar or job log."),
) -> None:
    """Evaluate many robots x objects x tasks x weights x bases, resumably, on all cores or a Dask cluster."""
    from mag.sweep.report import make_progress
    from mag.sweep.report import summary as sweep_summary
    from mag.sweep.run import run_sweep

    try:
        if summary is not None:
            if sweep_file is not None or out is not None:
                raise UsageError("--summary DIR reads a finished sweep; expected no SWEEP.yaml or --out with it",
                                 field="--summary")
            guard.echo(sweep_summary(summary))
            return
        if sweep_file is None or out is None:
            raise UsageError("expected SWEEP.yaml --out DIR (or --summary DIR)", field="sweep")
        run = run_sweep(sweep_file, out, jobs=jobs, scheduler=scheduler, retry_failed=retry_failed, fresh=fresh,
                        progress=make_progress(quiet))
    except MagError as exc:
        _fail(exc)
    except KeyboardInterrupt:
        typer.echo("interrupted before the jobs started", err=True)
        raise typer.Exit(130) from None
    guard.echo(f"{run.total} jobs: {run.done} done, {run.failed} failed, {run.skipped} skipped, {run.pending} "
               f"pending; index {run.index}")
    if run.interrupted:
        typer.echo("interrupted: the finished jobs are on disk; run the same command again to finish", err=True)
        raise typer.Exit(130)
    if run.failed_before:
        typer.echo(f"note: {run.failed_before} of the skipped jobs failed in an earlier run (--retry-failed runs them "
                   "again)", err=True)
    if run.failed or run.failed_before:
        raise typer.Exit(1)


@app.command("version")
def version_cmd() -> None:
    """Print the mag version."""
    typer.echo(__version__)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: one-line errors, exit 1 (bad data) or 2 (bad usage), 130 on Ctrl-C; a
    closed pipe (``mag evaluate | head -2``) ends quietly with status 0 (see :func:`mag.cli.guard.run`)."""
    tune_allocator()
    guard.run(app, argv)


if __name__ == "__main__":
    main()
