"""Polling helper for tests that wait on the loopback robot's own thread."""

import time


def wait_for(condition, timeout: float = 1.0) -> bool:
    """Poll ``condition`` (messages cross a socket to the server's own thread)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True
