"""The part masses a cell learns from its own single lifts (planner.verify.mass_book)."""

import dataclasses

import pytest

from planner.verify.load import LoadConfig, judge_load
from planner.verify.mass_book import PartMassBook

C, S = 0.0245, 0.0598  # kg: the C-ring's and the S-hook's nominal masses
MIXED = LoadConfig(part_masses=(C, S))


def _learned(c=(0.0244, 0.0246, 0.0245), s=(0.0597, 0.0600, 0.0602)):
    book = PartMassBook(MIXED)
    for p in (*c, *s):
        book.add(p)
    return book


def test_the_nominal_rule_leaves_one_s_hook_and_two_c_rings_open():
    for payload in (S, 2 * C):
        r = judge_load(payload, MIXED)
        assert r.verdict == "one" and not r.sure


def test_with_learned_masses_an_s_hook_is_surely_one_and_two_c_rings_several():
    book = _learned()
    assert book.learned_window(0) is not None and book.learned_window(1) is not None
    s_hook = book.judge(judge_load(0.0601, MIXED))
    assert s_hook.verdict == "one" and s_hook.sure and s_hook.learned
    assert "learned part masses" in s_hook.describe()
    pair = book.judge(judge_load(2 * C, MIXED))
    assert pair.verdict == "several" and pair.learned


def test_until_enough_samples_agree_nothing_changes():
    book = PartMassBook(MIXED)
    book.add(0.0598)
    book.add(0.0600)  # two S-hooks, needed 3
    r = judge_load(0.0599, MIXED)
    assert book.judge(r) == r
    book.add(0.0450)  # a third that disagrees (15 % off): still not learned
    assert book.learned_window(1) is None


def test_a_payload_between_the_windows_is_left_to_the_camera():
    book = _learned()
    r = judge_load(0.0540, MIXED)  # neither an S-hook (56-64 g) nor two C-rings (46-52 g)
    assert book.judge(r) == r


def test_the_nominal_verdicts_are_never_overridden():
    book = _learned()
    for payload in (0.005, 0.0245, 0.120):  # none, surely one, several
        r = judge_load(payload, MIXED)
        assert book.judge(r) == r


def test_an_unlearned_kind_keeps_its_nominal_window_in_the_combinations():
    book = _learned(c=())  # S learned, C never seen: two C-rings may weigh 37-61 g
    r = book.judge(judge_load(0.0600, MIXED))
    assert not r.sure  # 60 g is also two heavy C-rings at the top of their spread


def test_one_odd_sample_unlearns_a_kind_and_a_new_batch_replaces_the_old_one():
    book = _learned()
    book.add(0.0460)  # 23 % lighter than the three before: they disagree
    assert book.learned_window(1) is None and len(book.samples[1]) == 4
    book.add(0.0462)
    book.add(0.0459)  # three of a lighter batch agree: the old samples go
    assert book.samples[1] == [0.0460, 0.0462, 0.0459]
    lo, hi = book.learned_window(1)
    assert lo < 0.0460 < hi < 0.0597
    book.clear()
    assert book.samples == {}


def test_a_payload_no_kind_explains_is_not_filed():
    book = PartMassBook(MIXED)
    assert book.add(0.040) is None and book.add(float("nan")) is None
    assert book.samples == {}


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="needed"):
        PartMassBook(MIXED, needed=1)
    with pytest.raises(ValueError, match="spread"):
        PartMassBook(MIXED, spread=0.3, max_spread=0.3)


def _s_hook_alone(learned: bool, max_gap: float | None = None,
                  drop_back_gap: float | None = None):
    """One verified cycle on an S-hook alone in the bin of a mixed cell (nominally "one,
    maybe": two C-rings weigh as much); with ``learned`` the book already holds three
    C-rings and three S-hooks of this batch. Returns the cycle's result and its events."""
    from heard import Heard
    from lone_s_hook import lone_s_hook_world

    from twin.cell.twin_wiring import twin_cycle
    from twin.sim.driver import SimDriver

    world = lone_s_hook_world()
    driver = SimDriver(world)
    driver.connect()
    heard = Heard()
    cycle = twin_cycle(world, driver, "topology-rerank", "larm", verify=True, observers=[heard])
    cfg = cycle.ops.cfg
    cycle.ops.cfg = dataclasses.replace(cfg, staging=dataclasses.replace(
        cfg.staging, load_max_gap=max_gap, load_drop_back_gap=drop_back_gap))
    book = cycle.ops.masses
    assert book is not None
    if learned:
        for payload in (0.0244, 0.0251, 0.0247, 0.0601, 0.0598, 0.0603):
            book.add(payload)
    result = cycle.run_once(0)
    return result, heard.events, book


@pytest.mark.parametrize("learned", [True, False])
def test_a_learned_s_hook_goes_to_the_tray_without_the_camera(learned):
    result, events, book = _s_hook_alone(learned)
    assert result.outcome == "success" and result.delivered == 1, result
    laid = any(e.startswith("staging check (laid)") for e in events)
    by_mass = any("by the learned part masses" in e and "one, surely" in e for e in events)
    assert laid is not learned and by_mass is learned, events
    if not learned:  # the camera counted one: the lift's payload is the book's first sample
        assert sum(len(s) for s in book.samples.values()) == 1


def test_a_load_held_wider_than_the_gap_limit_is_laid_down_though_surely_one():
    """With ``load_max_gap`` set (off by default), the learned S-hook weighs surely one, but
    closed wider than the limit it is held across its curls: it is laid down and counted
    instead, and still delivered."""
    result, events, _ = _s_hook_alone(True, max_gap=0.002)
    assert result.outcome == "success" and result.delivered == 1, result
    assert any("held across the part, not on a wire; lay down" in e for e in events), events
    assert any(e.startswith("staging check (laid)") for e in events), events


def test_a_part_held_wider_than_the_drop_back_gap_goes_back_into_the_bin():
    """With ``load_drop_back_gap`` set (off by default), every lift of the lone S-hook is
    wider than a 2 mm limit: each is opened over the bin at the lift, no transfer, and the
    cycle ends as returned_to_bin after its tries, the part back in the bin."""
    result, events, _ = _s_hook_alone(True, drop_back_gap=0.002)
    assert result.outcome == "returned_to_bin" and result.delivered == 0, result
    assert sum("held across its curls" in e and "wider than 2 mm" in e for e in events) >= 2
    assert not any(e.startswith("staging check (laid)") for e in events), events
    assert not any("to the tray" in e for e in events), events


def test_the_switch_reaches_the_load_check():
    from twin.cell.twin_wiring import twin_cycle
    from twin.sim.driver import SimDriver
    from twin.sim.world import TwinWorld

    world = TwinWorld(["c_shape", "s_shape"])
    drv = SimDriver(world)
    on = twin_cycle(world, drv, "graspability", "larm", verify=True)
    off = twin_cycle(world, drv, "graspability", "larm", verify=True, learned_masses=False)
    assert on.ops.masses is not None and off.ops.masses is None
    assert off.ops.cfg.load is not None and not off.ops.cfg.load.learn_masses


def test_twin_pick_takes_the_switch():
    from twin.cli.main import build_parser
    from twin.cli.pick import run_config

    parse = build_parser().parse_args
    assert run_config(parse(["pick"])).learned_masses
    assert not run_config(parse(["pick", "--no-learned-masses"])).learned_masses
