"""A benchmark sweep as seeded jobs: one job per (pile, trial, method), resumable.

Each finished trial's rows go to the journal (``jobs.jsonl`` in the results folder) at once, so
an interrupted ``twin bench`` reruns only the trials that had not finished. The rows come back
in trial order whatever the engine, the worker count or the completion order.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.grasp.methods import grasp_method
from twin.bench.bench import PickRow, Trial, row_from_dict, run_trial, variant_label
from twin.errors import TwinError, UsageError
from twin.scale.engine import EngineConfig, RunStats, run_jobs
from twin.scale.jobs import Job, JobDone, code_fingerprint
from twin.scale.journal import Journal, JournalBusyError, key_text
from twin.sim.part_set import pile_label
from twin.versions import describe_drift, software_versions, version_differences

log = logging.getLogger(__name__)

JOURNAL = "jobs.jsonl"
__all__ = ["JOURNAL", "JournalBusyError", "OtherSettingsError", "SweepResult", "run_sweep"]


def trial_key(trial: Trial) -> dict[str, Any]:
    """Everything that fixes a trial's rows (the journal key): its settings, the versions and
    this install's code (``code_fingerprint``: a trial journalled by other code runs again).

    The camera check stays in the key as the method's label suffix, as journals written
    before ``verify`` was a field have it; ``physics_jitter`` enters only when on, and
    ``load_check`` only when off.
    """
    fields = dataclasses.asdict(trial)
    fields["method"] = variant_label(fields["method"], fields.pop("verify"))
    if not trial.physics_jitter:
        del fields["physics_jitter"]
    if not trial.parts_sha256:  # built-in piles: keys as before part files existed
        del fields["parts_sha256"]
    if trial.load_check:
        del fields["load_check"]
    model = model_file(trial)
    if model is not None:  # the file's bytes, not its path: a retrained model runs again
        fields["model_sha256"] = file_sha256(model)
    return {"job": "bench", **fields, "versions": software_versions(), "code": code_fingerprint()}


def model_file(trial: Trial) -> Path | None:
    """The ranker file a trial's method reads (its ``--model`` or the shipped default), None
    for methods without one."""
    method = grasp_method(trial.method)
    if not method.needs_model:
        return None
    return Path(trial.model) if trial.model else method.default_model


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes ("missing" when there is none: the trial then fails with the
    ranker's own error)."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "missing"


def _without_versions(key: str) -> str:
    """A journal key's text without its versions and code: the settings alone."""
    fields = json.loads(key)
    fields.pop("versions", None)
    fields.pop("code", None)
    return key_text(fields)


def _other_versions(found: dict[str, Any]) -> dict[str, tuple[str, str]]:
    """How the versions (or the code) of journalled trials differ from this install's (empty:
    they don't)."""
    for k in found:
        key = json.loads(k)
        theirs = key.get("versions")
        if theirs != software_versions():
            return version_differences(software_versions(), theirs or {})
        if key.get("code") != code_fingerprint():
            return {"code": (code_fingerprint(), str(key.get("code") or "not recorded"))}
    return {}


def trial_name(trial: Trial) -> str:
    """A trial's name in reports."""
    label = variant_label(trial.method, trial.verify)
    return f"bench {pile_label(trial.pile)} {label} trial {trial.trial}"


def trial_jobs(trials: Sequence[Trial]) -> list[Job[list[PickRow]]]:
    """One job per trial."""
    return [Job(name=trial_name(t), seed=t.seed, fn=run_trial, arg=t) for t in trials]


@dataclass(slots=True)
class SweepResult:
    """The rows of a sweep (trial order) and how its jobs ran.

    Attributes:
        rows: every finished trial's rows, in the order of the trials given.
        stats: the engine's status of the jobs run now (resumed ones not included).
        resumed: trials whose rows came from the journal.
    """

    rows: list[PickRow]
    stats: RunStats
    resumed: int = 0

    def raise_failures(self) -> None:
        """Raise ``TwinError`` naming every failed trial, if any failed."""
        if self.stats.failed:
            raise TwinError("; ".join(f"{d.job.name} (seed {d.job.seed}) failed: {d.error}"
                                      for d in self.stats.failed))


class OtherSettingsError(UsageError):
    """The results folder holds trials of other settings (dropping them needs ``force``)."""


def run_sweep(trials: Sequence[Trial], engine: EngineConfig, journal: Path | None = None,
              on_trial: Callable[[list[PickRow]], None] | None = None,
              force: bool = False) -> SweepResult:
    """Run the trials not yet in ``journal`` on ``engine``; rows of all of them, trial order.

    ``on_trial`` sees the rows of every trial as it is known: journalled ones first, then each
    new one as it finishes. A failed trial is logged by name and seed and leaves no rows (a
    rerun tries it again). The journal is locked for the whole sweep: a second sweep into the
    same folder fails at once instead of running every job again.

    Raises:
        JournalBusyError: another sweep holds the journal.
        OtherSettingsError: the journal holds trials of other settings and ``force`` is False
            (with ``force`` they are dropped, with a warning).
    """
    if journal is None:
        return _sweep(trials, engine, None, on_trial, force)
    with Journal(journal).locked():
        return _sweep(trials, engine, Journal(journal), on_trial, force)


def _sweep(trials: Sequence[Trial], engine: EngineConfig, book: Journal | None,
           on_trial: Callable[[list[PickRow]], None] | None, force: bool) -> SweepResult:
    keys = [key_text(trial_key(t)) for t in trials]
    journal = None if book is None else book.path
    found: dict[str, Any] = {}
    if book is not None:
        found = book.load()
        drift = _other_versions(found)
        if drift:  # trials measured on another install or code: their keys differ: they rerun
            log.warning("%s holds trials run on other versions (%s): they run again", journal,
                        describe_drift(drift, "journal"))
        other = len({_without_versions(k) for k in set(found) - set(keys)}
                    - {_without_versions(k) for k in keys})
        if other and not force:
            raise OtherSettingsError(
                f"{journal} holds {other} trial(s) of other settings: give this run another "
                "--out, or add --force to drop them")
        if other:
            log.warning("--force: dropping %d trial(s) of other settings from %s", other,
                        journal)
        book.keep_only(set(keys), found)  # drops other settings' trials and a cut-off line
    by_index: dict[int, list[PickRow]] = {}
    for i, k in enumerate(keys):
        if k in found:
            by_index[i] = [row_from_dict(r) for r in found[k]]
            if on_trial is not None:
                on_trial(by_index[i])
    if by_index:
        log.info("resuming: %d of %d trials already done (%s)", len(by_index), len(trials),
                 journal)
    todo = [i for i in range(len(trials)) if i not in by_index]

    def finished(d: JobDone[Any]) -> None:
        i = todo[d.index]
        if not d.ok:
            log.error("%s (seed %d) failed: %s", d.job.name, d.job.seed, d.error)
            log.debug("%s", d.detail)
            return
        rows: list[PickRow] = d.value or []
        by_index[i] = rows
        if book is not None:
            book.append(trial_key(trials[i]), [dataclasses.asdict(r) for r in rows])
        if on_trial is not None:
            on_trial(rows)

    stats = run_jobs(trial_jobs([trials[i] for i in todo]), engine, finished)
    rows = [r for i in sorted(by_index) for r in by_index[i]]
    return SweepResult(rows=rows, stats=stats, resumed=len(trials) - len(todo))


def run_trials(trials: Iterable[Trial], workers: int = 1,
               on_trial: Callable[[list[PickRow]], None] | None = None) -> list[PickRow]:
    """Run trials serially or in ``workers`` local processes; rows in trial order either way.

    Raises:
        TwinError: a trial raised (the others ran to the end first).
    """
    result = run_sweep(list(trials), EngineConfig(workers=workers), on_trial=on_trial)
    result.raise_failures()
    return result.rows
