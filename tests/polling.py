"""Polling helper for tests that wait on the loopback robot's own thread."""

import time

# Generous: a poll returns as soon as its condition holds, so only a failing test waits this
# long, and a busy CI machine can take seconds to schedule the server's thread (issue 23.16).
DEFAULT_TIMEOUT = 15.0


def wait_for(condition, timeout: float = DEFAULT_TIMEOUT) -> bool:
    """Poll ``condition`` (messages cross a socket to the server's own thread)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True
