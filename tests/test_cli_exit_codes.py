"""``twin``'s exit codes: 2 for a usage error only; a bug shows its traceback and exits 1."""

from __future__ import annotations

import json
import logging
import shutil

import pytest

import twin.cli.pile
from drivers.errors import DriverError
from planner.layout import default_cell_file, load_cell_layout
from twin.cli.main import EXIT_FAILED, EXIT_USAGE, main


def test_a_bad_cell_file_is_a_usage_error(tmp_path, caplog):
    bad = tmp_path / "cell.toml"
    bad.write_text("[table]\ncenter_xy_m = [0.5]\n")
    with caplog.at_level(logging.ERROR, logger="twin"):
        assert main(["pick", "--cell", str(bad), "--logs", str(tmp_path / "logs")]) == EXIT_USAGE
    (line,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert str(bad) in line and "Traceback" not in caplog.text
    assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").iterdir())


def test_bad_option_values_are_usage_errors(tmp_path):
    with pytest.raises(SystemExit) as parse_error:  # refused by argparse itself: exit 2
        main(["bench", "--trials", "0", "--out", str(tmp_path)])
    assert parse_error.value.code == EXIT_USAGE
    assert main(["pick", "--driver", "nextage", "--host", "robot-pc", "--port", "70000",
                 "--logs", str(tmp_path)]) == EXIT_USAGE


def test_an_unexpected_exception_prints_its_traceback_and_exits_1(monkeypatch, capsys):
    def bug(args):  # a bug inside a subcommand, not a usage error
        return {}["missing key"]

    monkeypatch.setattr(twin.cli.pile, "run_pile", bug)
    assert main(["pile"]) == EXIT_FAILED
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "KeyError: 'missing key'" in err


def test_a_typed_failure_while_running_is_one_line_and_exits_1(monkeypatch, capsys):
    def lost(args):
        raise DriverError("connection to the robot PC lost")

    monkeypatch.setattr(twin.cli.pile, "run_pile", lost)
    assert main(["pile"]) == EXIT_FAILED
    err = capsys.readouterr().err
    assert "connection to the robot PC lost" in err and "Traceback" not in err


@pytest.mark.slow
def test_the_cell_file_goes_into_the_summary(tmp_path):
    cell = tmp_path / "my-cell.toml"
    shutil.copy(default_cell_file(), cell)
    logs = tmp_path / "logs"
    assert main(["pick", "--cell", str(cell), "--cycles", "1", "--count", "3", "--no-verify",
                 "--method", "graspability", "--logs", str(logs)]) == 0
    (run,) = [p for p in logs.iterdir() if p.is_dir()]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["cell"] == load_cell_layout(cell).to_dict() and summary["verify"] is False
