"""What a learned-ranker model is used for in the twin: preset, camera size and part set.

A model records these when it is trained (``twin.learn.ranker``) and is refused when it is used
for something else (``planner.grasp.ranker_model.check_context``). The part set names each part
by its name and the SHA-256 of its definition file (``twin.sim.part_set.part_set_identity``):
a changed shape is another part for the model, and a pile of parts it was not trained on is
refused until ``twin learn`` has fine-tuned it on verified runs of them.
"""

from __future__ import annotations

from planner.grasp.ranker_model import ModelContext
from planner.presets import preset
from twin.sim.camera import DEFAULT_RESOLUTION
from twin.sim.part_set import part_set_identity
from twin.sim.pile import PILE_KINDS


def part_set(kind: str) -> dict[str, str]:
    """Part name -> SHA-256 of its file, of the parts in a pile of ``kind`` ("mixed",
    "u_hook", a user's file, ...).

    Raises:
        twin.errors.PartFileError: an unknown part or an unreadable file.
    """
    return {p.name: p.sha256 for p in part_set_identity(kind).parts}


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
