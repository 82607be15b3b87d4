"""``twin bench --out`` and ``twin pile --out``: bad folders, a second run, other settings
(issue 23.12, 23.14, 23.15): one-line errors before any job runs, no duplicate journal lines."""

import json
import logging

import pytest

from twin.bench.bench import trials_for
from twin.bench.sweep import JOURNAL, OtherSettingsError, run_sweep, trial_key
from twin.cli.main import main
from twin.scale.engine import EngineConfig
from twin.scale.journal import Journal

TINY = ["bench", "--piles", "c", "--methods", "graspability", "--trials", "1", "--picks", "1",
        "--count", "3"]


def _one_error(caplog) -> str:
    (line,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert "\n" not in line and "Traceback" not in line
    return line


@pytest.mark.parametrize("command", ["bench", "pile"])
def test_an_out_that_is_a_file_or_under_one_is_one_line(command, tmp_path, caplog):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = TINY if command == "bench" else ["pile", "--count", "3"]
    for out, match in ((blocker, "is a file, not a folder"), (blocker / "sub", "cannot write")):
        caplog.clear()
        with caplog.at_level(logging.ERROR):
            assert main([*argv, "--out", str(out)]) == 2
        assert match in _one_error(caplog) and str(out) in _one_error(caplog)


def test_a_second_bench_into_a_busy_out_is_refused_at_once(tmp_path, caplog):
    with Journal(tmp_path / JOURNAL).locked(), caplog.at_level(logging.ERROR):
        assert main([*TINY, "--out", str(tmp_path)]) == 2
    assert "in use by another run" in _one_error(caplog)
    assert not (tmp_path / JOURNAL).exists()  # no job ran, no line written


def test_trials_of_other_settings_are_not_dropped_without_force(tmp_path, caplog):
    journal = tmp_path / JOURNAL
    other = trials_for(["s"], ["topology"], 1, 1, 7)[0]
    journal.write_text(json.dumps({"key": trial_key(other), "value": []}) + "\n")
    with caplog.at_level(logging.ERROR):
        assert main([*TINY, "--out", str(tmp_path)]) == 2
    assert "1 trial(s) of other settings" in _one_error(caplog) and "--force" in _one_error(caplog)
    assert json.loads(journal.read_text())["key"] == trial_key(other)  # kept
    with pytest.raises(OtherSettingsError):
        run_sweep([], EngineConfig(), journal)
    with caplog.at_level(logging.WARNING):
        run_sweep([], EngineConfig(), journal, force=True)
    assert "dropping 1 trial(s) of other settings" in caplog.text
    assert journal.read_text() == ""


@pytest.mark.parametrize("flag", ["--count", "--trials", "--picks"])
def test_zero_counts_are_refused_at_parse_time(flag, capsys):
    argv = [a for a in TINY]
    argv[argv.index(flag) + 1] = "0"
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and flag in capsys.readouterr().err
