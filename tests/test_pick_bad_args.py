"""``twin pick`` refuses bad arguments in one line, before a pile is built or anything moves."""

import logging

import pytest

from twin.cli.main import main


@pytest.mark.parametrize("value", ["0", "-1"])
def test_max_failures_must_be_positive(value, capsys):
    with pytest.raises(SystemExit) as e:
        main(["pick", "--max-failures", value])
    assert e.value.code == 2 and "max-failures" in capsys.readouterr().err


def test_a_model_for_a_method_that_does_not_use_one_is_refused(tmp_path, caplog):
    model = tmp_path / "model.pt"
    model.write_bytes(b"\0")
    with caplog.at_level(logging.ERROR):
        assert main(["pick", "--method", "topology", "--model", str(model),
                     "--logs", str(tmp_path)]) == 2
    assert "only used by --method cnn" in caplog.text
    assert not any(p.is_dir() for p in tmp_path.iterdir())  # no run folder: nothing ran


def test_logs_under_a_file_fails_before_the_pile_is_built(tmp_path, caplog):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with caplog.at_level(logging.ERROR):
        assert main(["pick", "--logs", str(blocker / "logs")]) == 2
    assert "cannot write recordings" in caplog.text and "pile" not in caplog.text.lower()


def test_a_garbage_model_file_is_one_line(tmp_path, caplog):
    pytest.importorskip("torch")
    model = tmp_path / "model.pt"
    model.write_text("not a checkpoint\n" * 50)
    with caplog.at_level(logging.ERROR):
        assert main(["pick", "--method", "cnn", "--model", str(model),
                     "--logs", str(tmp_path)]) == 2
    (line,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert "not a readable PyTorch checkpoint" in line and "\n" not in line


def test_runs_started_in_the_same_second_get_their_own_folders(tmp_path):
    from twin.cell.run import new_run_dir
    from twin.cell.run_config import PickRunConfig

    cfg = PickRunConfig(logs=tmp_path)
    folders = {new_run_dir(cfg, "mixed")[1] for _ in range(3)}
    assert len(folders) == 3 and all(f.is_dir() for f in folders)


@pytest.mark.parametrize("value", ["1e9", "inf", "nan", "0", "-0.5", "2.5", "soon"])
def test_the_joint_state_watchdog_cannot_be_switched_off(value, capsys):
    """Issue 23.8: --state-max-age is bounded to 0.02..2 s at parse time."""
    with pytest.raises(SystemExit) as e:
        main(["pick", "--state-max-age", value])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "argument --state-max-age" in err and "watchdog" in err


def test_the_watchdog_range_itself_parses():
    from twin.cli.main import build_parser

    for value in ("0.02", "0.5", "2"):
        args = build_parser().parse_args(["pick", "--state-max-age", value])
        assert args.state_max_age == float(value)


def test_the_summary_table_names_tries_per_cycle_and_prints_no_nan(capsys):
    """Issue 23.15: "tries per pick" was per cycle, faults included; an interrupted run
    (no planned cycle) printed "nan ms"."""
    from twin.cell.cycle import CycleResult
    from twin.cell.run import INTERRUPTED, RunSummary
    from twin.cli.common import print_summary

    stopped = CycleResult(cycle=0, outcome="fault", reason="interrupted by the operator",
                          n_lifted=None, grasp_rank=None, candidates_tried=0, capture_ms=0.0,
                          plan_ms=0.0, motion_ms=0.0, execute_s=0.0, sim_s=0.0, cycle_s=1.5,
                          tries=2)
    print_summary(RunSummary(results=(stopped,), stop_reason=INTERRUPTED), "pick")
    out = capsys.readouterr().out
    assert "nan" not in out and "n/a ms" in out
    assert "tries per pick" not in out and "tries per cycle" in out and "faults included" in out
