"""The staging spot's reach (benchmarks/staging_reach.py): the leans bring in what the top-down
hand cannot reach, on the shipped layout."""

from benchmark_module import load_benchmark

from twin.cell.recovery import RecoveryConfig


def test_the_leans_reach_most_of_the_left_staging_area_where_top_down_does_not():
    """On a 4 cm grid at 2 yaws: the left hand's top-down grasps miss the far edge of its
    watched area; with the default leans at least 85 % of the grasps are reached, and every
    one reached top-down still is."""
    mod = load_benchmark("staging_reach")
    top_only = mod.reach("larm", 0.04, 2, (0.0,))
    leaned = mod.reach("larm", 0.04, 2, RecoveryConfig().spot_leans)
    assert top_only.pairs == leaned.pairs > 0
    assert top_only.top_down == leaned.top_down == top_only.leaned
    assert top_only.top_down < 0.85 * leaned.pairs <= leaned.leaned
