"""Physics jitter: a seeded perturbation of the twin's contact and inertia parameters, per pile.

A cell tuned on one contact model may work on that model only. With jitter on, every pile
draws, from its own seed, one scale factor each for the parts' friction (every friction
coefficient of every part geom), the parts' mass (body mass and rotational inertia together:
a denser material, the same shape) and the gripper pads' friction (both hands), uniform within
the configured bounds, and applies them to the compiled ``MjModel`` before the pile is poured.
The factors always apply to the model's nominal values (kept by ``TwinWorld``), so a repour
does not compound the previous pile's draw, and a pile without jitter leaves the model alone.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from twin.errors import PileConfigError
from twin.sim.world import TwinWorld

JITTER_STREAM = 0x7A11  # the draw's random stream: apart from the pile's spawn (seed alone)


@dataclass(frozen=True, slots=True, kw_only=True)
class PhysicsJitterConfig:
    """Relative bounds of the per-pile perturbation (each factor uniform in 1 +- bound).

    Attributes:
        part_friction: bound on the parts' friction scale (0.30: +-30 %).
        part_mass: bound on the parts' mass and inertia scale (0.20: +-20 %).
        pad_friction: bound on the gripper finger pads' friction scale (0.30: +-30 %).
    """

    part_friction: float = 0.30
    part_mass: float = 0.20
    pad_friction: float = 0.30

    def __post_init__(self) -> None:
        for name, bound in asdict(self).items():
            if not 0.0 <= bound < 1.0:
                raise PileConfigError(f"physics jitter {name} must be in [0, 1), got {bound}")


@dataclass(frozen=True, slots=True)
class PhysicsDraw:
    """The factors one pile drew (dimensionless scales of the nominal values).

    Attributes:
        seed: the pile seed they were drawn from.
        part_friction: parts' friction scale.
        part_mass: parts' mass and inertia scale.
        pad_friction: finger pads' friction scale.
    """

    seed: int
    part_friction: float
    part_mass: float
    pad_friction: float

    def as_dict(self) -> dict[str, float]:
        """The draw as a JSON-ready dict (run summaries, bench rows)."""
        return {k: (int(v) if k == "seed" else round(float(v), 6))
                for k, v in asdict(self).items()}


def draw_jitter(seed: int, cfg: PhysicsJitterConfig) -> PhysicsDraw:
    """The factors of the pile with seed ``seed``: the same seed, the same draw."""
    rng = np.random.default_rng([seed, JITTER_STREAM])
    f, m, p = rng.uniform(-1.0, 1.0, 3)
    return PhysicsDraw(seed=seed, part_friction=float(1 + cfg.part_friction * f),
                       part_mass=float(1 + cfg.part_mass * m),
                       pad_friction=float(1 + cfg.pad_friction * p))


def apply_jitter(world: TwinWorld, draw: PhysicsDraw) -> None:
    """Set the parts' and the pads' parameters of ``world.model`` to nominal x ``draw``.

    The model's derived constants (subtree masses, constraint weights) are recomputed; the
    simulation state (time, poses, velocities, warnings) is kept as it was.
    """
    m, nominal = world.model, world.nominal
    part_geoms = np.array([g for p in world.parts for g in p.geoms], dtype=int)
    pad_geoms = np.array([g for pair in world.finger_geoms.values() for g in pair], dtype=int)
    links = np.array([p.link for p in world.parts], dtype=int)
    m.geom_friction[:] = nominal.geom_friction
    m.body_mass[:] = nominal.body_mass
    m.body_inertia[:] = nominal.body_inertia
    m.geom_friction[part_geoms] *= draw.part_friction
    m.geom_friction[pad_geoms] *= draw.pad_friction
    m.body_mass[links] *= draw.part_mass
    m.body_inertia[links] *= draw.part_mass
    snap = world.snapshot()
    mujoco.mj_setConst(m, world.data)  # it computes at qpos0 in data: restore the state after
    world.restore(snap)


def jitter_or_none(on: bool) -> PhysicsJitterConfig | None:
    """The default bounds when ``on`` (a ``--physics-jitter`` flag), else None (no jitter)."""
    return PhysicsJitterConfig() if on else None
