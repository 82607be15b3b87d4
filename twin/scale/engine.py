"""Choose an engine, run jobs on it, and summarise where and how long they ran."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from twin.scale.jobs import Job, JobDone

Engine = Literal["local", "ray"]
ENGINES: tuple[Engine, ...] = ("local", "ray")


@dataclass(frozen=True, kw_only=True, slots=True)
class EngineConfig:
    """Where jobs run.

    Attributes:
        engine: ``local`` (this process, or a pool of spawned processes) or ``ray``.
        workers: local: processes (None = 1); ray: jobs in flight (None = the cluster's
            CPUs), and the CPUs of a Ray instance started for this run.
        address: ray only: None (join the local Ray instance or start one), ``auto`` (a
            running cluster this machine belongs to), ``host:port`` or ``ray://host:port``.
    """

    engine: Engine = "local"
    workers: int | None = None
    address: str | None = None

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.address is not None and self.engine != "ray":
            raise ValueError("--address needs --engine ray")


@dataclass(slots=True)
class RunStats:
    """Where the jobs of a run ran and how long they took (timings are wall clock)."""

    engine: str
    wall_s: float = 0.0
    per_node: Counter[str] = field(default_factory=Counter)
    job_wall_s: list[float] = field(default_factory=list)
    failed: list[JobDone[Any]] = field(default_factory=list)

    def add(self, d: JobDone[Any]) -> None:
        """Count one finished job."""
        if d.ok:
            self.per_node[d.node] += 1
            self.job_wall_s.append(d.wall_s)
        else:
            self.failed.append(d)

    def lines(self) -> list[str]:
        """The end-of-run status: jobs per node, time per job, failures by name and seed."""
        if not self.job_wall_s and not self.failed:
            return [f"{self.engine}: no job to run"]
        nodes = ", ".join(f"{n} {k}" for n, k in sorted(self.per_node.items()))
        out = [f"jobs per node ({self.engine}): {nodes or 'none'}"]
        if self.job_wall_s:
            t = np.asarray(self.job_wall_s)
            out.append(f"time per job: median {np.median(t):.1f} s, mean {t.mean():.1f} s, "
                       f"max {t.max():.1f} s ({t.size} jobs, {t.sum():.0f} s of job time in "
                       f"{self.wall_s:.0f} s wall)")
        out += [f"FAILED {d.job.name} (seed {d.job.seed}): {d.error}" for d in self.failed]
        return out


def check_engine(cfg: EngineConfig) -> None:
    """Fail now, before any work, if ``cfg``'s engine cannot run here (Ray not installed)."""
    if cfg.engine == "ray":
        from twin.scale.ray_engine import import_ray

        import_ray()


def run_jobs(jobs: Sequence[Job[Any]], cfg: EngineConfig,
             on_done: Callable[[JobDone[Any]], None] | None = None) -> RunStats:
    """Run every job on ``cfg``'s engine; ``on_done`` sees each as it finishes.

    Jobs finish in any order: order the results by ``JobDone.index``. A job that raises is
    reported (``RunStats.failed``, ``JobDone.error``) and the others go on.
    """
    stats = RunStats(engine=cfg.engine)
    t0 = time.perf_counter()

    def record(d: JobDone[Any]) -> None:
        stats.add(d)
        if on_done is not None:
            on_done(d)

    if not jobs:  # nothing to do (a resumed run): no pool, no Ray instance
        return stats
    try:
        if cfg.engine == "ray":
            from twin.scale.ray_engine import run_ray

            run_ray(jobs, cfg.workers, cfg.address, record)
        else:
            from twin.scale.local import run_local

            run_local(jobs, cfg.workers or 1, record)
    finally:
        stats.wall_s = time.perf_counter() - t0
    return stats
