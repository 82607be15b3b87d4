"""A run's summary counts a single only where the part reached the tray."""

from twin.cell.outcome import CycleResult, Outcome
from twin.cell.run import RunSummary, delivered_single, success_rate
from twin.cli.common import print_summary


def _cycle(i: int, outcome: Outcome, delivered: int | None, sim_s: float = 10.0) -> CycleResult:
    return CycleResult(cycle=i, outcome=outcome, reason=None, n_lifted=1, grasp_rank=0,
                       candidates_tried=1, capture_ms=0.0, plan_ms=0.0, motion_ms=0.0,
                       execute_s=0.0, sim_s=sim_s, cycle_s=1.0, tries=1, delivered=delivered)


def test_a_single_whose_part_left_the_tray_is_no_delivery(capsys):
    """A verdict of one with no new part in the tray (it fell out of the hand or bounced out)
    once counted as a delivered single, so a pile of 10 could give 11."""
    results = (_cycle(0, "success", 1), _cycle(1, "success_after_retry", 0),
               _cycle(2, "success_after_retry", 1), _cycle(3, "returned_to_bin", 0))
    summary = RunSummary(results=results, stop_reason="bin empty")
    assert [delivered_single(r) for r in results] == [True, False, True, False]
    assert summary.singles == 2 and summary.lost_singles == 1
    assert summary.robot_s_per_single == 40.0 / 2
    assert success_rate(results) == 0.5
    print_summary(summary, "pick")
    assert "singles not in tray" in capsys.readouterr().out


def test_a_real_cell_with_no_oracle_goes_by_the_verdict(capsys):
    results = (_cycle(0, "success", None), _cycle(1, "multi_pick", None))
    summary = RunSummary(results=results, stop_reason="bin empty")
    assert summary.singles == 1 and summary.lost_singles == 0
    print_summary(summary, "pick")
    assert "singles not in tray" not in capsys.readouterr().out
