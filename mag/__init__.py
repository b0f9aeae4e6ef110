"""mag: the Multi-Aspect Grasp index (Cheraghpour, Moosavian and Nahvi, 2011) on Pinocchio.

The names below are imported on first use (PEP 562), so that ``import mag.cli`` can take over the
signals before Pinocchio and the rest load (a Ctrl-C then is one line, never a traceback).
"""

from __future__ import annotations

import importlib as _importlib
import sys as _sys
import types as _types
from typing import TYPE_CHECKING
from typing import Any as _Any

if TYPE_CHECKING:
    from mag.allocator import tune_allocator
    from mag.coop import CoopEvaluation, evaluate_scene
    from mag.evaluate import evaluate
    from mag.exceptions import (
        BudgetError,
        FrameNotFound,
        IndexUsageError,
        InputFileError,
        MagError,
        ModelError,
        NoFeasibleError,
        OutputError,
        TaskError,
        UsageError,
    )
    from mag.inputs.candidates import Candidate, grid_candidates, read_candidates_csv
    from mag.inputs.environment import Obstacle, load_environment
    from mag.inputs.objects import GraspObject, load_object
    from mag.inputs.robot import Robot, RobotOptions, load_robot, load_robot_by_name_or_path
    from mag.inputs.scene import LoadSharing, Scene, load_scene
    from mag.inputs.task import LineTask, SampledTask, Task, TaskSpace, load_task
    from mag.inputs.weights import PRESETS, Preset, Weights, parse_weights
    from mag.results.evaluation import Evaluation
    from mag.results.grasp import Grasp

__version__ = "0.1.0"

_EXPORTS = {
    "tune_allocator": "mag.allocator",
    "CoopEvaluation": "mag.coop",
    "evaluate_scene": "mag.coop",
    "evaluate": "mag.evaluate",
    "MagError": "mag.exceptions",
    "BudgetError": "mag.exceptions",
    "FrameNotFound": "mag.exceptions",
    "IndexUsageError": "mag.exceptions",
    "InputFileError": "mag.exceptions",
    "ModelError": "mag.exceptions",
    "NoFeasibleError": "mag.exceptions",
    "OutputError": "mag.exceptions",
    "TaskError": "mag.exceptions",
    "UsageError": "mag.exceptions",
    "Candidate": "mag.inputs.candidates",
    "grid_candidates": "mag.inputs.candidates",
    "read_candidates_csv": "mag.inputs.candidates",
    "Obstacle": "mag.inputs.environment",
    "load_environment": "mag.inputs.environment",
    "GraspObject": "mag.inputs.objects",
    "load_object": "mag.inputs.objects",
    "Robot": "mag.inputs.robot",
    "RobotOptions": "mag.inputs.robot",
    "load_robot": "mag.inputs.robot",
    "load_robot_by_name_or_path": "mag.inputs.robot",
    "LoadSharing": "mag.inputs.scene",
    "Scene": "mag.inputs.scene",
    "load_scene": "mag.inputs.scene",
    "LineTask": "mag.inputs.task",
    "SampledTask": "mag.inputs.task",
    "Task": "mag.inputs.task",
    "TaskSpace": "mag.inputs.task",
    "load_task": "mag.inputs.task",
    "PRESETS": "mag.inputs.weights",
    "Preset": "mag.inputs.weights",
    "Weights": "mag.inputs.weights",
    "parse_weights": "mag.inputs.weights",
    "Evaluation": "mag.results.evaluation",
    "Grasp": "mag.results.grasp",
}
"""Where each public name lives (imported by :func:`__getattr__` when first asked for)."""

__all__ = [
    "BudgetError",
    "Candidate",
    "CoopEvaluation",
    "Evaluation",
    "FrameNotFound",
    "Grasp",
    "GraspObject",
    "IndexUsageError",
    "InputFileError",
    "LineTask",
    "LoadSharing",
    "MagError",
    "ModelError",
    "NoFeasibleError",
    "Obstacle",
    "OutputError",
    "PRESETS",
    "Preset",
    "Robot",
    "RobotOptions",
    "SampledTask",
    "Scene",
    "Task",
    "TaskError",
    "TaskSpace",
    "UsageError",
    "Weights",
    "evaluate",
    "evaluate_scene",
    "grid_candidates",
    "load_environment",
    "load_object",
    "load_robot",
    "load_robot_by_name_or_path",
    "load_scene",
    "load_task",
    "parse_weights",
    "read_candidates_csv",
    "tune_allocator",
]


if not TYPE_CHECKING:  # type checkers read the imports above: a misspelt name stays an error for them

    def __getattr__(name: str) -> _Any:
        """The public name ``name``, imported from its module on first use; else the submodule ``mag.<name>``
        (``mag.budget`` after ``import mag``, as when this package imported everything)."""
        module = _EXPORTS.get(name)
        if module is None:
            try:
                return _importlib.import_module(f"{__name__}.{name}")
            except ModuleNotFoundError as exc:
                if exc.name != f"{__name__}.{name}":  # the submodule exists but fails to import
                    raise
                raise AttributeError(f"module 'mag' has no attribute {name!r}") from None
        value = getattr(_importlib.import_module(module), name)
        globals()[name] = value
        return value

    def __dir__() -> list[str]:
        """The public names and the submodules imported so far (not this file's own helpers)."""
        return sorted(set(__all__) | {"__version__"} | {k for k, v in globals().items()
                                                         if isinstance(v, _types.ModuleType) and not k.startswith("_")})


class _Package(_types.ModuleType):
    """The package's module type: a submodule that shares its name with the function it exports
    (``mag.evaluate``) leaves the function, not itself, as the package's attribute when it is imported."""

    def __setattr__(self, name: str, value: _Any) -> None:
        if isinstance(value, _types.ModuleType) and _EXPORTS.get(name) == value.__name__:
            value = getattr(value, name)
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package
del annotations, TYPE_CHECKING  # not public names of mag
