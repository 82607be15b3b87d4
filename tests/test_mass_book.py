"""The part masses a cell learns from its own single lifts (planner.verify.mass_book)."""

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
