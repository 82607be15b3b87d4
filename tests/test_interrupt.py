"""Ctrl-C in the middle of a sim run: the robot stops, the recording closes, the summary is
written with stop_reason "interrupted", the table prints, and the exit code is 130."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def test_ctrl_c_mid_run_writes_the_summary_and_exits_130(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "twin.cli.main", "pick", "--cycles", "10", "--no-verify",
         "--logs", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env, cwd=Path(__file__).parents[1])
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("*/cycle_0001.rrd")):  # the second cycle has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    (run,) = tmp_path.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted"
    assert summary["cycles"][-1]["reason"] == "interrupted by the operator"
    assert "stopped: interrupted" in out
    rerun = Path(sys.executable).parent / "rerun"
    for rrd in sorted(run.glob("cycle_*.rrd")):
        check = subprocess.run([str(rerun), "rrd", "verify", str(rrd)], capture_output=True)
        assert check.returncode == 0, (rrd.name, check.stderr)
