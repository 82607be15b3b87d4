"""What a learned-ranker model is used for in the twin: preset, camera size and part set.

A model records these when it is trained (``twin.learn.ranker``) and is refused when it is used
for something else (``planner.grasp.ranker_model.check_context``). The part set names each part
shape by the SHA-256 of its definition file (``models/parts/<shape>.json``): a changed shape is
another part for the model.
"""

from __future__ import annotations

import hashlib

from planner.grasp.ranker_model import ModelContext
from planner.presets import preset
from twin.sim.camera import DEFAULT_RESOLUTION
from twin.sim.parts import PART_KINDS
from twin.sim.paths import PARTS_DIR, require
from twin.sim.pile import PILE_KINDS, pile_kind


def part_set(kind: str) -> dict[str, str]:
    """Shape name -> SHA-256 of its definition, of the shapes in a pile of ``kind``.

    Raises:
        twin.errors.PileConfigError: unknown kind.
    """
    k = pile_kind(kind)
    shapes = [PART_KINDS[k]] if k in PART_KINDS else [PART_KINDS[c] for c in PART_KINDS]
    return {s: hashlib.sha256(require(PARTS_DIR / f"{s}.json").read_bytes()).hexdigest()
            for s in shapes}


def all_parts(kinds: tuple[str, ...] = PILE_KINDS) -> dict[str, str]:
    """The union of :func:`part_set` over ``kinds``."""
    out: dict[str, str] = {}
    for k in kinds:
        out.update(part_set(k))
    return out


def twin_context(preset_name: str, kind: str | None,
                 camera: tuple[int, int] | None = DEFAULT_RESOLUTION) -> ModelContext:
    """The context of a twin run: ``preset_name``'s planner, the twin camera, ``kind``'s parts
    (None: parts not checked)."""
    return ModelContext(preset=preset_name, cfg=preset(preset_name), camera=camera,
                        parts=part_set(kind) if kind is not None else None)
