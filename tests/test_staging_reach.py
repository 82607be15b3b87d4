"""The staging spot's reach (benchmarks/staging_reach.py): the leans bring in what the top-down
hand cannot reach, on the shipped layout."""

from benchmark_module import load_benchmark

from twin.cell.poses import staging_config
from twin.cell.recovery import RecoveryConfig


def test_the_leans_reach_most_of_the_left_staging_area_where_top_down_does_not():
    """On a 4 cm grid at 2 yaws: the left hand's top-down grasps miss the far edge of its
    watched area; with the default leans at least 85 % of the grasps are reached, and every
    one reached top-down still is."""
    mod = load_benchmark("staging_reach")
    spot = staging_config("larm")
    rect, z = spot.watched_rects[0], spot.surface_z + mod.GRASP_OVER_TABLE
    top_only = mod.reach("larm", 0.04, 2, (0.0,), rect, z)
    leaned = mod.reach("larm", 0.04, 2, RecoveryConfig().spot_leans, rect, z)
    assert top_only.pairs == leaned.pairs > 0
    assert top_only.top_down == leaned.top_down == top_only.leaned
    assert top_only.top_down < 0.85 * leaned.pairs <= leaned.leaned


def test_the_bin_leans_reach_the_bins_far_band():
    """On a 4 cm grid over the bin's far band (x > 0.62 m) at 2 yaws: the bin's leans reach
    grasps the top-down hand cannot, and lose none it can."""
    mod = load_benchmark("staging_reach")
    from planner.layout import default_cell_layout

    box = default_cell_layout().bin
    far = ((0.665, box.center_xy[1]), (0.045, box.inner_half[1] - mod.BIN_WALL_MARGIN))
    z = box.floor_z + mod.GRASP_OVER_TABLE
    top_only = mod.reach("larm", 0.04, 2, (0.0,), far, z)
    leaned = mod.reach("larm", 0.04, 2, RecoveryConfig().bin_leans, far, z)
    assert top_only.pairs == leaned.pairs > 0
    assert top_only.top_down == leaned.top_down == top_only.leaned
    assert leaned.leaned > top_only.top_down
