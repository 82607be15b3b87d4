"""The learned part masses kept between runs (twin.cell.mass_file, ``twin pick --masses``)."""

import json
import logging

import pytest

from planner.verify.load import LoadConfig, judge_load
from planner.verify.mass_book import PartMassBook
from twin.cell.mass_file import read_masses, write_masses
from twin.cli.main import main

C, S = 0.0245, 0.0598  # kg: the C-ring's and the S-hook's nominal masses
MIXED = LoadConfig(part_masses=(C, S))


def _learned() -> PartMassBook:
    book = PartMassBook(MIXED)
    for p in (0.0244, 0.0246, 0.0245, 0.0597, 0.0600, 0.0602):
        book.add(p)
    return book


def test_a_written_book_reads_back_with_the_same_verdicts(tmp_path):
    path = tmp_path / "masses.json"
    write_masses(path, {"larm": _learned()})
    again = PartMassBook(MIXED)
    assert read_masses(path, {"larm": again}) is None
    assert again.samples == _learned().samples
    assert again.learned_window(1) == _learned().learned_window(1)
    assert again.judge(judge_load(0.0601, MIXED)).sure  # an S-hook: surely one, by weight
    # a pile that lists its kinds the other way round takes the same masses, by kind
    turned = PartMassBook(LoadConfig(part_masses=(S, C)))
    assert read_masses(path, {"larm": turned}) is None
    assert turned.learned_window(0) == again.learned_window(1)
    assert not list(tmp_path.glob("*.tmp"))  # written whole, then renamed


def test_a_missing_file_or_no_path_leaves_the_book_empty(tmp_path):
    book = PartMassBook(MIXED)
    assert read_masses(tmp_path / "none.json", {"larm": book}) is None
    assert read_masses(None, {"larm": book}) is None
    assert book.samples == {}


def test_each_arm_keeps_its_own_record(tmp_path):
    path = tmp_path / "masses.json"
    write_masses(path, {"larm": _learned()})
    right = PartMassBook(MIXED)
    right.add(0.0599)
    write_masses(path, {"rarm": right})  # the left arm's record stays
    left, r2 = PartMassBook(MIXED), PartMassBook(MIXED)
    assert read_masses(path, {"larm": left, "rarm": r2}) is None
    assert left.samples == _learned().samples and r2.samples == {1: [0.0599]}


def test_a_file_of_another_part_set_is_refused_in_one_line(tmp_path):
    path = tmp_path / "masses.json"
    write_masses(path, {"larm": PartMassBook(LoadConfig(part_masses=(C, 0.070)))})
    book = PartMassBook(MIXED)
    reason = read_masses(path, {"larm": book})
    assert reason is not None and "\n" not in reason
    assert "another part set" in reason and "70.0" in reason and str(path) in reason
    assert book.samples == {}


@pytest.mark.parametrize("text", ["{not json", '{"format": 7, "arms": {}}', "[]",
                                  '{"format": 1, "arms": {"larm": {"kinds": ['
                                  '{"nominal_kg": 0.0245, "samples_kg": [-1.0]}, '
                                  '{"nominal_kg": 0.0598, "samples_kg": []}]}}}',
                                  '{"format": 1, "arms": {"larm": {"kinds": ['
                                  '{"nominal_kg": 0.0245, "samples_kg": [0.02]}]}}}',
                                  '{"format": 1, "arms": {"larm": {"samples_kg": {}}}}'])
def test_a_broken_file_is_refused_and_the_book_stays_empty(tmp_path, text):
    path = tmp_path / "masses.json"
    path.write_text(text)
    book = PartMassBook(MIXED)
    reason = read_masses(path, {"larm": book})
    assert reason is not None and str(path) in reason and "\n" not in reason
    assert book.samples == {}


@pytest.mark.slow
def test_twin_pick_leaves_its_masses_and_refuses_a_file_of_other_parts(tmp_path, caplog):
    path, logs = tmp_path / "masses.json", tmp_path / "logs"
    argv = ["pick", "--cycles", "2", "--count", "4", "--seed", "3", "--logs", str(logs),
            "--masses", str(path)]
    assert main(argv) in (0, 1)
    record = json.loads(path.read_text())["arms"]["larm"]
    n_samples = sum(len(k["samples_kg"]) for k in record["kinds"])
    assert n_samples, "a verified run weighs its lifts: some single was filed"
    # the same run again starts from them, and leaves at least as many samples
    assert main(argv) in (0, 1)
    again = json.loads(path.read_text())["arms"]["larm"]["kinds"]
    assert sum(len(k["samples_kg"]) for k in again) >= n_samples
    record["kinds"][1]["nominal_kg"] = 0.070
    path.write_text(json.dumps({"format": 1, "arms": {"larm": record}}))
    with caplog.at_level(logging.ERROR):
        assert main([*argv, "--logs", str(tmp_path / "refused")]) == 2
    assert "another part set" in caplog.text
    (run,) = (tmp_path / "refused").iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stop_reason"].startswith("refused before the first cycle")
    assert not list(run.glob("cycle_*.rrd"))  # nothing picked
