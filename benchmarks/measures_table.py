"""Spearman rank correlation between MAG and each manipulability measure, per object, as a markdown table
(docs/measures.md, docs/method.md#manipulability-measures).

The paper's three objects on the planar 3R along ``paper_line`` and the box on the Panda along
``spatial_line``, evaluated with ``measures=True``. Each measure is its time average over the path
(``Evaluation.measure(name)``); rho is ``scipy.stats.spearmanr`` of MAG against it over the feasible pairs
(ranks of pairs, highest first for both: rho = 1 when the measure ranks the grasps as MAG does).

Run: python benchmarks/measures_table.py
"""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr

import mag
from mag.scoring.measures import MEASURES

CASES = (("planar_3r", "l_shape", "paper_line"), ("planar_3r", "rectangle", "paper_line"),
         ("planar_3r", "bar", "paper_line"), ("panda", "box", "spatial_line"))
"""(robot, object, task) of each column."""


def correlations(ev: mag.Evaluation) -> dict[str, float]:
    """Spearman rho of MAG against each measure's time average over the feasible pairs with finite values."""
    out = {}
    for name in MEASURES:
        values = ev.measure(name)
        ok = ev.feasible & np.isfinite(values) & np.isfinite(ev.MAG)
        out[name] = float(spearmanr(ev.MAG[ok], values[ok]).statistic) if ok.sum() > 2 else float("nan")
    return out


def main() -> None:
    """Evaluate the four cases and print the table."""
    evaluations = [mag.evaluate(robot, obj, task, measures=True) for robot, obj, task in CASES]
    rho = [correlations(ev) for ev in evaluations]
    print("| measure | " + " | ".join(f"{obj} ({robot})" for robot, obj, _ in CASES) + " |")
    print("|---|" + "---:|" * len(CASES))
    print("| feasible pairs | " + " | ".join(f"{int(ev.feasible.sum())} of {len(ev)}" for ev in evaluations) + " |")
    for name in MEASURES:
        print(f"| `{name}` | " + " | ".join(f"{r[name]:+.3f}" for r in rho) + " |")


if __name__ == "__main__":
    main()
