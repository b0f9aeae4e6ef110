"""Weights, per-instant normalisation and time averages (docs/method.md#normalisation-over-pairs)."""

from __future__ import annotations

import numpy as np
import pytest

from mag.exceptions import UsageError
from mag.inputs.weights import PRESETS, Preset, Weights, parse_weights
from mag.scoring.terms import ZERO, mag_index, normalise_over_pairs, rank_feasible, time_average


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


@pytest.mark.parametrize("spec,match", [
    ("0.5,0.5,0.5", "summing to 1"),
    ("-0.1,0.6,0.5", "expected non-negative weights"),
    ("heavy", "got 'heavy'; expected default"),
    (0.5, "got float; expected a preset name, 'W1,W2,W3' or three numbers"),
    ((0.5, None, 0.5), r"got \(0.5, None, 0.5\); expected three weights"),
    ((0.5, "0.25", 0.25), "expected three weights"),
    ((0.5, True, 0.5), "expected three weights"),
    ([0.25, 0.25, 0.25, 0.25], "expected three weights"),
])
def test_weight_errors_name_the_field(spec, match):
    """Every weight error is a UsageError on the field 'weights' with the value got and the one expected."""
    with pytest.raises(UsageError, match=match) as err:
        parse_weights(spec)
    assert err.value.field == "weights"
    assert str(err.value).startswith("weights: got ")


def test_a_zero_weight_is_allowed():
    """Non-negative, not positive: (1, 0, 0) ranks by CN alone."""
    assert Weights(1.0, 0.0, 0.0).as_tuple() == (1.0, 0.0, 0.0)
    assert parse_weights("0,0,1").as_tuple() == (0.0, 0.0, 1.0)


def test_mag_index_is_the_weighted_sum():
    """MAG = W1 C + W2 D + W3 R (eq. 11): 0.2 * 0.5 + 0.3 * 0.25 + 0.5 * 0.8 = 0.575, by hand."""
    got = mag_index(np.array([0.5, 1.0]), np.array([0.25, 0.0]), np.array([0.8, 0.5]), Weights(0.2, 0.3, 0.5))
    np.testing.assert_allclose(got, [0.575, 0.45], rtol=1e-14)


def test_rank_feasible_orders_by_value_then_index_and_skips_infeasible():
    """Highest first; the tie 0.5/0.5 keeps the lower index first; the infeasible 9.0 is not ranked."""
    feasible = np.array([True, False, True, True, True])
    values = np.array([0.5, 9.0, 0.7, 0.5, 0.1])
    assert rank_feasible(feasible, values).tolist() == [2, 0, 3, 4]


def test_time_average_over_an_interval_not_starting_at_zero():
    """avg of y = t over [1, 3] is 2 (the duration is t_K - t_0 = 2 s, not t_K + t_0)."""
    t = np.linspace(1.0, 3.0, 5)
    assert time_average(t, t) == pytest.approx(2.0, rel=1e-14)


def test_zero_rule_applies_at_and_below_the_threshold():
    """D_max, P_max at or below 1e-12 count as zero: d = 0, p = 1 exactly, even when the values are not 0."""
    D = np.array([[ZERO, 0.5 * ZERO, 2.0]])
    P = np.array([[ZERO, 0.5 * ZERO, 4.0]])
    d, p = normalise_over_pairs(D, P, np.array([True]))
    np.testing.assert_array_equal(d, [[0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(p, [[1.0, 1.0, 0.0]])


def test_zero_rule_divides_nothing_by_zero():
    """All-zero D and P (a rest-to-rest instant) normalise without any 0/0 (no floating-point warning)."""
    zeros = np.zeros((2, 3))
    with np.errstate(all="raise"):
        d, p = normalise_over_pairs(zeros, zeros, np.array([True, True]))
    np.testing.assert_array_equal(d, 0.0)
    np.testing.assert_array_equal(p, 1.0)
