"""Which software a result was made with, and whether it is the locked set.

Physics (MuJoCo, dm-control), vision (OpenCV, numpy, scipy), trajectories (ruckig) and recording
(rerun-sdk) releases each change results: a new MuJoCo settles another pile, a new OpenCV finds
other line segments. So every record (run summary, bench table and journal, dataset manifest,
model file, cluster node check) carries :func:`software_versions`, and :func:`lock_drift` names
the packages that differ from ``requirements.lock``, the exact set the published figures were
measured with.
"""

from __future__ import annotations

import re
from functools import cache
from importlib import metadata
from pathlib import Path

PACKAGE = "tangle-twin"

# The distributions whose release changes a result (pip names, in report order).
TRACKED: tuple[str, ...] = ("mujoco", "dm-control", "opencv-python-headless", "numpy", "scipy",
                            "rerun-sdk", "ruckig")

LOCK_FILE = "requirements.lock"
NOT_INSTALLED = "not installed"

_LOCK_LINE = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def _canonical(name: str) -> str:
    """PEP 503 name: lower case, runs of ``-_.`` as one ``-``."""
    return re.sub(r"[-_.]+", "-", name).lower()


def installed_version(dist: str) -> str:
    """The installed version of distribution ``dist``, or ``"not installed"``."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return NOT_INSTALLED


@cache
def software_versions() -> dict[str, str]:
    """``{"tangle-twin": ..., "mujoco": ..., ...}``: this package and every :data:`TRACKED` one.

    Cached: installed versions do not change while a process runs.
    """
    return {PACKAGE: installed_version(PACKAGE), **{d: installed_version(d) for d in TRACKED}}


def parse_lock(text: str) -> dict[str, str]:
    """``{canonical name: version}`` of every ``name==version`` line of a pip lock file."""
    found: dict[str, str] = {}
    for line in text.splitlines():
        m = _LOCK_LINE.match(line.strip())
        if m:
            found[_canonical(m.group(1))] = m.group(2)
    return found


def lock_path() -> Path | None:
    """``requirements.lock`` of this checkout (or the copy shipped in the wheel), if found."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / LOCK_FILE, here / LOCK_FILE):
        if candidate.is_file():
            return candidate
    return None


@cache
def locked_versions() -> dict[str, str]:
    """The lock's versions by canonical name; empty when no lock file is found."""
    path = lock_path()
    return parse_lock(path.read_text(encoding="utf-8")) if path is not None else {}


def lock_drift(installed: dict[str, str] | None = None,
               locked: dict[str, str] | None = None) -> dict[str, tuple[str, str]]:
    """``{package: (installed, locked)}`` for every tracked package that differs from the lock.

    Args:
        installed: versions by pip name (default: :func:`software_versions`).
        locked: versions by canonical name (default: :func:`locked_versions`); a package the
            lock does not name is not compared.
    """
    installed = software_versions() if installed is None else installed
    locked = locked_versions() if locked is None else locked
    out: dict[str, tuple[str, str]] = {}
    for dist in TRACKED:
        want = locked.get(_canonical(dist))
        have = installed.get(dist, NOT_INSTALLED)
        if want is not None and have != want:
            out[dist] = (have, want)
    return out


def describe_drift(drift: dict[str, tuple[str, str]], other: str = "locked") -> str:
    """One line naming what differs, e.g. ``mujoco 4.1.0 (locked 4.2.0)``.

    Args:
        drift: ``{package: (this version, the other version)}``.
        other: what the other version is (``locked``, ``driver``, ``recorded``).
    """
    return ", ".join(f"{d} {have} ({other} {want})" for d, (have, want) in drift.items())


def drift_warning() -> str | None:
    """A one-line warning when the installed set differs from the lock, else None."""
    drift = lock_drift()
    if not drift:
        return None
    return (f"installed outside {LOCK_FILE}: {describe_drift(drift)}; results will differ "
            f"from the published figures (install with: pip install -r {LOCK_FILE})")


def version_differences(mine: dict[str, str], theirs: dict[str, str]) -> dict[str, tuple[str, str]]:
    """``{package: (mine, theirs)}`` for every package whose version differs between two sets."""
    return {k: (mine.get(k, NOT_INSTALLED), theirs.get(k, NOT_INSTALLED))
            for k in sorted(set(mine) | set(theirs))
            if mine.get(k, NOT_INSTALLED) != theirs.get(k, NOT_INSTALLED)}


def version_lines() -> str:
    """``twin --version``'s text: one ``name version`` line per package."""
    width = max(len(k) for k in software_versions())
    return "\n".join(f"{k:<{width}}  {v}" for k, v in software_versions().items())
