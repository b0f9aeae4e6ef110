"""Figures: grasp maps (paper Fig. 6), index comparison (Fig. 7), weights (Fig. 8), time series, arm drawings.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no global
state, no backend switch, nothing shown); save it with :func:`save` or ``fig.savefig``.
Markers carry labels (``"best"``, ``"COM"``) so that they can be found on the axes.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import matplotlib.tri as mtri
import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mag.candidates import inside_outline
from mag.objects import GraspObject
from mag.results import Evaluation
from mag.robot import Robot
from mag.scoring import Weights, mag_index, parse_weights

INDEX_COLOURS = {"C": "tab:blue", "D": "tab:orange", "R": "tab:green", "MAG": "black"}


def branch_names(ev: Evaluation) -> list[str]:
    """Branch names in first-seen order."""
    return list(dict.fromkeys(str(b) for b in ev.branches))


def _map_panel(ax, ev: Evaluation, obj: GraspObject, values: NDArray[np.float64], branch: str,
               show_ids: bool, title: str, fig: Figure, label: str = "MAG") -> None:
    """One filled contour of ``values`` over the candidates of ``branch`` (feasible pairs)."""
    sel = (ev.branches == branch) & ev.feasible & np.isfinite(values)
    x, y, v = ev.r_p[sel, 0], ev.r_p[sel, 1], values[sel]
    if obj.outline is not None:
        closed = np.vstack([obj.outline, obj.outline[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color="0.2", lw=1.2, label="outline")
    if sel.sum() >= 3:
        tri = mtri.Triangulation(x, y)
        if obj.outline is not None:
            cx = x[tri.triangles].mean(axis=1)
            cy = y[tri.triangles].mean(axis=1)
            tri.set_mask(~inside_outline(np.column_stack([cx, cy]), obj.outline, tol=1e-9))
        lo, hi = float(v.min()), float(v.max())
        levels = np.linspace(lo, hi, 21) if hi > lo else np.array([lo - 1e-12, hi + 1e-12])
        cs = ax.tricontourf(tri, v, levels=levels, cmap="viridis")
        bar = fig.colorbar(cs, ax=ax, shrink=0.85)
        bar.set_label(f"{label}  [{lo:.4f}, {hi:.4f}]")
    bad = (ev.branches == branch) & ~ev.feasible
    if bad.any():
        ax.plot(ev.r_p[bad, 0], ev.r_p[bad, 1], "x", color="tab:red", ms=6, label="infeasible")
    if v.size:
        best = int(np.argmax(v))
        ax.plot([x[best]], [y[best]], marker="*", color="white", mec="black", ms=16, ls="none", label="best")
    ax.plot([0.0], [0.0], marker="o", mfc="none", mec="tab:red", mew=2, ms=13, ls="none", label="COM")
    if show_ids:
        for i in np.flatnonzero(ev.branches == branch):
            ax.annotate(str(ev.ids[i]), (ev.r_p[i, 0], ev.r_p[i, 1]), fontsize=5, ha="center", va="center",
                        color="white")
    ax.set_aspect("equal")
    ax.set_xlabel("rx [m]")
    ax.set_ylabel("ry [m]")
    ax.set_title(title)


def grasp_map(ev: Evaluation, obj: GraspObject, *, branches: Sequence[str] | None = None,
              show_ids: bool = False, values: NDArray[np.float64] | None = None, label: str = "MAG") -> Figure:
    """Object Grasping Map (paper Fig. 6): MAG over the object's outline, one panel per IK branch.

    Linear interpolation between candidates on a triangulation masked outside the outline (an
    L-shape's notch stays empty); colour bar with the value range; the COM and the best
    candidate of each panel marked; infeasible candidates as red crosses.

    Args:
        ev: Evaluation of a planar object (grasp points in the object's x-y plane).
        obj: The object (outline in the object frame).
        branches: Branches to draw (default: all, in order).
        show_ids: Write candidate ids on the map.
        values: (N,) values to map instead of ``ev.MAG`` (with ``label``).
        label: Colour-bar label.
    """
    names = list(branches) if branches is not None else branch_names(ev)
    vals = ev.MAG if values is None else values
    fig = Figure(figsize=(5.2 * len(names), 4.2))
    axes = fig.subplots(1, len(names), squeeze=False)
    for ax, b in zip(axes[0], names, strict=True):
        _map_panel(ax, ev, obj, vals, b, show_ids, f"{ev.object_name}: {label}, branch {b}", fig, label)
    fig.suptitle(f"Object grasping map, {ev.robot}, task {ev.task}")
    fig.tight_layout()
    return fig


def index_comparison(ev: Evaluation, *, branches: Sequence[str] | None = None) -> Figure:
    """C, D, R and MAG against candidate id (paper Fig. 7), one panel per branch, best of each marked."""
    names = list(branches) if branches is not None else branch_names(ev)
    fig = Figure(figsize=(10.5, 3.2 * len(names)))
    axes = fig.subplots(len(names), 1, squeeze=False)
    for ax, b in zip(axes[:, 0], names, strict=True):
        sel = (ev.branches == b) & ev.feasible
        ids = ev.ids[sel]
        for key, values in (("C", ev.C), ("D", ev.D), ("R", ev.R), ("MAG", ev.MAG)):
            v = values[sel]
            ax.plot(ids, v, "-", color=INDEX_COLOURS[key], lw=1.5 if key == "MAG" else 1.0, label=key)
            if v.size:
                k = int(np.argmax(v))
                ax.plot([ids[k]], [v[k]], marker="v", color=INDEX_COLOURS[key], ms=9, ls="none",
                        label=f"best {key} (id {ids[k]})")
        ax.set_xlabel("candidate id")
        ax.set_ylabel("index")
        ax.set_title(f"{ev.object_name}: indices per candidate, branch {b}")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def weights_maps(ev: Evaluation, obj: GraspObject, weights: Sequence[Weights | tuple[float, float, float] | str]
                 = ((0.8, 0.1, 0.1), (0.1, 0.8, 0.1), (0.1, 0.1, 0.8)),
                 *, branches: Sequence[str] | None = None) -> Figure:
    """Maps of MAG for several weight sets side by side (paper Fig. 8), one row per branch."""
    names = list(branches) if branches is not None else branch_names(ev)
    ws = [parse_weights(w) for w in weights]
    fig = Figure(figsize=(4.8 * len(ws), 3.9 * len(names)))
    axes = fig.subplots(len(names), len(ws), squeeze=False)
    for r, b in enumerate(names):
        for c, w in enumerate(ws):
            values = mag_index(ev.C, ev.D, ev.R, w)
            label = f"MAG {w.w1:g},{w.w2:g},{w.w3:g}"
            _map_panel(axes[r, c], ev, obj, values, b, False, f"W = ({w.w1:g}, {w.w2:g}, {w.w3:g}), {b}", fig,
                       label)
    fig.suptitle(f"{ev.object_name}: the best grasp moves with the weights")
    fig.tight_layout()
    return fig


def time_series(ev: Evaluation, index: int) -> Figure:
    """CN(t), d(t), p(t), joint angles, torques and power of one (candidate, branch) pair."""
    d, p = ev.normalised()
    t = ev.t
    fig = Figure(figsize=(11, 8.5))
    axes = fig.subplots(3, 2, sharex=True)
    ax = axes[0, 0]
    ax.plot(t, ev.CN[index], label="CN")
    ax.plot(t, d[index], label="d = D / D_max")
    ax.plot(t, p[index], label="p = 1 - P / P_max")
    ax.set_ylabel("normalised terms")
    ax.legend(fontsize=8)
    axes[0, 1].plot(t, ev.Dm[index])
    axes[0, 1].set_ylabel("D = sqrt(det(J* J*^T))")
    names = ev.joint_names
    for k in range(ev.q.shape[-1]):
        axes[1, 0].plot(t, ev.q[index, :, k], label=names[k] if ev.q.shape[-1] == len(names) else f"q{k}")
    axes[1, 0].set_ylabel("q [rad]")
    axes[1, 0].legend(fontsize=7)
    for k in range(ev.tau.shape[-1]):
        axes[1, 1].plot(t, ev.tau[index, :, k], label=names[k])
    axes[1, 1].set_ylabel("tau [N m]")
    for k in range(ev.qd.shape[-1]):
        axes[2, 0].plot(t, ev.qd[index, :, k], label=names[k])
    axes[2, 0].set_ylabel("qd [rad/s]")
    axes[2, 1].plot(t, ev.P[index], color="tab:red")
    axes[2, 1].set_ylabel("P = sum |tau qd| [W]")
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    for a in axes.ravel():
        a.grid(alpha=0.3)
    fig.suptitle(f"{ev.object_name}: candidate {ev.ids[index]}, branch {ev.branches[index]} "
                 f"(C {ev.C[index]:.3f}, D {ev.D[index]:.3f}, R {ev.R[index]:.3f}, MAG {ev.MAG[index]:.3f})")
    fig.tight_layout()
    return fig


def _chain_points(robot: Robot, data: pin.Data, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """World positions of the joints on the chain to the tool frame, then the tool frame."""
    pin.forwardKinematics(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    tool = robot.model.frames[robot.ee_frame_id]
    chain = list(robot.model.supports[tool.parentJoint])[1:]
    pts = [robot.base_in_world.translation] + [data.oMi[j].translation for j in chain]
    pts.append(data.oMf[robot.ee_frame_id].translation)
    return np.array(pts)


def _object_outline_world(obj: GraspObject, p_ee: NDArray[np.float64], R_ee: NDArray[np.float64],
                          r_p: NDArray[np.float64], R_g: NDArray[np.float64]) -> NDArray[np.float64] | None:
    R_obj = R_ee @ R_g.T
    p_obj = p_ee - R_obj @ r_p
    if obj.outline is not None:
        pts = np.column_stack([obj.outline, np.zeros(len(obj.outline))])
        pts = np.vstack([pts, pts[:1]])
    elif obj.shape == "cylinder":
        r, length = obj.size
        ang = np.linspace(0, 2 * np.pi, 25)
        pts = np.vstack([np.column_stack([r * np.cos(ang), r * np.sin(ang), np.full(25, z)])
                         for z in (-length / 2, length / 2)])
    else:
        return None
    return p_obj + pts @ R_obj.T


def arm_drawing(robot: Robot, ev: Evaluation, index: int, obj: GraspObject, *, instants: int = 5,
                candidate_R_g: NDArray[np.float64] | None = None) -> Figure:
    """Stick drawing of the arm holding the object at a few instants (2D for planar arms, else 3D)."""
    data = robot.model.createData()
    ks = np.linspace(0, len(ev.t) - 1, instants).round().astype(int)
    R_g = np.eye(3) if candidate_R_g is None else candidate_R_g
    frames = []
    for k in ks:
        pts = _chain_points(robot, data, ev.q[index, k])
        M = data.oMf[robot.ee_frame_id]
        frames.append((k, pts, _object_outline_world(obj, M.translation, M.rotation, ev.r_p[index], R_g)))
    planar = all(np.allclose(f[1][:, 2], 0.0, atol=1e-9) for f in frames)
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(111) if planar else fig.add_subplot(111, projection="3d")
    cmap = matplotlib.colormaps["plasma"]
    for n, (k, pts, outline) in enumerate(frames):
        colour = cmap(n / max(1, len(frames) - 1))
        coords = (pts[:, 0], pts[:, 1]) if planar else (pts[:, 0], pts[:, 1], pts[:, 2])
        ax.plot(*coords, "-o", color=colour, lw=2, ms=4, label=f"t = {ev.t[k]:.2f} s")
        if outline is not None:
            oc = (outline[:, 0], outline[:, 1]) if planar else (outline[:, 0], outline[:, 1], outline[:, 2])
            ax.plot(*oc, "-", color=colour, lw=1)
    if planar:
        ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if not planar:
        ax.set_zlabel("z [m]")
    ax.legend(fontsize=8)
    ax.set_title(f"{ev.robot} holding {ev.object_name}: candidate {ev.ids[index]}, branch {ev.branches[index]}")
    fig.tight_layout()
    return fig


def save(fig: Figure, path) -> None:
    """Save a figure (PNG or SVG by suffix) atomically."""
    from pathlib import Path

    from mag._atomic import atomic_path
    from mag.exceptions import UsageError

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".png", ".svg"):
        raise UsageError(f"got {path.name!r}; expected a .png or .svg file", field="plot")
    with atomic_path(path, suffix=suffix) as tmp:
        fig.savefig(tmp, dpi=130, format=suffix[1:])


def pair_map(ev) -> Figure:
    """Two-arm scenes: MAG over (candidate of arm 1) x (candidate of arm 2), one panel per branch pair,
    plus the object's outline with the best pair drawn.

    Args:
        ev: A :class:`mag.coop.CoopEvaluation` of two arms.
    """
    if ev.n_arms != 2:
        from mag.exceptions import UsageError

        raise UsageError(f"a pair map needs two arms; the scene has {ev.n_arms}", field="plot")
    combos = list(dict.fromkeys((str(a), str(b)) for a, b in ev.branches))
    ids = np.unique(ev.ids)
    pos = {int(c): k for k, c in enumerate(ids)}
    cols = int(np.ceil(np.sqrt(len(combos))))
    rows = int(np.ceil(len(combos) / cols))
    fig = Figure(figsize=(4.2 * cols + 5.5, 3.8 * rows + 0.6), layout="constrained")
    grid_spec = fig.add_gridspec(rows, cols + 1, width_ratios=[1.0] * cols + [1.3])
    axes = [fig.add_subplot(grid_spec[k // cols, k % cols]) for k in range(len(combos))]
    axes.append(fig.add_subplot(grid_spec[:, cols]))
    feas = ev.feasible
    lo, hi = float(np.nanmin(ev.MAG[feas])), float(np.nanmax(ev.MAG[feas]))
    best = ev.best()
    for ax, (b1, b2) in zip(axes, combos, strict=False):
        grid = np.full((len(ids), len(ids)), np.nan)
        sel = np.flatnonzero(feas & (ev.branches[:, 0] == b1) & (ev.branches[:, 1] == b2))
        for i in sel:
            grid[pos[int(ev.ids[i, 1])], pos[int(ev.ids[i, 0])]] = ev.MAG[i]
        image = ax.imshow(grid, origin="lower", cmap="viridis", vmin=lo, vmax=hi, aspect="auto",
                          extent=(ids[0] - 0.5, ids[-1] + 0.5, ids[0] - 0.5, ids[-1] + 0.5))
        if sel.size:
            k = sel[int(np.argmax(ev.MAG[sel]))]
            ax.plot([ev.ids[k, 0]], [ev.ids[k, 1]], marker="*", color="white", mec="black", ms=14, ls="none",
                    label="best")
        ax.set_xlabel(f"candidate of {ev.arm_names[0]}")
        ax.set_ylabel(f"candidate of {ev.arm_names[1]}")
        ax.set_title(f"{b1} | {b2}")
    fig.colorbar(image, ax=axes[:-1], shrink=0.85, label=f"MAG [{lo:.4f}, {hi:.4f}]")
    ax = axes[-1]
    if ev.outline is not None:
        closed = np.vstack([ev.outline, ev.outline[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color="0.2", lw=1.2, label="outline")
    pts = ev.r_p[best]
    ax.plot(pts[:, 0], pts[:, 1], "-", color="0.5", lw=1)
    for a, marker in zip(range(2), ("s", "D"), strict=True):
        ax.plot([pts[a, 0]], [pts[a, 1]], marker=marker, ms=10, ls="none",
                label=f"{ev.arm_names[a]}: id {ev.ids[best, a]} ({ev.branches[best, a]})")
    ax.plot([0.0], [0.0], marker="o", mfc="none", mec="tab:red", mew=2, ms=12, ls="none", label="COM")
    ax.set_aspect("equal")
    ax.set_xlabel("rx [m]")
    ax.set_ylabel("ry [m]")
    ax.set_title(f"best pair {ev.label(best)[0]}: MAG {ev.MAG[best]:.4f}")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3))
    fig.suptitle(f"{ev.object_name}: two-arm grasp pairs, scene {ev.scene}")
    return fig
