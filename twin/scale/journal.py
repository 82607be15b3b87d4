"""Results kept as jobs finish, so that an interrupted run resumes where it stopped.

A journal is a JSON-lines file: one line ``{"key": ..., "value": ...}`` per finished job,
appended and flushed to disk before the next result is taken. A line cut short by a kill is
ignored on load (its job runs again). Keys are JSON objects of everything that fixes a job's
result, so a rerun with other settings finds none of its jobs done.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from twin.errors import UsageError

log = logging.getLogger(__name__)


class JournalBusyError(UsageError):
    """Another process holds the journal: two runs would each run every job (issue 23.14)."""


def key_text(key: object) -> str:
    """Canonical text of a key (sorted JSON), for lookups."""
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


class Journal:
    """Append-only record of finished jobs in ``path``."""

    def __init__(self, path: Path) -> None:
        """Open (not yet read) the journal at ``path``."""
        self.path = path

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold an exclusive lock on ``<journal>.lock`` for the block, or fail at once.

        ``flock`` locks go with the process: a killed run leaves no stale lock behind.

        Raises:
            JournalBusyError: another process holds it.
            OSError: the lock file cannot be created (a read-only folder).
        """
        lock = self.path.with_name(self.path.name + ".lock")
        with lock.open("a") as f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise JournalBusyError(
                    f"{self.path.parent} is in use by another run (lock {lock.name}): wait "
                    "for it to finish, or give this run another results folder") from None
            try:
                yield
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)

    def load(self) -> dict[str, Any]:
        """Finished values by :func:`key_text`; empty when there is no journal yet."""
        if not self.path.exists():
            return {}
        found: dict[str, Any] = {}
        for n, line in enumerate(self.path.read_text().splitlines(), 1):
            try:
                entry = json.loads(line)
                found[key_text(entry["key"])] = entry["value"]
            except (ValueError, KeyError, TypeError):
                log.warning("%s line %d is incomplete (an interrupted write): ignored",
                            self.path, n)
        return found

    def keep_only(self, keys: set[str], found: dict[str, Any]) -> None:
        """Rewrite the journal with the ``found`` entries whose key is in ``keys`` (atomic)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with tmp.open("w") as f:
            for k in sorted(keys & set(found)):
                f.write(json.dumps({"key": json.loads(k), "value": found[k]}) + "\n")
        os.replace(tmp, self.path)

    def append(self, key: object, value: object) -> None:
        """Record one finished job, durably (flushed and fsynced)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(json.dumps({"key": key, "value": value}) + "\n")
            f.flush()
            os.fsync(f.fileno())
