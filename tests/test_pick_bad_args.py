"""``twin pick`` refuses bad arguments in one line, before a pile is built or anything moves."""

import logging

import pytest

from twin.cli.main import main


@pytest.mark.parametrize("value", ["0", "-1"])
def test_max_failures_must_be_positive(value, capsys):
    with pytest.raises(SystemExit) as e:
        main(["pick", "--max-failures", value])
    assert e.value.code == 2 and "max-failures" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["-1", "two", "1.5"])
def test_clump_shakes_must_be_a_count(value, capsys):
    with pytest.raises(SystemExit) as e:
        main(["pick", "--clump-shakes", value])
    assert e.value.code == 2 and "clump-shakes" in capsys.readouterr().err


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


@pytest.mark.parametrize("url", ["garbage", "http://127.0.0.1:9876/proxy", "rerun+http://:1/x"])
def test_a_malformed_connect_url_is_refused_at_parse_time(url, capsys):
    """Issue 23.10: before, `--connect garbage` gave a traceback."""
    with pytest.raises(SystemExit) as e:
        main(["pick", "--connect", url])
    assert e.value.code == 2 and "expected rerun+http://HOST:PORT/proxy" in capsys.readouterr().err


def test_connect_to_nothing_fails_before_the_run_in_one_line(tmp_path, caplog):
    """Issue 23.10: before, a traceback after 20 s, a .rrd.partial and no summary.json."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with caplog.at_level(logging.ERROR):
        code = main(["pick", "--cycles", "1", "--logs", str(tmp_path), "--connect",
                     f"rerun+http://127.0.0.1:{port}/proxy"])
    assert code == 2
    (line,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert f"nothing listens at 127.0.0.1:{port}" in line and "written either way" in line
    assert not list(tmp_path.rglob("*.partial"))


def test_the_viewer_is_found_beside_the_interpreter_without_path(monkeypatch):
    """Issue 23.10: `--view` looked only on PATH, though the venv's bin/rerun exists."""
    import sys
    from pathlib import Path

    from twin.cli.pick import viewer_executable

    monkeypatch.setenv("PATH", "/nonexistent")
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file():
        assert viewer_executable() == beside
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    with pytest.raises(ValueError, match="--view needs the rerun viewer"):
        viewer_executable()


def test_a_full_disk_under_logs_is_one_error_and_the_summary_still_prints(tmp_path, capsys,
                                                                          caplog):
    """Issue 23.11: before, the rerun file-writer's traceback and no summary. A 256 KiB
    tmpfs is the full disk (needs root and mount rights; skipped elsewhere)."""
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        with caplog.at_level(logging.ERROR):
            code = main(["pick", "--cycles", "3", "--no-verify", "--logs", str(disk / "logs")])
        out = capsys.readouterr().out
        errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
        assert "stopped: recording failed: cannot write the recording" in out, out
        assert "a full disk?" in out and "outcome" in out  # the table printed
        assert any("summary not written" in e or "cannot write" in e for e in errors) or \
            (next((disk / "logs").iterdir()) / "summary.json").exists()
        assert code in (0, 1, 2)
    finally:
        subprocess.run(["umount", str(disk)], check=False)
