"""Search around the local grasp IK: reach early-out, restart seeds, choice among solutions.

``planner.motion.ik.solve_grasp_ik`` runs the local solver from each seed of ``restart_seeds`` and
keeps the accepted solution with the lowest ``selection_cost``; ``check_reach`` rejects targets
that no configuration can reach before any iteration. All functions are deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import numpy.typing as npt

from planner.errors import UnreachableError
from planner.nextage import ArmName, arm_chain
from planner.types import Transform

FloatArray = npt.NDArray[np.float64]


def max_reach(arm: ArmName, tcp_offset: float) -> float:
    """Upper bound of the TCP distance from the shoulder (J0 origin) [m].

    Args:
        arm: "larm" or "rarm".
        tcp_offset: TCP distance along -x_J5 [m].
    """
    return sum(float(np.linalg.norm(j.pos)) for j in arm_chain(arm)[2:]) + tcp_offset


def check_reach(
    arm: ArmName, waist_pos: FloatArray, q_torso: float, use_torso: bool, tcp_offset: float,
    world_target: Transform,
) -> None:  # fmt: skip
    """Raise UnreachableError if the target is beyond a crude reach bound (cheap early out).

    With the torso free the shoulder may be anywhere on its circle about the chest axis (a
    valid bound for any torso range); with the torso held it is placed at ``q_torso``.

    Args:
        arm: "larm" or "rarm".
        waist_pos: (3,) target TCP position in the WAIST frame [m].
        q_torso: CHEST_JOINT0 [rad], used when ``use_torso`` is False.
        use_torso: whether IK may turn the torso.
        tcp_offset: TCP distance along -x_J5 [m].
        world_target: (4, 4) the target in the world [m], for the message only.
    """
    shoulder = arm_chain(arm)[1].pos  # J0 origin in the chest frame
    if use_torso:
        radial = math.hypot(waist_pos[0], waist_pos[1]) - math.hypot(shoulder[0], shoulder[1])
        distance = math.hypot(radial, waist_pos[2] - shoulder[2])
    else:
        c, s = math.cos(q_torso), math.sin(q_torso)
        waist_shoulder = np.array([c * shoulder[0] - s * shoulder[1],
                                   s * shoulder[0] + c * shoulder[1], shoulder[2]])  # fmt: skip
        distance = float(np.linalg.norm(waist_pos - waist_shoulder))
    reach = max_reach(arm, tcp_offset)
    if distance > reach:
        raise UnreachableError(
            f"target world {np.round(world_target[:3, 3], 4).tolist()} is {distance:.3f} m from "
            f"the {arm} shoulder, beyond the arm's maximum reach {reach:.3f} m"
        )


def restart_seeds(
    q_seed: FloatArray,
    q_init: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    *,
    count: int,
    rng_seed: int,
) -> Iterator[FloatArray]:
    """The seed, then ``q_init``, then ``count`` fixed pseudo-random arm configurations (lazily).

    Restarts vary the arm only: their torso is the seed's, clipped to [lower[0], upper[0]] (the
    torso range of the solver; infinite bounds when the torso is held).

    Args:
        q_seed: (7,) caller's seed [torso, J0..J5] [rad], yielded first as is.
        q_init: (7,) second start, e.g. the ``init`` pose [rad].
        lower, upper: (7,) solver bounds [rad]; arm seeds are drawn from their central 80 %.
        count: number of pseudo-random seeds.
        rng_seed: seed of the generator that draws them.

    Yields:
        (7,) start configurations [rad].
    """
    yield q_seed
    torso = min(max(float(q_seed[0]), float(lower[0])), float(upper[0]))
    centre, half = 0.5 * (lower[1:] + upper[1:]), 0.4 * (upper[1:] - lower[1:])
    rng = np.random.default_rng(rng_seed)
    seeds = [np.array(q_init, dtype=np.float64)]
    seeds += [np.concatenate([[torso], centre + half * rng.uniform(-1.0, 1.0, 7)[1:]])
              for _ in range(count)]  # 7 draws per seed (the torso draw is unused)  # fmt: skip
    for seed in seeds:
        seed[0] = torso
        yield seed


def selection_cost(
    q: FloatArray, q_seed: FloatArray, lower: FloatArray, upper: FloatArray, comfort: float
) -> float:
    """Cost of an accepted solution: distance from the seed plus a joint-limit margin penalty.

    Args:
        q: (7,) solution [rad].
        q_seed: (7,) caller's seed [rad].
        lower, upper: (7,) limits the margin is measured to [rad] (infinite: no penalty).
        comfort: margin below which a joint is penalised, linearly up to 1 at the limit [rad].
    """
    margin = np.minimum(q - lower, upper - q)
    penalty = np.clip((comfort - margin) / comfort, 0.0, None)
    return float(np.linalg.norm(q - q_seed) + penalty.sum())
