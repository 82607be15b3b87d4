"""``twin pick --connect URL`` streams every cycle live; the .rrd files are still written.

Headless: a rerun process that saves whatever it receives to a file plays the viewer.
"""

import os
import signal
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from polling import wait_for
from rerun.chunk import RrdReader

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def _has(path: Path, entity: str) -> bool:
    """``path`` exists and its stream so far holds ``entity`` (a stream has no footer yet)."""
    if not path.exists() or path.stat().st_size == 0:
        return False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return entity in _entities(path, streamed=True)
    except Exception:  # noqa: BLE001 (a half-written chunk: not yet)
        return False


def _entities(path: Path, streamed: bool = False) -> set[str]:
    reader = RrdReader(str(path))
    store = reader.stream().collect() if streamed else reader.store()  # a stream has no footer
    return {line.split(" ")[0] for line in str(store.summary()).splitlines()}


def test_a_short_run_streams_its_cycles_to_a_listening_server(tmp_path):
    port = _free_port()
    received = tmp_path / "received.rrd"
    rerun = Path(sys.executable).parent / "rerun"
    # its own process group: bin/rerun is a Python wrapper around the viewer binary, and
    # terminating only the wrapper left the binary (the server) running after the test
    server = subprocess.Popen([str(rerun), "--save", str(received), "--port", str(port)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              start_new_session=True)
    try:
        # wait until the server accepts connections (seconds on a busy machine), not a guess
        assert wait_for(lambda: server.poll() is not None or _listening(port), 120), port
        assert server.poll() is None, server.communicate()
        env = {**os.environ, "MUJOCO_GL": "egl"}
        out = subprocess.run(
            [sys.executable, "-m", "twin.cli.main", "pick", "--cycles", "1", "--no-verify",
             "--logs", str(tmp_path / "logs"), "--connect",
             f"rerun+http://127.0.0.1:{port}/proxy"],
            capture_output=True, text=True, env=env, timeout=900,
            cwd=Path(__file__).parents[1])
        assert out.returncode == 0, out.stderr
        # let the server write what it got: the events are logged last
        assert wait_for(lambda: _has(received, "/events"), 120)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    assert received.exists() and received.stat().st_size > 0
    with pytest.warns(Warning, match="no footer"):  # nothing closed the saved stream
        got = _entities(received, streamed=True)
    assert {"/world/camera/image/depth", "/events", "/exec/q/LARM_JOINT0"} <= got, got
    (run,) = (tmp_path / "logs").iterdir()
    assert {"/events"} <= _entities(run / "cycle_0000.rrd")  # the file is written too
