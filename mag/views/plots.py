"""Figures: grasp maps (paper Fig. 6), index comparison (Fig. 7), weights (Fig. 8), time series, arm drawings.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no global
state, no backend switch, nothing shown); save it with :func:`save` or ``fig.savefig``.
Markers carry labels (``"best"``, ``"COM"``) so that they can be found on the axes.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.tri as mtri
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patheffects import withStroke
from matplotlib.ticker import FixedLocator, MaxNLocator
from numpy.typing import NDArray

from mag._atomic import atomic_path
from mag.exceptions import TaskError, UsageError
from mag.inputs.candidates import inside_outline
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.inputs.weights import Weights, parse_weights
from mag.results.evaluation import Evaluation
from mag.results.grasp import Grasp
from mag.scoring.terms import mag_index
from mag.views.overlap import chain_points, object_pose
from mag.views.surfaces import Layout, layout, wireframe

INDEX_COLOURS = {"C": "tab:blue", "D": "tab:orange", "R": "tab:green", "MAG": "black"}
CMAP = "viridis"
MARKERS: dict[str, dict] = {
    "best": {"marker": "*", "color": "white", "mec": "black", "ms": 16, "ls": "none"},
    "COM": {"marker": "o", "mfc": "none", "mec": "tab:red", "mew": 2, "ms": 13, "ls": "none"},
    "infeasible": {"marker": "x", "color": "tab:red", "ms": 8, "mew": 2, "ls": "none"},
}
SAVE_FORMATS = (".png", ".svg", ".pdf")


class MagFigure(Figure):
    """A matplotlib Figure that shows itself inline in Jupyter (PNG), with no pyplot involved."""

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=100)
        return buf.getvalue()


def best_pair(ev: Evaluation) -> int:
    """Index of the best pair, for the figures of one pair (time series, arm drawing).

    Raises:
        TaskError: no pair is feasible (nothing to draw).
    """

    if not ev.feasible.any():
        raise TaskError(f"no feasible (candidate, branch) pair of {len(ev)} for {ev.object_name}; expected at least "
                        "one to draw the best pair", field="--kind")
    return ev.best_index()


def branch_names(ev: Evaluation) -> list[str]:
    """Branch names in first-seen order."""
    return list(dict.fromkeys(str(b) for b in ev.branches))


@dataclass(frozen=True)
class _Points:
    """Grasp points of one map: positions [m], values, feasibility, ids, and the map's title."""

    r_p: NDArray[np.float64]
    values: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    ids: NDArray[np.int64]
    title: str
    approach: NDArray[np.float64] | None = None  # (N, 3) approach axes in the object frame (the face drawn on)

    @property
    def ok(self) -> NDArray[np.bool_]:
        return self.feasible & np.isfinite(self.values)

    def best(self) -> int | None:
        ok = np.flatnonzero(self.ok)
        return int(ok[np.argmax(self.values[ok])]) if ok.size else None


def _per_point(r_p: NDArray[np.float64], values: NDArray[np.float64], feasible: NDArray[np.bool_],
               ids: NDArray[np.int64], title: str, approach: NDArray[np.float64] | None = None) -> _Points:
    """One point per grasp point (candidates that differ only by their roll about the approach axis share one):
    the best feasible value there and the id of the candidate that has it (else the first), infeasible only
    when none of them is feasible."""
    ok = feasible & np.isfinite(values)
    flat = np.asarray(r_p, dtype=float).reshape(-1, 3)
    if approach is not None:  # a point approached from two faces is two points of the map
        flat = np.hstack([flat, np.asarray(approach, dtype=float).reshape(-1, 3)])
    keys = [tuple(v) for v in np.round(flat, 9).tolist()]
    groups: dict[tuple[float, ...], list[int]] = {}
    for i, key in enumerate(keys):
        groups.setdefault(key, []).append(i)
    rows = [g[int(np.argmax(np.where(ok[g], values[g], -np.inf)))] if ok[g].any() else g[0] for g in groups.values()]
    pick = np.array(rows, dtype=np.int64)
    return _Points(np.asarray(r_p, dtype=float).reshape(-1, 3)[pick], np.where(ok[pick], values[pick], np.nan),
                   ok[pick], np.asarray(ids)[pick], title,
                   None if approach is None else np.asarray(approach, dtype=float).reshape(-1, 3)[pick])


def _branch_points(ev: Evaluation, values: NDArray[np.float64], branch: str, title: str) -> _Points:
    sel = ev.branches == branch
    return _per_point(ev.r_p[sel], values[sel], ev.feasible[sel], ev.ids[sel], title, _approach(ev)[sel])


def _approach(ev: Evaluation) -> NDArray[np.float64]:
    """(N, 3) each pair's approach axis in the object frame (the hand's: :attr:`Evaluation.approach_axes`)."""
    return ev.approach_axes


def _best_branch_points(ev: Evaluation, values: NDArray[np.float64], title: str) -> _Points:
    """One point per grasp point: the value of its best feasible (candidate, branch) pair (general arms name
    branches per candidate; rolls share a point)."""
    return _per_point(ev.r_p, values, ev.feasible, ev.ids, title, _approach(ev))


PANELS_PER_BRANCH = 2
"""Most distinct branch names drawn one map each by default (the 3R's positive and negative); with more
(a 6R arm's eight posture labels, a 7R arm's labels with their held values) each point shows its best branch."""


def named_branches(ev: Evaluation) -> bool:
    """True when the default maps are one per branch: at most :data:`PANELS_PER_BRANCH` names, each the
    same posture on every candidate (the 3R's positive/negative), not per-candidate numbers b1, b2, ..."""
    names = branch_names(ev)
    return len(names) <= PANELS_PER_BRANCH and not all(re.fullmatch(r"b\d+", b) for b in names)


MAX_PANELS = 8
"""Most panels a figure draws one per branch (or branch pair); beyond, the branches are grouped by their posture
label (a 7R arm's ``LUF@+1.13`` and ``LUF@-2.14`` are posture LUF), and beyond that again, or for per-candidate
numbers b1, b2, ..., each candidate (pair) shows its best branch: a 7R arm's held values gave one panel per
candidate's branch, 80,898 for two Pandas."""


def posture(name: str) -> str | None:
    """The posture part of a branch name (``LUF`` of ``LUF@+1.13#2``; ``positive``), None for a per-candidate
    number ``b1``."""
    if re.fullmatch(r"b\d+", name):
        return None
    return name.split("@")[0].split("#")[0]


def panel_groups(rows: Sequence[tuple[str, ...]], drawn: NDArray[np.bool_]) -> tuple[list[str], list[str]]:
    """Per row of branch names (one per arm), the panel it is drawn in, and the panels in order, from the rows
    ``drawn`` (the feasible ones; the others' panel is ""): one per distinct names while at most
    :data:`MAX_PANELS`, else one per posture labels (:func:`posture`) while at most that, else one, ``best
    branch``."""
    shown = [r for r, d in zip(rows, drawn, strict=True) if d]
    names = [" | ".join(r) for r in rows]
    if len(dict.fromkeys(" | ".join(r) for r in shown)) <= MAX_PANELS:
        return names, list(dict.fromkeys(n for n, d in zip(names, drawn, strict=True) if d))
    postures = [tuple(posture(n) for n in r) for r in rows]
    if all(None not in p for p, d in zip(postures, drawn, strict=True) if d):
        keys = ["" if not d else " | ".join(f"{p} postures" if len(r) == 1 else str(p) for p in r_p)
                for r_p, r, d in zip(postures, rows, drawn, strict=True)]
        if len(dict.fromkeys(k for k in keys if k)) <= MAX_PANELS:
            return keys, list(dict.fromkeys(k for k in keys if k))
    best = "best branch" if rows and len(rows[0]) == 1 else "best branch pair"
    return [best if d else "" for d in drawn], [best]


def _norm(maps: Sequence[_Points]) -> Normalize:
    vals = np.concatenate([m.values[m.ok] for m in maps]) if maps else np.array([])
    if vals.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(vals.min()), float(vals.max())
    return Normalize(lo, hi) if hi > lo else Normalize(lo - 1e-6, hi + 1e-6)


def _triangulation(uv: NDArray[np.float64], border: NDArray[np.float64]) -> mtri.Triangulation | None:
    """Delaunay triangulation of 2D points masked outside the border; None for fewer than 3 points or a line."""
    if len(uv) < 3 or np.linalg.matrix_rank(uv - uv.mean(axis=0), tol=1e-9) < 2:
        return None
    tri = mtri.Triangulation(uv[:, 0], uv[:, 1])
    centres = uv[tri.triangles].mean(axis=1)
    tri.set_mask(~inside_outline(centres, border[:-1], tol=1e-9))
    return tri


def _panel(ax, pts: _Points, lay: Layout, k: int, norm: Normalize, show_ids: bool, contour: bool,
           drawn: set[str]) -> None:
    """Draw the points of ``pts`` that lie on panel ``k`` of ``lay``: colour, crosses, star, COM ring, ids."""
    panel = lay.panels[k]
    on = lay.panel_of == k
    ax.plot(panel.border[:, 0], panel.border[:, 1], color="0.2", lw=1.2, label="outline")
    drawn.add("outline")
    ok = on & pts.ok
    uv = lay.uv
    tri = _triangulation(uv[ok], panel.border) if contour else None
    if tri is not None:
        levels = np.linspace(float(norm.vmin or 0.0), float(norm.vmax or 1.0), 21)
        ax.tricontourf(tri, pts.values[ok], levels=levels, cmap=CMAP, norm=norm)
    elif ok.any():
        ax.scatter(uv[ok, 0], uv[ok, 1], c=pts.values[ok], cmap=CMAP, norm=norm, marker="s", s=90,
                   edgecolors="0.3", linewidths=0.4, zorder=2)
    bad = on & ~pts.ok
    if bad.any():
        ax.plot(uv[bad, 0], uv[bad, 1], **MARKERS["infeasible"], label="infeasible", clip_on=False, zorder=4)
        drawn.add("infeasible")
    best = pts.best()
    if best is not None and on[best]:
        ax.plot([uv[best, 0]], [uv[best, 1]], **MARKERS["best"], label="best", clip_on=False, zorder=5)
        drawn.add("best")
    if panel.com is not None:
        ax.plot([panel.com[0]], [panel.com[1]], **MARKERS["COM"], label="COM", clip_on=False, zorder=5)
        drawn.add("COM" if panel.name == "outline" else "COM projected")
    if show_ids:
        for i in np.flatnonzero(on):
            ax.annotate(str(pts.ids[i]), (uv[i, 0], uv[i, 1]), xytext=(4, 4), textcoords="offset points",
                        fontsize=7, color="black", zorder=6,
                        path_effects=[withStroke(linewidth=2.5, foreground="white")])
    lo, hi = panel.border.min(axis=0), panel.border.max(axis=0)
    pad = 0.06 * max(hi - lo)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(panel.xlabel)
    ax.set_ylabel(panel.ylabel)
    ax.xaxis.set_major_locator(MaxNLocator(5 if panel.name == "outline" else 3))
    ax.yaxis.set_major_locator(MaxNLocator(5 if panel.name == "outline" else 3))


def _narrow_ticks(ax) -> FixedLocator:  # noqa: ANN001 - a matplotlib Axes
    """Two x ticks for a narrow panel (a box's short face), the outermost of three nice ones within its view: three
    labels there run into each other."""
    lo, hi = ax.get_xlim()
    ticks = [float(v) for v in MaxNLocator(2).tick_values(lo, hi) if lo <= v <= hi]
    return FixedLocator([ticks[0], ticks[-1]] if len(ticks) > 1 else ticks)


def _panel_3d(ax, pts: _Points, norm: Normalize, show_ids: bool, drawn: set[str]) -> None:
    """The grasp points in 3D coloured by value (meshes and off-plane points)."""
    ok = pts.ok
    p = pts.r_p
    if ok.any():
        ax.scatter(p[ok, 0], p[ok, 1], p[ok, 2], c=pts.values[ok], cmap=CMAP, norm=norm, s=40, depthshade=False)
    bad = ~ok
    if bad.any():
        ax.plot(p[bad, 0], p[bad, 1], p[bad, 2], **MARKERS["infeasible"])
        drawn.add("infeasible")
    best = pts.best()
    if best is not None:
        ax.plot([p[best, 0]], [p[best, 1]], [p[best, 2]], **MARKERS["best"])
        drawn.add("best")
    ax.plot([0.0], [0.0], [0.0], **MARKERS["COM"])
    drawn.add("COM")
    if show_ids:
        for i in range(len(p)):
            ax.text(p[i, 0], p[i, 1], p[i, 2], str(pts.ids[i]), fontsize=7,
                    path_effects=[withStroke(linewidth=2.5, foreground="white")])
    ax.set_aspect("equal")
    ax.set_xlabel("rx [m]")
    ax.set_ylabel("ry [m]")
    ax.set_zlabel("rz [m]")


def _legend(fig: Figure, drawn: set[str]) -> None:
    labels = {"best": "best of the map", "COM": "COM", "COM projected": "COM (projected on the face)",
              "infeasible": "infeasible", "outline": "outline"}
    style = {**MARKERS, "COM projected": MARKERS["COM"], "outline": {"color": "0.2", "lw": 1.2}}
    handles = [Line2D([], [], **style[key], label=labels[key])
               for key in ("best", "COM", "COM projected", "infeasible", "outline") if key in drawn]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8, frameon=False)


def _draw_maps(fig: Figure, obj: GraspObject, grid: list[list[_Points]], show_ids: bool, label: str) -> None:
    """A grid of maps: planar objects one panel per map; boxes and cylinders one row of panels per map
    (``grid`` then has one column); meshes one 3D panel per map. One colour scale for all."""
    flat = [m for row in grid for m in row]
    norm = _norm(flat)
    lay = layout(obj, np.vstack([m.r_p for m in flat]))
    drawn: set[str] = set()
    axes = []
    if lay is None:
        for r, row in enumerate(grid):
            for c, pts in enumerate(row):
                ax = fig.add_subplot(len(grid), len(row), r * len(row) + c + 1, projection="3d")
                _panel_3d(ax, pts, norm, show_ids, drawn)
                ax.set_title(pts.title, fontsize=9)
                axes.append(ax)
    else:
        n_panels = len(lay.panels)
        if n_panels == 1:
            sub = fig.subplots(len(grid), len(grid[0]), squeeze=False)
            for r, row in enumerate(grid):
                for c, pts in enumerate(row):
                    _panel(sub[r, c], pts, layout(obj, pts.r_p, pts.approach), 0, norm, show_ids, True,  # type: ignore[arg-type]
                           drawn)
                    sub[r, c].set_title(pts.title, fontsize=9)
                    axes.append(sub[r, c])
        else:
            widths = [float(np.ptp(p.border[:, 0])) for p in lay.panels]
            sub = fig.subplots(len(grid), n_panels, squeeze=False, gridspec_kw={"width_ratios": widths})
            for r, row in enumerate(grid):
                pts = row[0]
                here = layout(obj, pts.r_p, pts.approach)
                for k in range(n_panels):
                    _panel(sub[r, k], pts, here, k, norm, show_ids, False, drawn)  # type: ignore[arg-type]
                    sub[r, k].xaxis.set_major_locator(_narrow_ticks(sub[r, k]) if widths[k] < 0.5 * max(widths)
                                                      else MaxNLocator(5))
                    sub[r, k].set_title(f"{pts.title}\n{lay.panels[k].name}" if k == 0 else lay.panels[k].name,
                                        fontsize=9, loc="left" if k == 0 else "center")
                    axes.append(sub[r, k])
    fig.colorbar(ScalarMappable(norm=norm, cmap=CMAP), ax=axes, shrink=0.85,
                 ticks=MaxNLocator(6, steps=[1, 2, 2.5, 5, 10]),
                 label=f"{label}  (range {norm.vmin:.4f} to {norm.vmax:.4f})")
    _legend(fig, drawn)


def _panel_count(obj: GraspObject, ev: Evaluation) -> int:
    lay = layout(obj, ev.r_p)
    return 1 if lay is None else len(lay.panels)


def grasp_map(ev: Evaluation, obj: GraspObject, *, branches: Sequence[str] | None = None,
              show_ids: bool = False, values: NDArray[np.float64] | None = None, label: str = "MAG") -> Figure:
    """Object Grasping Map (paper Fig. 6): MAG over the object, one colour scale for every panel.

    Planar objects: one panel per IK branch, linear interpolation between candidates on a
    triangulation masked outside the outline (an L-shape's notch stays empty). Boxes: one panel per
    face; cylinders: the unrolled side and both caps; one row per branch. Meshes: the grasp points
    in 3D. With more than two branch names (a 6R or 7R arm's posture labels, per-candidate b1, b2, ...)
    the default is one map of each candidate's best branch. Marked: the best point of each map (star),
    the COM (ring; projected on faces), infeasible candidates (red crosses).

    Args:
        ev: Evaluation of ``obj``.
        obj: The object (outline or solid shape in the object frame).
        branches: Branches to draw, one map each (default: all named branches, or the best branch).
        show_ids: Write candidate ids on the map.
        values: (N,) values to map instead of ``ev.MAG`` (with ``label``).
        label: Colour-bar label.
    """
    vals = ev.MAG if values is None else np.asarray(values, dtype=float)
    if branches is None and not named_branches(ev):
        grid = [[_best_branch_points(ev, vals, f"{ev.object_name}: {label}, best branch per point")]]
    else:
        names = list(branches) if branches is not None else branch_names(ev)
        maps = [_branch_points(ev, vals, b, f"{ev.object_name}: {label}, branch {b}") for b in names]
        grid = [maps] if _panel_count(obj, ev) == 1 else [[m] for m in maps]
    rows, cols = len(grid), len(grid[0])
    n_panels = _panel_count(obj, ev)
    size = (5.2 * cols + 1.2, 4.6 * rows + 0.8) if n_panels == 1 else (2.7 * n_panels + 1.2, 2.9 * rows + 1.0)
    fig = MagFigure(figsize=size, layout="constrained")
    _draw_maps(fig, obj, grid, show_ids, label)
    fig.suptitle(f"Object grasping map, {ev.robot}, task {ev.task}")
    return fig


def index_comparison(ev: Evaluation, *, branches: Sequence[str] | None = None) -> Figure:
    """C, D, R and MAG of each candidate (paper Fig. 7), one panel per branch, best of each marked.

    Points, not lines: candidate ids are labels (a grid's neighbours in id order are not neighbours
    on the object) and numerical IK's branch b1 of one candidate is unrelated to b1 of the next.
    """
    if branches is not None:
        keys, names = [str(b) for b in ev.branches], list(branches)
    else:
        keys, names = panel_groups([(str(b),) for b in ev.branches], ev.feasible)
    group = np.array(keys, dtype=object)
    fig = MagFigure(figsize=(10.5, 2.9 * len(names) + 0.4), layout="constrained")
    axes = fig.subplots(len(names), 1, squeeze=False, sharex=True)
    shapes = {"C": "o", "D": "s", "R": "^", "MAG": "D"}
    for ax, b in zip(axes[:, 0], names, strict=True):
        sel = _best_per_candidate(ev, (group == b) & ev.feasible)
        ids = ev.ids[sel]
        for key, values in (("C", ev.C), ("D", ev.D), ("R", ev.R), ("MAG", ev.MAG)):
            v = values[sel]
            ax.plot(ids, v, shapes[key], color=INDEX_COLOURS[key], ms=4 if key != "MAG" else 5, ls="none",
                    mfc="none" if key != "MAG" else INDEX_COLOURS[key], label=key)
            if v.size:
                k = int(np.argmax(v))
                ax.plot([ids[k]], [v[k]], marker="v", color=INDEX_COLOURS[key], ms=10, ls="none", clip_on=False,
                        label=f"best {key} (id {ids[k]})")
        ax.set_ylabel("index")
        what = b if b.startswith("best") else f"branch {b}" if b in set(map(str, ev.branches)) else b
        ax.set_title(f"{ev.object_name}: indices per candidate, {what}", fontsize=10)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(10, integer=True))
    axes[-1, 0].set_xlabel("candidate id")
    return fig


def weights_maps(ev: Evaluation, obj: GraspObject, weights: Sequence[Weights | tuple[float, float, float] | str]
                 = ((0.8, 0.1, 0.1), (0.1, 0.8, 0.1), (0.1, 0.1, 0.8)),
                 *, branches: Sequence[str] | None = None) -> Figure:
    """Maps of MAG for several weight sets (paper Fig. 8), one colour scale for the whole figure.

    Planar objects: one row per branch, one column per weight set. Boxes and cylinders: one row of
    face panels per weight set (each point's best branch, or per branch when ``branches`` is
    given); meshes: one 3D panel per weight set.
    """
    ws = [parse_weights(w) for w in weights]
    n_panels = _panel_count(obj, ev)
    per_branch = branches is not None or named_branches(ev)
    names = list(branches) if branches is not None else branch_names(ev)

    def title(w: Weights, b: str | None) -> str:
        return f"W = ({w.w1:g}, {w.w2:g}, {w.w3:g}), " + (b if b is not None else "best branch per point")

    def pts(w: Weights, b: str | None) -> _Points:
        values = mag_index(ev.C, ev.D, ev.R, w)
        return _branch_points(ev, values, b, title(w, b)) if b is not None else _best_branch_points(
            ev, values, title(w, b))

    if n_panels == 1:
        grid = [[pts(w, b) for w in ws] for b in names] if per_branch else [[pts(w, None) for w in ws]]
        size = (4.8 * len(ws) + 1.2, 4.2 * len(grid) + 0.8)
    else:
        grid = [[pts(w, b)] for b in (names if per_branch else [None]) for w in ws]
        size = (2.7 * n_panels + 1.2, 2.9 * len(grid) + 1.0)
    fig = MagFigure(figsize=size, layout="constrained")
    _draw_maps(fig, obj, grid, False, "MAG")
    fig.suptitle(f"{ev.object_name}: the best grasp moves with the weights")
    return fig


def time_series(ev: Evaluation, index: int | Grasp) -> Figure:
    """CN(t), d(t), p(t), joint angles, torques and power of one (candidate, branch) pair."""
    index = index.index if isinstance(index, Grasp) else index
    d, p = ev.normalised()
    t = ev.t
    fig = MagFigure(figsize=(11, 8.5))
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
    rows = ev.joint_series(index)
    q, qd, tau = rows.q[0], rows.qd[0], rows.tau[0]
    for k in range(q.shape[-1]):
        axes[1, 0].plot(t, q[:, k], label=names[k] if q.shape[-1] == len(names) else f"q{k}")
    axes[1, 0].set_ylabel("q [rad]")
    axes[1, 0].legend(fontsize=7)
    for k in range(tau.shape[-1]):
        axes[1, 1].plot(t, tau[:, k], label=names[k])
    axes[1, 1].set_ylabel("tau [N m]")
    for k in range(qd.shape[-1]):
        axes[2, 0].plot(t, qd[:, k], label=names[k])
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


def arm_drawing(robot: Robot, ev: Evaluation, index: int | Grasp, obj: GraspObject, *, instants: int = 5,
                candidate_R_g: NDArray[np.float64] | None = None) -> Figure:
    """Stick drawing of the arm holding the object at a few instants (2D for planar arms, else 3D with
    equal axes). The object is placed by the grasp: R_obj = R_ee R_g^T with the pair's grasp
    orientation ``ev.R_g[index]`` (or ``candidate_R_g``), p_obj = p_ee - R_obj r_p."""
    index = index.index if isinstance(index, Grasp) else index
    data = robot.model.createData()
    ks = np.linspace(0, len(ev.t) - 1, instants).round().astype(int)
    R_g = ev.R_g[index] if candidate_R_g is None else np.asarray(candidate_R_g)
    edges = wireframe(obj)
    frames = []
    q = ev.joint_series(index).q[0]
    for k in ks:
        pts = chain_points(robot, data, q[k])
        pose = object_pose(data.oMf[robot.ee_frame_id], ev.r_p[index], R_g)
        frames.append((k, pts, [pose.translation + e @ pose.rotation.T for e in edges]))
    planar = all(np.allclose(np.vstack([f[1], *f[2]])[:, 2], 0.0, atol=1e-9) for f in frames)
    fig = MagFigure(figsize=(7, 6), layout="constrained")
    ax = fig.add_subplot(111) if planar else fig.add_subplot(111, projection="3d")
    cmap = matplotlib.colormaps["plasma"]
    for n, (k, pts, lines) in enumerate(frames):
        colour = cmap(n / max(1, len(frames) - 1))
        dims = 2 if planar else 3
        ax.plot(*pts[:, :dims].T, "-o", color=colour, lw=2, ms=4, label=f"t = {ev.t[k]:.2f} s")
        for e in lines:
            ax.plot(*e[:, :dims].T, "-", color=colour, lw=1, label="_object")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if not planar:
        ax.set_zlabel("z [m]")  # type: ignore[union-attr]  # a 3D Axes (projection="3d")
    ax.legend(fontsize=8, title="arm (thick) and object (thin)", title_fontsize=8)
    ax.set_title(f"{ev.robot} holding {ev.object_name}: candidate {ev.ids[index]}, branch {ev.branches[index]}",
                 fontsize=10)
    return fig


def save(fig: Figure, path) -> None:
    """Save a figure (PNG, SVG or PDF by suffix) atomically."""


    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SAVE_FORMATS:
        raise UsageError(f"got {path.name!r}; expected a .png, .svg or .pdf file", field="plot")
    with atomic_path(path, suffix=suffix) as tmp:
        fig.savefig(tmp, dpi=130, format=suffix[1:])


def _best_per_candidate(ev: Evaluation, mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The rows of ``mask``, one per candidate id: its best by MAG (in id order)."""
    rows = np.flatnonzero(mask)
    if not rows.size:
        return rows
    order = rows[np.lexsort((-ev.MAG[rows], ev.ids[rows]))]
    return order[np.r_[True, ev.ids[order][1:] != ev.ids[order][:-1]]]


def pair_map(ev) -> Figure:
    """Two-arm scenes: MAG over (candidate of arm 1) x (candidate of arm 2), one panel per branch pair,
    plus the object's outline with the best pair drawn.

    Args:
        ev: A :class:`mag.coop.CoopEvaluation` of two arms.
    """
    if ev.n_arms != 2:

        raise UsageError(f"a pair map needs two arms; the scene has {ev.n_arms}", field="plot")
    keys, combos = panel_groups([(str(a), str(b)) for a, b in ev.branches], ev.feasible)
    group = np.array(keys, dtype=object)
    ids = np.unique(ev.ids)
    pos = {int(c): k for k, c in enumerate(ids)}
    cols = int(np.ceil(np.sqrt(len(combos))))
    rows = int(np.ceil(len(combos) / cols))
    fig = MagFigure(figsize=(4.2 * cols + 5.5, 3.8 * rows + 0.6), layout="constrained")
    grid_spec = fig.add_gridspec(rows, cols + 1, width_ratios=[1.0] * cols + [1.3])
    axes = [fig.add_subplot(grid_spec[k // cols, k % cols]) for k in range(len(combos))]
    axes.append(fig.add_subplot(grid_spec[:, cols]))
    feas = ev.feasible
    lo, hi = float(np.nanmin(ev.MAG[feas])), float(np.nanmax(ev.MAG[feas]))
    best = ev.best()
    for ax, combo in zip(axes, combos, strict=False):
        grid = np.full((len(ids), len(ids)), np.nan)
        sel = np.flatnonzero(feas & (group == combo))
        for i in sel[np.argsort(ev.MAG[sel], kind="stable")]:  # the best of a cell's branch pairs drawn last
            grid[pos[int(ev.ids[i, 1])], pos[int(ev.ids[i, 0])]] = ev.MAG[i]
        image = ax.imshow(grid, origin="lower", cmap="viridis", vmin=lo, vmax=hi, aspect="auto",
                          extent=(ids[0] - 0.5, ids[-1] + 0.5, ids[0] - 0.5, ids[-1] + 0.5))
        if sel.size:
            k = sel[int(np.argmax(ev.MAG[sel]))]
            ax.plot([ev.ids[k, 0]], [ev.ids[k, 1]], marker="*", color="white", mec="black", ms=14, ls="none",
                    label="best")
        ax.set_xlabel(f"candidate of {ev.arm_names[0]}")
        ax.set_ylabel(f"candidate of {ev.arm_names[1]}")
        ax.set_title(combo)
    fig.colorbar(image, ax=axes[:-1], shrink=0.85, ticks=MaxNLocator(6, steps=[1, 2, 2.5, 5, 10]),
                 label=f"MAG  (range {lo:.4f} to {hi:.4f})")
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
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=5.0)  # below rx [m]
    fig.suptitle(f"{ev.object_name}: two-arm grasp pairs, scene {ev.scene}")
    return fig
