"""Inverse kinematics of the NEXTAGE arm chains (torso + 6 arm joints) for parallel-jaw grasps.

The planner must stay pure (numpy in, numpy out; no MuJoCo), so we cannot use mink, which solves
IK on a MuJoCo model. This module is a small, deterministic damped-least-squares solver on the
analytic Jacobian of ``planner.kinematics``:

* Levenberg-Marquardt step with error-dependent damping (Sugihara 2011):
  ``dq = (J^T W J + diag(E + damping + joint_damping))^-1 J^T W e``, ``E = e^T W e / 2``.
* Joint limits: every iterate is clamped to the limits shrunk by ``limit_margin``; joints
  pinned at a limit and pushed outward are frozen for that step and the step is re-solved.
* Deterministic restarts: the seed first, then the ``init`` pose, then fixed pseudo-random seeds.
* A parallel-jaw grasp is symmetric under a 180 deg turn about the approach axis, so the target
  and its flipped twin are both solved; the solution closer to the seed with more joint-limit
  margin wins.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from planner.errors import UnreachableError
from planner.kinematics import (
    WORLD_T_WAIST,
    so3_log,
    tcp_kinematics,
    tcp_poses,
    waist_from_world,
)
from planner.nextage import TCP_OFFSET, ArmName, arm_chain, arm_pose
from planner.types import JointVector, Transform

logger = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]

_TRACKING_RADIUS = 1e-3  # [m] weighted seed error below which one LM step suffices
_STALL_ITERATIONS = 8  # stop when the error has not dropped by 2 % for this long
_FLIP_ABOUT_TCP_Z = np.diag([-1.0, -1.0, 1.0, 1.0])  # 180 deg about the approach axis


@dataclass(frozen=True, slots=True, kw_only=True)
class IKConfig:
    """Settings of the grasp IK solver.

    Attributes:
        position_tolerance: accepted TCP position error [m].
        rotation_tolerance: accepted TCP orientation error [rad].
        converged_position: position error at which iterating stops [m].
        converged_rotation: orientation error at which iterating stops [rad].
        path_tolerance: accepted error per sample of ``track_path``, [m] and [rad].
        max_iterations: iterations per seed.
        random_restarts: number of fixed pseudo-random seeds after the seed and ``init`` pose.
        restart_seed: seed of the generator that draws the restart configurations.
        damping: constant LM damping [m^2].
        torso_damping: extra damping on CHEST_JOINT0 so the arm joints do most of the work [m^2].
        rotation_length: length that converts orientation error to position error [m/rad].
        limit_margin: distance kept from every joint limit [rad].
        max_step: largest joint step per iteration (inf-norm) [rad].
        margin_comfort: joint-limit margin below which a solution is penalised [rad].
        allow_flip: also try the target turned by 180 deg about the approach axis.
    """

    position_tolerance: float = 1e-3
    rotation_tolerance: float = math.radians(1.0)
    converged_position: float = 1e-5
    converged_rotation: float = 1e-4
    path_tolerance: float = 1e-4
    max_iterations: int = 60
    random_restarts: int = 6
    restart_seed: int = 0
    damping: float = 1e-5
    torso_damping: float = 1e-3
    rotation_length: float = 0.1
    limit_margin: float = 1e-3
    max_step: float = 0.4
    margin_comfort: float = 0.1
    allow_flip: bool = True

    def __post_init__(self) -> None:
        positive = ("position_tolerance", "rotation_tolerance", "converged_position",
                    "converged_rotation", "path_tolerance",
                    "rotation_length", "max_step", "margin_comfort")  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"IKConfig.{name} must be finite and > 0, got {value}")
        if self.max_iterations < 1 or self.random_restarts < 0:
            raise ValueError("IKConfig.max_iterations must be >= 1 and random_restarts >= 0")
        if self.damping < 0 or self.torso_damping < 0 or self.limit_margin < 0:
            raise ValueError("IKConfig damping terms and limit_margin must be >= 0")


@dataclass(frozen=True, slots=True, kw_only=True)
class IKSolution:
    """Result of an IK solve.

    Attributes:
        q: (7,) joint positions [torso, J0..J5] [rad].
        position_error: TCP position error [m].
        rotation_error: TCP orientation error [rad].
        iterations: solver iterations summed over all seeds and both yaws tried.
        flipped: True if the target was turned by 180 deg about the approach axis.
        world_T_tcp: (4, 4) the target that was solved (after any flip) [m].
    """

    q: JointVector
    position_error: float
    rotation_error: float
    iterations: int
    flipped: bool
    world_T_tcp: Transform


def top_down_grasp_pose(position: npt.ArrayLike, yaw: float) -> Transform:
    """World TCP pose of a top-down grasp.

    Args:
        position: (3,) TCP position in the world [m].
        yaw: angle of the closing direction (tcp x) from world x about world z [rad].

    Returns:
        (4, 4) world_T_tcp with tcp z = world -z.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    pose = np.eye(4)
    pose[:3, :3] = [[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]
    pose[:3, 3] = np.asarray(position, dtype=np.float64)
    return pose


@functools.cache
def _limits(arm: ArmName, margin: float) -> tuple[FloatArray, FloatArray]:
    """Joint limits (7,) of the chain shrunk by ``margin`` [rad] (cached, read-only)."""
    chain = arm_chain(arm)
    lower = np.array([j.lower for j in chain]) + margin
    upper = np.array([j.upper for j in chain]) - margin
    lower.setflags(write=False)
    upper.setflags(write=False)
    return lower, upper


def _max_reach(arm: ArmName, tcp_offset: float) -> float:
    """Upper bound of the TCP distance from the shoulder (J0 origin) [m]."""
    return sum(float(np.linalg.norm(j.pos)) for j in arm_chain(arm)[2:]) + tcp_offset


@dataclass(frozen=True, slots=True)
class _Problem:
    """Constants of one (arm, use_torso, config) IK problem, built once."""

    lower: FloatArray
    upper: FloatArray
    free: npt.NDArray[np.intp]  # indices of the joints IK may move
    damping: FloatArray  # (len(free),) constant damping [m^2]
    weights: FloatArray  # (6,) task weights [1, 1, 1, L^2, L^2, L^2]
    length_sq: float
    max_step: float


@functools.cache
def _problem(arm: ArmName, use_torso: bool, config: IKConfig) -> _Problem:
    lower, upper = _limits(arm, config.limit_margin)
    free = np.arange(7) if use_torso else np.arange(1, 7)
    damping = np.full(7, config.damping)
    damping[0] += config.torso_damping
    length_sq = config.rotation_length**2
    weights = np.array([1.0, 1.0, 1.0, length_sq, length_sq, length_sq])
    return _Problem(lower=lower, upper=upper, free=free, damping=damping[free], weights=weights,
                    length_sq=length_sq, max_step=config.max_step)  # fmt: skip


def _residual(
    arm: ArmName, q: FloatArray, target: Transform, tcp_offset: float | None
) -> tuple[FloatArray, float, float, FloatArray]:
    """Error (6,) [position; rotation vector] in WAIST, squared norms, and the Jacobian."""
    rot, pos, jac = tcp_kinematics(arm, q, tcp_offset)
    error = np.concatenate([target[:3, 3] - pos, so3_log(target[:3, :3] @ rot.T)])
    ex, ey, ez, wx, wy, wz = error.tolist()
    return error, ex * ex + ey * ey + ez * ez, wx * wx + wy * wy + wz * wz, jac


def _lm_step(problem: _Problem, q: FloatArray, jac: FloatArray, error: FloatArray) -> FloatArray:
    """One damped least-squares step from q; returns the clamped next iterate (7,)."""
    free, lower, upper = problem.free, problem.lower, problem.upper
    cost = float(error @ (problem.weights * error))
    jac_free = jac if free.shape[0] == 7 else jac[:, free]
    weighted_jac_t = jac_free.T * problem.weights
    hessian = weighted_jac_t @ jac_free
    hessian.flat[:: free.shape[0] + 1] += problem.damping + 0.5 * cost
    gradient = weighted_jac_t @ error
    step = np.zeros(7)
    step[free] = np.linalg.solve(hessian, gradient)
    q_new = q + step
    if (q_new < lower).any() or (q_new > upper).any():
        pinned = ((q_new < lower) & (q <= lower + 1e-12)) | ((q_new > upper) & (q >= upper - 1e-12))
        if pinned[free].any():  # freeze joints pinned at a limit and pushed outward, re-solve
            keep = np.flatnonzero(~pinned[free])
            step[:] = 0.0
            step[free[keep]] = np.linalg.solve(hessian[np.ix_(keep, keep)], gradient[keep])
    largest = float(np.abs(step).max())
    if largest > problem.max_step:
        step *= problem.max_step / largest
    return np.minimum(np.maximum(q + step, lower), upper)


def solve_ik_local(
    arm: ArmName,
    waist_T_tcp: Transform,
    q_start: FloatArray,
    *,
    use_torso: bool = True,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> tuple[FloatArray, float, float, int]:
    """Damped least squares from one start configuration, no restarts, no flip.

    Args:
        arm: "larm" or "rarm".
        waist_T_tcp: (4, 4) target TCP pose in the WAIST frame [m].
        q_start: (7,) start configuration [rad].
        use_torso: if False, CHEST_JOINT0 stays at ``q_start[0]``.
        config: solver settings.
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        q (7,) with the lowest error seen [rad], its position error [m], rotation error [rad],
        and the iterations used.
    """
    problem = _problem(arm, use_torso, config)
    q = np.minimum(np.maximum(np.asarray(q_start, dtype=np.float64), problem.lower), problem.upper)
    q[0] = q[0] if use_torso else q_start[0]
    pos_tol_sq, rot_tol_sq = config.converged_position**2, config.converged_rotation**2
    iterations = last_improvement = 0
    best_cost, best = math.inf, (q, math.inf, math.inf)
    while True:
        error, pos_sq, rot_sq, jac = _residual(arm, q, waist_T_tcp, tcp_offset)
        cost = pos_sq + problem.length_sq * rot_sq
        if cost < best_cost:
            if cost < 0.98 * best_cost:
                last_improvement = iterations
            best_cost, best = cost, (q, math.sqrt(pos_sq), math.sqrt(rot_sq))
        if (pos_sq < pos_tol_sq and rot_sq < rot_tol_sq) or iterations >= config.max_iterations:
            break
        if iterations - last_improvement > _STALL_ITERATIONS:
            break
        iterations += 1
        q = _lm_step(problem, q, jac, error)
    q, pos_err, rot_err = best
    return q, pos_err, rot_err, iterations


def _restart_seeds(arm: ArmName, q_seed: FloatArray, config: IKConfig) -> Iterator[FloatArray]:
    """The seed, the ``init`` pose, then fixed pseudo-random arm configurations (lazily)."""
    yield q_seed
    lower, upper = _limits(arm, config.limit_margin)
    centre, half = 0.5 * (lower + upper), 0.4 * (upper - lower)
    rng = np.random.default_rng(config.restart_seed)
    seeds = [arm_pose("init", arm)]
    seeds += [centre + half * rng.uniform(-1.0, 1.0, 7) for _ in range(config.random_restarts)]
    for seed in seeds:
        seed[0] = q_seed[0]  # restarts vary the arm only; the torso starts where it is
        yield seed


def _selection_cost(q: FloatArray, q_seed: FloatArray, arm: ArmName, config: IKConfig) -> float:
    lower, upper = _limits(arm, 0.0)
    margin = np.minimum(q - lower, upper - q)
    penalty = np.clip((config.margin_comfort - margin) / config.margin_comfort, 0.0, None)
    return float(np.linalg.norm(q - q_seed) + penalty.sum())


def solve_grasp_ik(
    arm: ArmName,
    world_T_tcp_target: Transform,
    q_seed: npt.ArrayLike,
    use_torso: bool = True,
    *,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> IKSolution:
    """IK for a TCP pose, e.g. a top-down parallel-jaw grasp (see ``top_down_grasp_pose``).

    Args:
        arm: "larm" or "rarm".
        world_T_tcp_target: (4, 4) target TCP pose in the world frame [m].
        q_seed: (7,) seed [torso, J0..J5] [rad]; also the reference for choosing the yaw.
        use_torso: if False, CHEST_JOINT0 is held at ``q_seed[0]``.
        config: solver settings.
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        The accepted solution (position error < ``position_tolerance``, rotation error <
        ``rotation_tolerance``, all joints within limits).

    Raises:
        UnreachableError: no solution within the joint limits; the message says why.
        ValueError: malformed inputs (shapes, NaN).
    """
    target = np.asarray(world_T_tcp_target, dtype=np.float64)
    q_seed = np.asarray(q_seed, dtype=np.float64).copy()
    if target.shape != (4, 4) or q_seed.shape != (7,):
        raise ValueError(f"need a (4, 4) target, (7,) seed; got {target.shape}, {q_seed.shape}")
    if not (np.all(np.isfinite(target)) and np.all(np.isfinite(q_seed))):
        raise ValueError("IK target or seed contains NaN or inf")
    torso_lower, torso_upper = (float(v[0]) for v in _limits(arm, 0.0))
    if not use_torso and not torso_lower <= q_seed[0] <= torso_upper:
        raise ValueError(f"held torso angle {q_seed[0]:.4f} is outside its joint limits")
    offset = TCP_OFFSET[arm] if tcp_offset is None else float(tcp_offset)
    waist_target = waist_from_world(target)
    _check_reach(arm, waist_target[:3, 3], q_seed[0], use_torso, offset, target)

    yaws = (False, True) if config.allow_flip else (False,)
    total_iterations = 0
    best_miss = (math.inf, math.inf, math.inf)  # (score, position error, rotation error)
    for restart, seed in enumerate(_restart_seeds(arm, q_seed, config)):
        found: list[tuple[float, IKSolution]] = []
        for flipped in yaws:
            goal = waist_target @ _FLIP_ABOUT_TCP_Z if flipped else waist_target
            q, pos_err, rot_err, its = solve_ik_local(
                arm, goal, seed, use_torso=use_torso, config=config, tcp_offset=offset
            )
            total_iterations += its
            if pos_err < config.position_tolerance and rot_err < config.rotation_tolerance:
                solution = IKSolution(
                    q=q, position_error=pos_err, rotation_error=rot_err, iterations=0,
                    flipped=flipped, world_T_tcp=WORLD_T_WAIST @ goal,
                )  # fmt: skip
                found.append((_selection_cost(q, q_seed, arm, config), solution))
            elif pos_err + config.rotation_length * rot_err < best_miss[0]:
                best_miss = (pos_err + config.rotation_length * rot_err, pos_err, rot_err)
        if found:
            if restart:
                logger.debug("%s IK needed %d restarts", arm, restart)
            best = min(found, key=lambda item: item[0])[1]
            return replace(best, iterations=total_iterations)
    logger.debug("%s IK failed at world %s", arm, target[:3, 3])
    raise UnreachableError(
        f"no IK solution for {arm} at world {np.round(target[:3, 3], 4).tolist()} within joint "
        f"limits{'' if use_torso else ' (torso fixed)'}: best error {best_miss[1] * 1e3:.1f} mm, "
        f"{math.degrees(best_miss[2]):.2f} deg after {total_iterations} iterations "
        f"(tolerance {config.position_tolerance * 1e3:.1f} mm, "
        f"{math.degrees(config.rotation_tolerance):.1f} deg)"
    )


def _check_reach(
    arm: ArmName, waist_pos: FloatArray, q_torso: float, use_torso: bool, offset: float,
    world_target: Transform,
) -> None:  # fmt: skip
    """Raise UnreachableError if the target is beyond a crude reach bound (cheap early out)."""
    shoulder = arm_chain(arm)[1].pos  # J0 origin in the chest frame
    if use_torso:  # the shoulder moves on a circle about the chest axis
        radial = math.hypot(waist_pos[0], waist_pos[1]) - math.hypot(shoulder[0], shoulder[1])
        distance = math.hypot(radial, waist_pos[2] - shoulder[2])
    else:
        c, s = math.cos(q_torso), math.sin(q_torso)
        waist_shoulder = np.array([c * shoulder[0] - s * shoulder[1],
                                   s * shoulder[0] + c * shoulder[1], shoulder[2]])  # fmt: skip
        distance = float(np.linalg.norm(waist_pos - waist_shoulder))
    reach = _max_reach(arm, offset)
    if distance > reach:
        raise UnreachableError(
            f"target world {np.round(world_target[:3, 3], 4).tolist()} is {distance:.3f} m from "
            f"the {arm} shoulder, beyond the arm's maximum reach {reach:.3f} m"
        )


def track_path(
    arm: ArmName,
    waist_T_tcp_path: FloatArray,
    q_start: FloatArray,
    progress: FloatArray | None = None,
    *,
    use_torso: bool = True,
    config: IKConfig = IKConfig(),  # noqa: B008 (frozen, immutable)
    tcp_offset: float | None = None,
) -> FloatArray:
    """IK along a densely sampled TCP path, each sample seeded from the previous ones.

    The seed of sample k extrapolates the last two solutions in proportion to the path
    progress. From a seed closer than ``_TRACKING_RADIUS`` one LM step is taken (its error is
    second order in the seed error); farther seeds get a full local solve. All samples are then
    verified with a batched FK; a sample above the path tolerance is solved again.

    Args:
        arm: "larm" or "rarm".
        waist_T_tcp_path: (N, 4, 4) TCP poses in the WAIST frame [m]; sample 0 must be the TCP
            pose at ``q_start`` (it is not solved again).
        q_start: (7,) configuration at sample 0 [rad].
        progress: (N,) increasing path parameter of the samples (the predictor); default index.
        use_torso: if False, CHEST_JOINT0 stays at ``q_start[0]``.
        config: solver settings (tolerances, damping).
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        (N, 7) joint positions [rad], each within ``path_tolerance`` of its target.

    Raises:
        UnreachableError: a sample has no solution within tolerance and joint limits.
    """
    count = waist_T_tcp_path.shape[0]
    progress = np.arange(count, dtype=np.float64) if progress is None else np.asarray(progress)
    problem = _problem(arm, use_torso, config)
    path = np.empty((count, 7))
    path[0] = q_start
    for k in range(1, count):
        seed = path[k - 1]
        if k >= 2 and progress[k - 1] > progress[k - 2]:
            ratio = (progress[k] - progress[k - 1]) / (progress[k - 1] - progress[k - 2])
            seed = seed + ratio * (path[k - 1] - path[k - 2])
        error, pos_sq, rot_sq, jac = _residual(arm, seed, waist_T_tcp_path[k], tcp_offset)
        if pos_sq + problem.length_sq * rot_sq < _TRACKING_RADIUS**2:
            path[k] = _lm_step(problem, seed, jac, error)
        else:
            path[k] = solve_ik_local(arm, waist_T_tcp_path[k], seed, use_torso=use_torso,
                                     config=config, tcp_offset=tcp_offset)[0]  # fmt: skip
        if not use_torso:
            path[k, 0] = q_start[0]
    reached = tcp_poses(arm, path, tcp_offset)
    pos_err = np.linalg.norm(reached[:, :3, 3] - waist_T_tcp_path[:, :3, 3], axis=1)
    cos_rot = (np.einsum("nij,nij->n", reached[:, :3, :3], waist_T_tcp_path[:, :3, :3]) - 1) / 2
    rot_err = np.arccos(np.clip(cos_rot, -1.0, 1.0))
    for k in np.flatnonzero((pos_err > config.path_tolerance) | (rot_err > config.path_tolerance)):
        path[k], pos_err[k], rot_err[k], _ = solve_ik_local(
            arm, waist_T_tcp_path[k], path[k], use_torso=use_torso, config=config,
            tcp_offset=tcp_offset,
        )  # fmt: skip
        if pos_err[k] > config.path_tolerance or rot_err[k] > config.path_tolerance:
            where = np.round((WORLD_T_WAIST @ waist_T_tcp_path[k])[:3, 3], 4).tolist()
            raise UnreachableError(
                f"{arm} path sample {k}/{count - 1} at world {where} not reachable within joint "
                f"limits: error {pos_err[k] * 1e3:.2f} mm, {math.degrees(rot_err[k]):.2f} deg"
            )
    return path
