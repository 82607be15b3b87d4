"""Test setup: headless rendering and explicit rerun recording, before anything imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # must be set before mujoco/dm_control are imported
# RERUN=off would silently disable file recordings (docs/twin-physics.md §11)
os.environ["RERUN"] = "on"

import pytest  # noqa: E402 (after the environment above)


@pytest.fixture
def loopback_timeouts(monkeypatch):
    """Generous ack and watchdog deadlines for whole real-cell runs on the loopback robot.

    The loopback server runs in the test's process: under CPU load (CI on a busy 2-core
    machine) the planner and the twin can hold the GIL, or the process can wait for a core,
    for longer than the real defaults (1 s to acknowledge a goal, 0.5 s of joint-state
    silence), and a healthy run then ends in a false fault. Those deadlines are tested on their
    own in test_nextage_faults.py; here the run's behaviour is the point, not the watchdog.
    """
    import dataclasses

    import twin.cell.real
    from twin.cell.driver_factories import nextage_driver

    def relaxed(config, camera=None):
        return nextage_driver(dataclasses.replace(config, goal_accept_timeout=20.0,
                                                  state_max_age=20.0), camera)

    monkeypatch.setattr(twin.cell.real, "nextage_driver", relaxed)
