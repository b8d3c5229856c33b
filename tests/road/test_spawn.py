"""Start positions: pure sampling, no SUMO."""

from __future__ import annotations

import numpy as np
import pytest

from ttc_sumo.road.spawn import positions_in_lane, split_lanes


def _split_lanes_reference(n: int, n_lanes: int, capacity: int, rng: np.random.Generator) -> np.ndarray:
    """The original formulation; every committed episode was started with its draws."""
    counts = np.zeros(n_lanes, dtype=int)
    for _ in range(n):
        counts[rng.choice(np.flatnonzero(counts < capacity))] += 1
    return counts


@pytest.mark.parametrize("n_lanes,capacity,n", [(1, 5, 5), (2, 3, 6), (2, 20, 11), (3, 2, 4), (4, 1, 0)])
def test_split_lanes_draws_exactly_like_the_reference(n_lanes, capacity, n):
    for seed in range(300):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        assert np.array_equal(split_lanes(n, n_lanes, capacity, a), _split_lanes_reference(n, n_lanes, capacity, b))
        assert a.random() == b.random()  # and leaves the generator in the same state


def test_split_lanes_respects_capacity_and_count():
    counts = split_lanes(6, 2, 3, np.random.default_rng(0))
    assert counts.tolist() == [3, 3]  # full: the only way to place 6 at 3 per lane


def test_positions_keep_the_spacing_inside_the_margins():
    # 4 cars, 15 m apart, in [10, 90]: slack 80 - 45 = 35 m
    p = positions_in_lane(4, 100.0, 10.0, 15.0, np.random.default_rng(1))
    assert np.all(np.diff(p) >= 15.0 - 1e-9) and p[0] >= 10.0 and p[-1] <= 90.0
    with pytest.raises(ValueError, match="do not fit"):
        positions_in_lane(7, 100.0, 10.0, 15.0, np.random.default_rng(1))  # needs 90 m of 80
