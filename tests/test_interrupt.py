"""Ctrl-C in the middle of a sim run: the robot stops, the recording closes, the summary is
written with stop_reason "interrupted", the table prints, and the exit code is 130."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

pytestmark = pytest.mark.slow


def test_ctrl_c_mid_run_writes_the_summary_and_exits_130(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "twin.cli.main", "pick", "--cycles", "10", "--no-verify",
         "--logs", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env, cwd=Path(__file__).parents[1])
    deadline = time.monotonic() + 900  # generous: two sim cycles on a busy CI machine
    while not list(tmp_path.glob("*/cycle_0001.rrd")):  # the second cycle has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=600)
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


def test_a_ctrl_c_swallowed_inside_a_cycle_still_stops_the_run_after_it():
    # a native call that checks signals (a rerun flush can) may swallow the KeyboardInterrupt;
    # the run loop must still stop, after the cycle, as interrupted
    from twin.cell.run import INTERRUPTED, run_picks

    class Cycle:
        ran: list[int] = []

        def run_once(self, i):
            self.ran.append(i)
            if i == 1:
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    time.sleep(0.01)  # the handler runs here and raises
                except KeyboardInterrupt:
                    pass  # swallowed, as a library might
            return SimpleNamespace(outcome="success", reason=None)

        def interrupted(self, i):
            return SimpleNamespace(outcome="fault", reason="interrupted by the operator")

    cycle = Cycle()
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN when the suite runs as a background job
    summary = run_picks(cycle, 10)  # type: ignore[arg-type]  # duck-typed stand-in
    assert summary.stop_reason == INTERRUPTED and cycle.ran == [0, 1]
    assert summary.results[-1].reason == "interrupted by the operator"
    assert signal.getsignal(signal.SIGINT) is before  # handler restored
