"""Which parts a pile is made of: the built-in kinds, or part files the user brings.

A pile kind is a string, so that it travels unchanged through seeded jobs, journals and
records: "c", "s" and "mixed" (``twin.sim.pile.PILE_KINDS``), or a *part set*, its part kinds
joined by "+". A part kind is "c", "s", the stem of a file in models/parts/ ("u_hook") or the
absolute path of a user's part file. ``part_set_kind`` builds one from what the user typed;
``part_set_identity`` says which geometry it is (names and SHA-256 of the files' bytes), so a
run can be reproduced, and a model trained on one part set can be refused for another.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from planner.layout import CellLayout, default_cell_layout
from twin.errors import PartFileError
from twin.sim.part_check import check_fits_bin
from twin.sim.parts import PART_KINDS, load_shape, part_file
from twin.sim.paths import PARTS_DIR

SET_SEP = "+"
BUILTIN_PILES: dict[str, tuple[str, ...]] = {"c": ("c",), "s": ("s",), "mixed": ("c", "s")}
_SHORT = {stem: kind for kind, stem in PART_KINDS.items()}  # c_shape -> c


def pile_parts(kind: str) -> tuple[str, ...]:
    """The part kinds of a pile kind: ("c", "s") for "mixed", the members of a part set."""
    if kind in BUILTIN_PILES:
        return BUILTIN_PILES[kind]
    parts = tuple(kind.split(SET_SEP))
    if not kind or any(not p for p in parts):
        raise PartFileError(f"empty part kind in {kind!r}")
    return parts


def _part_kind(item: str) -> str:
    """A typed part (kind, stem or path) as its canonical part kind: shipped files by their
    short name or stem (so records do not depend on the checkout's path), others by their
    absolute path."""
    path = part_file(item)
    if path.parent.resolve() == PARTS_DIR.resolve():
        return _SHORT.get(path.stem, path.stem)
    if SET_SEP in str(path):
        raise PartFileError(f"part file {path}: its path must not contain {SET_SEP!r}")
    return str(path)


def part_set_kind(items: Sequence[str], layout: CellLayout | None = None) -> str:
    """The pile kind for what the user gave: one of c, s, mixed, or part kinds and files.

    Every part is loaded and checked (``twin.sim.part_check``), against ``layout``'s bin
    (default: config/cell.toml), so a bad file is refused here, before any pile is poured.

    Raises:
        PartFileError: nothing given, "mixed" among other parts, or a part that cannot be used.
    """
    items = list(items)
    if not items:
        raise PartFileError("no parts given: name c, s, mixed or part files (.json)")
    if len(items) == 1 and items[0] in BUILTIN_PILES:
        kind = items[0]
    elif "mixed" in items:
        raise PartFileError("mixed is a pile of c and s: give it alone, or list the parts")
    else:
        kinds = [_part_kind(i) for i in items]
        kind = SET_SEP.join(dict.fromkeys(kinds))  # a part given twice is one part
    check_part_set(kind, layout)
    return kind


def check_part_set(kind: str, layout: CellLayout | None = None) -> None:
    """Load and check every part of pile kind ``kind`` against ``layout``'s bin.

    Raises:
        PartFileError: a part is unknown, malformed, or does not fit the hand or the bin.
    """
    layout = layout or default_cell_layout()
    for part in pile_parts(kind):
        check_fits_bin(load_shape(part), layout, part)


def pile_label(kind: str) -> str:
    """A short label of a pile kind for file names and tables: "mixed", "u_hook+e_clip"."""
    if kind in BUILTIN_PILES:
        return kind
    return SET_SEP.join(Path(p).stem if p.endswith(".json") else p for p in pile_parts(kind))


@dataclass(frozen=True, slots=True)
class PartIdentity:
    """One part of a set: its name (the file's ``name``), file name and SHA-256 of its bytes."""

    name: str
    file: str
    sha256: str


@dataclass(frozen=True, slots=True)
class PartSetIdentity:
    """Which geometry a pile kind is made of.

    Attributes:
        label: ``pile_label`` of the kind.
        parts: the parts, sorted by SHA-256 (a set: the order given does not matter).
        sha256: SHA-256 over the parts' hashes, sorted; equal for equal part files.
    """

    label: str
    parts: tuple[PartIdentity, ...]
    sha256: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (summary.json, dataset manifests, model cards)."""
        return {"label": self.label, "sha256": self.sha256,
                "parts": [{"name": p.name, "file": p.file, "sha256": p.sha256}
                          for p in self.parts]}


def part_set_identity(kind: str) -> PartSetIdentity:
    """The identity of pile kind ``kind`` ("mixed", "u_hook", "/x/my.json+c", ...).

    Two pile kinds with the same identity pour the same parts; a model trained on one
    identity's piles can be refused for another's by comparing ``sha256``.

    Raises:
        PartFileError: a part is unknown or its file cannot be read.
    """
    parts = []
    for part in pile_parts(kind):
        path = part_file(part)
        try:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as e:
            raise PartFileError(f"part file {path}: cannot be read ({e.strerror or e})") from None
        parts.append(PartIdentity(name=load_shape(part).name, file=path.name, sha256=digest))
    parts.sort(key=lambda p: p.sha256)
    combined = hashlib.sha256("\n".join(p.sha256 for p in parts).encode()).hexdigest()
    return PartSetIdentity(label=pile_label(kind), parts=tuple(parts), sha256=combined)
