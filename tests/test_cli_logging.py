"""The twin command's INFO lines reach stderr once each (issue 14.6: absl configures the root
logger at import, so basicConfig(INFO) alone printed nothing)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def twin(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "twin.cli.main", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd, env={**env, "PYTHONPATH": str(ROOT)})


@pytest.mark.render
@pytest.mark.parametrize("verbose", [False, True])
def test_info_lines_print_exactly_once(tmp_path, verbose):
    out = twin(*(["-v"] if verbose else []), "pile", "--parts", "c", "--count", "2",
               "--width", "64", "--height", "48", "--out", str(tmp_path / "p"), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "poured in" in ln]
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("INFO twin.cli.pile: pile c x2 seed 0 poured in")


def test_configure_logging_twice_adds_no_second_handler(caplog):
    import logging

    from twin.cli.main import PROJECT_LOGGERS, configure_logging

    loggers = [logging.getLogger(n) for n in PROJECT_LOGGERS]
    saved = [(lg.handlers[:], lg.level) for lg in loggers]
    try:
        configure_logging()
        configure_logging(verbose=True)
        for logger in loggers:
            ours = [h for h in logger.handlers if getattr(h, "_twin_cli", False)]
            assert len(ours) == 1 and logger.level == logging.DEBUG
        configure_logging()
        assert logging.getLogger("drivers").level == logging.INFO
        logging.getLogger("twin.x").info("still captured")
        assert "still captured" in caplog.text  # capture handlers on the root still see it
    finally:
        for logger, (handlers, level) in zip(loggers, saved, strict=True):
            logger.handlers[:] = handlers
            logger.setLevel(level)
