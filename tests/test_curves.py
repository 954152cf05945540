"""One rule for curves over seeds: values worked out by hand."""

from __future__ import annotations

import pytest

from sb3_cheetah.curves import aggregate


def test_same_steps_mean_and_band() -> None:
    band = aggregate([[(0, 1.0), (10, 3.0)], [(0, 3.0), (10, 7.0)], [(0, 2.0), (10, 2.0)]])
    assert band is not None and band.seeds == 3
    assert band.steps == [0, 10] and band.mean == [2.0, 4.0] and band.low == [1.0, 2.0] and band.high == [3.0, 7.0]


def test_common_range_only_and_interpolation_between_logged_steps() -> None:
    # Seed A logs every 10 steps from 0 to 30; seed B logs at 10 and 30 only: the band covers 10..30 at B's steps,
    # and A's values there are its own.
    a = [(0, 0.0), (10, 10.0), (20, 20.0), (30, 30.0)]
    b = [(10, 0.0), (30, 10.0)]
    band = aggregate([a, b])
    assert band is not None and band.steps == [10, 30]
    assert band.mean == [5.0, 20.0] and band.low == [0.0, 10.0] and band.high == [10.0, 30.0]
    # seed B interpolated at A's step 20 would be 5.0: with B as the sparser curve, step 20 is not on the grid
    assert 20 not in band.steps


@pytest.mark.parametrize("curves", [[], [[]], [[(0, 1.0), (5, 1.0)], [(10, 2.0), (20, 2.0)]]])
def test_nothing_in_common_is_none(curves: list) -> None:
    assert aggregate(curves) is None
