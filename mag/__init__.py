"""mag: the Multi-Aspect Grasp index (Cheraghpour, Moosavian and Nahvi, 2011) on Pinocchio."""

from mag.allocator import tune_allocator
from mag.coop import CoopEvaluation, evaluate_scene
from mag.evaluate import evaluate
from mag.exceptions import MagError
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

__all__ = [
    "Candidate",
    "CoopEvaluation",
    "Evaluation",
    "Grasp",
    "GraspObject",
    "LineTask",
    "LoadSharing",
    "MagError",
    "Obstacle",
    "PRESETS",
    "Preset",
    "Robot",
    "RobotOptions",
    "SampledTask",
    "Scene",
    "Task",
    "TaskSpace",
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
