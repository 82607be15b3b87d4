"""The learned part masses kept in a file between runs (``twin pick --masses FILE``).

A cell learns each part kind's mass from its own single lifts (``planner.verify.mass_book``)
and, once it knows them, sends almost every part to the tray by its weight, without laying it
down for the camera. A run that starts with an empty book lays down its first parts of each
kind again: about 3 s more robot time per part until the masses are learned. So a run can
start from the masses an earlier run of the same batch learned, and leave its own for the
next one. The file is one JSON object, one record per arm (each arm has its own wrist sensor):
``{"format": 1, "arms": {"larm": PartMassBook.as_dict(), ...}}``. It is written whole to a
temporary file and renamed, so a crash mid-write leaves the previous file readable. Pour parts
of another batch, and the file must go (or another one be named): a record learned against
other nominal masses is refused at the start.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path

from planner.nextage import ArmName
from planner.verify.mass_book import PartMassBook
from twin.cell.cycle import PickCycle
from twin.cell.run_config import PickRunConfig

log = logging.getLogger(__name__)

FORMAT = 1


def read_masses(path: Path | None, books: Mapping[str, PartMassBook | None]) -> str | None:
    """Fill each arm's book of ``books`` from the file at ``path``, if it exists and has a
    record for that arm (arms without one, or without a book, start empty).

    Returns:
        None when every record was read, or found nothing to read; else the one-line reason
        the file cannot be used (the run must not start with it).
    """
    if path is None or not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        return f"masses file {path} is unreadable: {e}"
    if not isinstance(data, dict) or data.get("format") != FORMAT \
            or not isinstance(data.get("arms"), dict):
        return f"masses file {path} is not a learned-masses file of format {FORMAT}"
    for arm, book in books.items():
        record = data["arms"].get(arm)
        if book is None or record is None:
            continue
        try:
            book.load(record)
        except ValueError as e:
            return f"masses file {path}, {arm}: {e}; remove it or name another file"
    return None


def write_masses(path: Path | None, books: Mapping[str, PartMassBook | None]) -> None:
    """Write each arm's book of ``books`` to ``path`` (records of other arms already in the
    file are kept); nothing when ``path`` is None or no arm has a book.

    Raises:
        OSError: the file cannot be written (the previous one is left as it was).
    """
    if path is None or all(book is None for book in books.values()):
        return
    arms: dict[str, object] = {}
    if path.exists():
        try:
            old = json.loads(path.read_text())
            if isinstance(old, dict) and old.get("format") == FORMAT \
                    and isinstance(old.get("arms"), dict):
                arms.update(old["arms"])
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            pass  # unreadable: replaced by this run's books
    arms.update({arm: book.as_dict() for arm, book in books.items() if book is not None})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"format": FORMAT, "arms": arms}, indent=1) + "\n")
    os.replace(tmp, path)


def with_saved_masses(cycle: PickCycle, cfg: PickRunConfig, arm: ArmName) -> PickCycle:
    """``cycle`` with the masses ``cfg.masses_file`` holds for ``arm`` read into its book
    (checked before by ``masses_refusal``)."""
    problem = read_masses(cfg.masses_file, {arm: cycle.ops.masses})
    if problem is not None:  # the file changed since the check
        raise ValueError(problem)
    if cycle.ops.masses is not None and cycle.ops.masses.samples:
        cycle.ops.event(f"from {cfg.masses_file}: {cycle.ops.masses.describe()}")
    return cycle


def save_masses(cfg: PickRunConfig, books: Mapping[str, PartMassBook | None]) -> None:
    """Write the run's learned masses to ``cfg.masses_file`` (if set); a failed write is
    logged, the run's results stand."""
    try:
        write_masses(cfg.masses_file, books)
    except OSError as e:
        log.error("learned masses not saved to %s: %s", cfg.masses_file, e)
