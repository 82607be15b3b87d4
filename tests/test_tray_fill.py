"""benchmarks/tray_fill.py: deliveries into a filling tray, and the before/after comparison."""

import pytest
from benchmark_module import load_benchmark


def _row(seed, out):
    return {"seed": seed, "part": 0, "kind": "s", "fill_before": 0, "outcomes": ["success"],
            "in_tray": 1, "lost": len(out), "hanging": 0, "on_staging": 0, "out_xyz": out}


def test_a_lost_part_is_counted_once_and_trials_are_paired_by_seed():
    mod = load_benchmark("tray_fill")
    table, floor = [0.45, 0.49, 0.914], [0.45, 0.66, 0.02]
    before = [_row(1, [table]), _row(1, [table]), _row(2, [floor]), _row(3, [])]
    after = [_row(1, []), _row(2, [floor]), _row(3, [table])]
    lost, on_floor, n = mod.lost_per_trial(before)
    assert lost == {1: 1, 2: 1, 3: 0} and on_floor == {1: 0, 2: 1, 3: 0} and n == 4
    text = mod.compare(before, after)
    assert "before: 2 lost (1 on the floor) in 4 deliveries" in text
    assert "after: 2 lost (1 on the floor) in 3" in text
    assert "after better in 1, worse in 1" in text


@pytest.mark.slow
def test_a_short_trial_delivers_into_the_tray_and_reports_every_delivery():
    mod = load_benchmark("tray_fill")
    rows = mod.run_trial(84000, 2)
    assert [r["part"] for r in rows] == [0, 1]
    assert rows[-1]["in_tray"] == 2 and rows[0]["fill_before"] == 0
    assert rows[1]["fill_before"] == 1
    assert all(r["lost"] == 0 and r["hanging"] == 0 for r in rows)
