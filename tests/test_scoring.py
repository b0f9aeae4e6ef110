"""Weights, per-instant normalisation and time averages (docs/method.md#normalisation-over-pairs)."""

from __future__ import annotations

import numpy as np
import pytest

from mag.exceptions import UsageError
from mag.scoring import PRESETS, Preset, Weights, normalise_over_pairs, parse_weights, time_average


def test_presets_are_table_1_and_sum_to_one():
    """Table 1 presets, each summing to 1."""
    assert PRESETS[Preset.DEFAULT] == (0.33, 0.33, 0.34)
    assert PRESETS[Preset.STATIC] == (0.50, 0.25, 0.25)
    assert PRESETS[Preset.KINEMATIC] == (0.25, 0.50, 0.25)
    assert PRESETS[Preset.DYNAMIC] == (0.25, 0.25, 0.50)
    for w in PRESETS.values():
        assert sum(w) == pytest.approx(1.0, abs=1e-12)


def test_parse_weights_forms():
    """Preset names, 'W1,W2,W3' strings and tuples are accepted."""
    assert parse_weights("static").as_tuple() == (0.5, 0.25, 0.25)
    assert parse_weights("0.2,0.3,0.5").as_tuple() == (0.2, 0.3, 0.5)
    assert parse_weights((0.1, 0.1, 0.8)).as_tuple() == (0.1, 0.1, 0.8)


@pytest.mark.parametrize("spec,match", [
    ("0.5,0.5,0.5", "summing to 1"),
    ("-0.1,0.6,0.5", "non-negative"),
    ("heavy", "expected default, static, kinematic, dynamic or W1,W2,W3"),
    ("0.5,0.5", "expected default"),
])
def test_bad_weights(spec, match):
    """Negative weights or weights not summing to 1 within 1e-6 are usage errors."""
    with pytest.raises(UsageError, match=match):
        parse_weights(spec)


def test_weights_tolerance():
    """A sum within 1e-6 of 1 is accepted."""
    Weights(0.3333333, 0.3333333, 0.3333334)
    with pytest.raises(UsageError):
        Weights(0.33, 0.33, 0.3399)


def test_normalisation_over_feasible_pairs_only():
    """Maxima use feasible pairs only; zero rule: D_max = 0 gives d = 0, P_max = 0 gives p = 1."""
    D = np.array([[0.0, 2.0, 1.0], [0.0, 1.0, 4.0], [0.0, 9.0, 9.0]])
    P = np.array([[0.0, 1.0, 3.0], [0.0, 2.0, 1.0], [0.0, 9.0, 9.0]])
    feasible = np.array([True, True, False])
    d, p = normalise_over_pairs(D, P, feasible)
    np.testing.assert_allclose(d[:2], [[0.0, 1.0, 0.25], [0.0, 0.5, 1.0]])
    np.testing.assert_allclose(p[:2], [[1.0, 0.5, 0.0], [1.0, 0.0, 2 / 3]])
    assert np.all(np.isnan(d[2])) and np.all(np.isnan(p[2]))


def test_time_average_is_trapezoid_over_duration():
    """avg y = (1/T) integral y dt by the trapezoid rule."""
    t = np.linspace(0.0, 2.0, 5)
    y = t**2
    expected = np.sum((y[1:] + y[:-1]) / 2 * np.diff(t)) / 2.0
    assert time_average(y, t) == pytest.approx(expected)
    assert time_average(np.ones(5), t) == pytest.approx(1.0)
