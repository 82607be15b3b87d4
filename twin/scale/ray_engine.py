"""The Ray engine: one Ray task per job, on a local Ray instance or a cluster.

Ray is optional (the ``scale`` extra) and imported only here, lazily. The package and the
MuJoCo models are not shipped by Ray: every node runs the same install (``pip install -e
'.[scale]'`` of the same commit, or an image built from it), and each job checks that its
node's fingerprint (code and package versions) equals the driver's
(``twin.scale.jobs.node_fingerprint``).
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, cast

from twin.errors import TwinError, UsageError
from twin.scale.jobs import Job, JobDone, done, execute, lost, node_fingerprint

log = logging.getLogger(__name__)

EXTRA_HINT = "--engine ray needs Ray: pip install -e '.[scale]'"
TASK_RETRIES = 3  # reruns of a task whose worker process or node died (not of a raising job)


class ScaleError(TwinError):
    """The chosen engine cannot run here (Ray missing, cluster unreachable)."""


def import_ray() -> ModuleType:
    """The ``ray`` module, or a one-line ``ScaleError`` naming the extra to install.

    Ray's usage reports (an HTTPS post to Ray's servers, a minute after a head starts) are
    off for any instance started from here, unless ``RAY_USAGE_STATS_ENABLED`` says otherwise.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError as e:
        raise ScaleError(f"{EXTRA_HINT} ({e})") from None
    return ray


PROBE_TIMEOUT = 10.0  # [s] to open a TCP connection to a cluster's GCS before ray.init


def check_address(address: str) -> None:
    """Fail fast, in one line naming ``address``, on a GCS address nothing listens at.

    ``ray.init`` retries an unreachable ``host:port`` for minutes (its GCS client reconnects
    with warnings and no error), so a bare ``host:port`` is probed with one TCP connect first;
    ``ray://`` (Ray Client), ``auto`` and ``local`` are left to Ray, which already fails fast.

    Raises:
        UsageError: an empty address or a port outside 1..65535 (a bad argument).
        ScaleError: nothing listening there (the cluster is down or elsewhere).
    """
    if not address.strip():
        raise UsageError("--address is empty: give HOST:PORT of the head's GCS, ray://HOST:PORT, "
                         "or leave it out to use the local instance")
    if "://" in address or address in ("auto", "local"):
        return
    host, sep, port_text = address.rpartition(":")
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise UsageError(f"cannot reach a Ray cluster at {address}: expected HOST:PORT with a "
                         "port in 1..65535")
    try:
        with socket.create_connection((host.strip("[]"), int(port_text)), PROBE_TIMEOUT):
            pass
    except OSError as e:
        raise ScaleError(f"cannot reach a Ray cluster at {address}: {e.strerror or e} "
                         "(is `ray start --head` running there?)") from None


def connect(address: str | None, workers: int | None) -> bool:
    """Join the Ray instance at ``address`` (None: join the local one or start one).

    A started instance gets ``workers`` CPUs (default: all of this machine's). Returns True
    when this call connected (the caller then disconnects), False when already connected.
    """
    ray = import_ray()
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": True}
    if address is None:
        from ray._private.services import canonicalize_bootstrap_address

        # ray.init()'s own lookup (RAY_ADDRESS, then the instance `ray start` made here)
        if canonicalize_bootstrap_address(cast(str, None)) is None:  # typed str, takes None
            kwargs |= {"num_cpus": workers, "include_dashboard": False}
    else:
        check_address(address)
    try:
        ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as e:
        raise ScaleError(f"cannot reach a Ray cluster at {address or 'the local instance'}: "
                         f"{e}") from None
    return True


def run_ray(jobs: Sequence[Job[Any]], workers: int | None, address: str | None,
            on_done: Callable[[JobDone[Any]], None]) -> None:
    """Run ``jobs`` as Ray tasks (1 CPU each), at most ``workers`` in flight.

    ``workers`` None: as many in flight as the cluster has CPUs. A task whose worker dies is
    rerun by Ray (``TASK_RETRIES`` times); only its one successful run reaches ``on_done``.
    """
    ray = import_ray()
    started = connect(address, workers)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        limit = max(1, min(workers or cpus, len(jobs) or 1))
        log.info("ray: %d job(s) on %d node(s), %d CPU(s), %d in flight", len(jobs),
                 sum(n["Alive"] for n in ray.nodes()), cpus, limit)
        task = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(execute)
        fingerprint = node_fingerprint()
        queue = list(range(len(jobs)))[::-1]
        pending: dict[Any, int] = {}
        while queue or pending:
            while queue and len(pending) < limit:
                i = queue.pop()
                pending[task.options(name=f"twin:{jobs[i].name}").remote(
                    jobs[i].fn, jobs[i].arg, fingerprint)] = i
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    result = done(i, jobs[i], ray.get(ref))
                except ray.exceptions.RayError as e:  # retries used up, node lost, cancelled
                    result = lost(i, jobs[i], f"{type(e).__name__}: {str(e).splitlines()[0]}")
                on_done(result)
    finally:
        if started:
            ray.shutdown()
