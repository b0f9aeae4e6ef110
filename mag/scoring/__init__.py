"""Scoring: the per-sample indices (grasp matrix, CN, D, P), the pair series of one arm, normalisation
and time averages (``terms``), tuples of several arms, load sharing, and the evaluation pipeline.

May import: mag.feasibility, mag.physics, mag.inputs and the ground floor. The names of the former
``mag.scoring`` module (terms and weights) are re-exported here.
"""

from mag.inputs.weights import PRESETS, Preset, Weights, parse_weights
from mag.scoring.terms import (
                               ZERO,
                               dexterity_term,
                               energy_term,
                               mag_index,
                               normalise_over_pairs,
                               rank_feasible,
                               time_average,
)

__all__ = ["PRESETS", "ZERO", "Preset", "Weights", "dexterity_term", "energy_term", "mag_index",
           "normalise_over_pairs", "parse_weights", "rank_feasible", "time_average"]
