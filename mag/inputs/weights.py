"""MAG weights: the paper's Table 1 presets and user triples (W1 on C, W2 on D, W3 on R; eq. 11).

A value type that inputs carry (a scene or sweep file names its weights), so it lives with the inputs;
the index itself is :func:`mag.scoring.terms.terms.mag_index`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from mag import tolerances as tol
from mag.exceptions import UsageError


class Preset(str, enum.Enum):
    """Weight presets of the paper's Table 1."""

    DEFAULT = "default"
    STATIC = "static"
    KINEMATIC = "kinematic"
    DYNAMIC = "dynamic"


PRESETS: dict[Preset, tuple[float, float, float]] = {
    Preset.DEFAULT: (0.33, 0.33, 0.34),
    Preset.STATIC: (0.50, 0.25, 0.25),
    Preset.KINEMATIC: (0.25, 0.50, 0.25),
    Preset.DYNAMIC: (0.25, 0.25, 0.50),
}


@dataclass(frozen=True)
class Weights:
    """MAG weights (W1 on C, W2 on D, W3 on R): non-negative, summing to 1 within 1e-6 (eq. 11)."""

    w1: float
    w2: float
    w3: float

    def __post_init__(self) -> None:
        """Check sign and sum."""
        ws = (self.w1, self.w2, self.w3)
        if not all(np.isfinite(w) for w in ws) or min(ws) < 0.0:
            raise UsageError(f"got {ws}; expected non-negative weights", field="weights")
        if abs(sum(ws) - 1.0) > tol.WEIGHT_SUM:
            raise UsageError(f"got {ws} summing to {sum(ws):.6g}; expected weights summing to 1 (within 1e-6)",
                             field="weights")

    def as_tuple(self) -> tuple[float, float, float]:
        """(W1, W2, W3)."""
        return (self.w1, self.w2, self.w3)


def parse_weights(spec: str | Preset | Weights | tuple[float, float, float] | list[float]) -> Weights:
    """Weights from a preset name, ``"W1,W2,W3"``, a 3-sequence or a :class:`Weights`."""
    if isinstance(spec, Weights):
        return spec
    if isinstance(spec, Preset):
        return Weights(*PRESETS[spec])
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key in {p.value for p in Preset}:
            return Weights(*PRESETS[Preset(key)])
        parts = key.split(",")
        try:
            values = [float(x) for x in parts]
        except ValueError:
            values = []
        if len(values) != 3:
            raise UsageError(f"got {spec!r}; expected default, static, kinematic, dynamic or W1,W2,W3",
                             field="weights")
        return Weights(*values)
    if not isinstance(spec, (tuple, list, np.ndarray)):
        raise UsageError(f"got {type(spec).__name__}; expected a preset name, 'W1,W2,W3' or three numbers",
                         field="weights")
    try:
        values = [float(x) for x in spec if not isinstance(x, (bool, str))]
    except (TypeError, ValueError):
        values = []
    if len(values) != 3 or len(spec) != 3:
        raise UsageError(f"got {spec!r}; expected three weights", field="weights")
    return Weights(*values)


__all__ = ["PRESETS", "Preset", "Weights", "parse_weights"]
