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


class _Scripted:
    """``run_picks``' cycles: the given outcomes in turn."""

    def __init__(self, outcomes: list[Outcome]) -> None:
        self.outcomes = outcomes

    def run_once(self, cycle: int) -> CycleResult:
        return _cycle(cycle, self.outcomes[cycle], None)

    def interrupted(self, cycle: int) -> CycleResult:
        return _cycle(cycle, "fault", None)


def test_a_run_that_stops_with_parts_it_cannot_pick_counts_an_operator_stop():
    """Three unreachable cycles in a row stop the run with parts in the bin: a person must
    come, as after a fault, so the stop counts; a run that ends as planned is no stop."""
    from twin.cell.run import run_picks

    stuck = run_picks(_Scripted(["success", "unreachable", "unreachable", "unreachable"]), 10)
    assert stuck.stopped_for_operator and stuck.operator_stops == 1
    assert "needs an operator" in stuck.stop_reason
    done = run_picks(_Scripted(["success"]), 1)
    assert not done.stopped_for_operator and done.operator_stops == 0


def test_two_arms_count_one_operator_visit_per_stop_and_none_for_an_emptied_bin():
    """Both arms: the left arm stops for parts it cannot pick while the right one faults: one
    visit, counted by the fault; the left stops so but the right empties the bin: none."""
    from twin.cell.both_arms import SharedRun, merge_summaries

    stuck = RunSummary(results=(_cycle(0, "unreachable", None),), stop_reason="3 failed",
                       stopped_for_operator=True)
    fault = RunSummary(results=(_cycle(1, "fault", None),), stop_reason="fault in cycle 1")
    emptied = RunSummary(results=(_cycle(1, "success", None),), stop_reason="bin empty")
    both = merge_summaries({"larm": stuck, "rarm": fault}, 20.0, SharedRun(max_cycles=20))
    assert both.operator_stops == 1 and not both.stopped_for_operator
    done = merge_summaries({"larm": stuck, "rarm": emptied}, 20.0, SharedRun(max_cycles=20))
    assert done.operator_stops == 0
    alone = merge_summaries({"larm": stuck, "rarm": stuck}, 20.0, SharedRun(max_cycles=20))
    assert alone.operator_stops == 1
