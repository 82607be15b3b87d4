"""Jobs and their outcomes, and the wrapper that runs one job in a worker process."""

from __future__ import annotations

import hashlib
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, Generic, TypeVar

from twin.versions import describe_drift, software_versions, version_differences

T = TypeVar("T")

# What a job's result depends on besides its argument: our packages and the MuJoCo models.
_CODE_ROOT = Path(__file__).resolve().parents[2]
_CODE_DIRS = ("twin", "planner", "drivers", "models")


@dataclass(frozen=True, slots=True)
class Job(Generic[T]):
    """One seeded unit of work.

    Attributes:
        name: what the job is, for reports (``bench mixed topology trial 0``).
        seed: the seed that fixes its result.
        fn: a module-level function (workers import it by name), called as ``fn(arg)``.
        arg: its only argument; picklable.
    """

    name: str
    seed: int
    fn: Callable[[Any], T]
    arg: Any


@dataclass(frozen=True, slots=True)
class JobDone(Generic[T]):
    """A finished job, as the driver process sees it.

    Attributes:
        index: the job's position in the list given to ``run_jobs``.
        job: the job.
        value: its result; None when it failed.
        error: ``Type: message`` of the exception it raised (or why it was lost); None on
            success.
        detail: the worker's traceback text of that exception ("" on success).
        node: the node that ran it (``host`` locally, ``ip (node abcd1234)`` on Ray).
        pid: the worker process id.
        wall_s: wall time [s] of the job inside the worker.
    """

    index: int
    job: Job[T]
    value: T | None
    error: str | None
    detail: str
    node: str
    pid: int
    wall_s: float

    @property
    def ok(self) -> bool:
        """The job returned a result."""
        return self.error is None


@dataclass(frozen=True, slots=True)
class Ran:
    """What the worker-side wrapper sends back (picklable; no job object)."""

    value: Any
    error: str | None
    detail: str
    node: str
    pid: int
    wall_s: float


@cache
def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) of this install's ``.py``, MJCF and part files.

    Workers of a cluster compare it with the driver's, so that a node with other code (another
    commit) fails loudly instead of giving other numbers. About 10 ms, once per process.
    """
    h = hashlib.sha256()
    for d in _CODE_DIRS:
        root = _CODE_ROOT / d
        for p in sorted(root.rglob("*")):
            if p.suffix in (".py", ".xml", ".json") and p.is_file():
                h.update(str(p.relative_to(_CODE_ROOT)).encode())
                h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True, slots=True)
class Fingerprint:
    """What must be equal on the driver and on a node for a job to give the same result.

    Attributes:
        code: :func:`code_fingerprint` (our code and models).
        versions: :func:`twin.versions.software_versions` (physics, vision, recording, ...).
    """

    code: str
    versions: dict[str, str]


def node_fingerprint() -> Fingerprint:
    """This process's :class:`Fingerprint`."""
    return Fingerprint(code=code_fingerprint(), versions=dict(software_versions()))


def fingerprint_mismatch(driver: Fingerprint) -> str | None:
    """One line saying how this node differs from the driver's ``driver`` fingerprint, or None."""
    here = node_fingerprint()
    if here.versions != driver.versions:
        diff = version_differences(here.versions, driver.versions)
        return (f"this node runs other packages ({describe_drift(diff, 'driver')}): install "
                "requirements.lock on every node")
    if here.code != driver.code:
        return (f"this node runs other code (fingerprint {here.code}, driver {driver.code}, "
                f"{_CODE_ROOT}): install the same commit on every node")
    return None


def node_label() -> str:
    """The node this process runs on: Ray's node (ip and id) inside a Ray worker, else host."""
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        ctx = ray.get_runtime_context()
        return f"{ray.util.get_node_ip_address()} (node {ctx.get_node_id()[:8]})"
    return socket.gethostname()


def execute(fn: Callable[[Any], Any], arg: Any, fingerprint: Fingerprint | None = None) -> Ran:
    """Run ``fn(arg)`` here; an exception becomes the outcome's ``error`` (never raised).

    Args:
        fn: the job function.
        arg: its argument.
        fingerprint: the driver's :func:`node_fingerprint`; a mismatch fails the job.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # before the job imports mujoco
    t0 = time.perf_counter()
    try:
        mismatch = fingerprint_mismatch(fingerprint) if fingerprint is not None else None
        if mismatch is not None:
            raise RuntimeError(mismatch)
        value, error, detail = fn(arg), None, ""
    except Exception as e:  # a failed job is reported by the driver, never fatal here
        value, error, detail = None, f"{type(e).__name__}: {e}", traceback.format_exc()
    return Ran(value=value, error=error, detail=detail, node=node_label(), pid=os.getpid(),
               wall_s=time.perf_counter() - t0)


def done(index: int, job: Job[T], ran: Ran) -> JobDone[T]:
    """The driver's view of a job that ``execute`` ran."""
    return JobDone(index=index, job=job, value=ran.value, error=ran.error, detail=ran.detail,
                   node=ran.node, pid=ran.pid, wall_s=ran.wall_s)


def lost(index: int, job: Job[T], error: str) -> JobDone[T]:
    """A job whose worker never reported (it died more often than the engine retries)."""
    return JobDone(index=index, job=job, value=None, error=error, detail="", node="?", pid=0,
                   wall_s=0.0)
