"""One Levenberg-Marquardt step of the arm-chain IK, with joint bounds (the solver's inner loop).

``dq = (J^T W J + diag(E + damping + joint_damping))^-1 J^T W e`` with ``E = e^T W e / 2``
(error-dependent damping, Sugihara 2011) and ``W = diag(1, 1, 1, L^2, L^2, L^2)``. Iterates are
clamped to the bounds; joints pinned at a bound and pushed outward are frozen for that step and
the step is re-solved. ``planner.motion.ik`` builds the problem from an ``IKConfig`` and loops.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.motion.kinematics import so3_log, tcp_kinematics
from planner.nextage import ArmName, arm_chain
from planner.types import Transform

FloatArray = npt.NDArray[np.float64]


@functools.cache
def solver_bounds(
    arm: ArmName, use_torso: bool, torso_range: tuple[float, float], margin: float
) -> tuple[FloatArray, FloatArray]:
    """Bounds (7,) of the IK search [rad]: joint limits shrunk by ``margin`` (cached, read-only).

    Args:
        arm: "larm" or "rarm".
        use_torso: if True, CHEST_JOINT0 is also bounded by ``torso_range``; if False it is
            held, so its bounds are infinite (clamping could only shift it off the held angle).
        torso_range: (lower, upper) CHEST_JOINT0 range [rad].
        margin: distance kept from every joint limit [rad].
    """
    chain = arm_chain(arm)
    lower = np.array([j.lower for j in chain]) + margin
    upper = np.array([j.upper for j in chain]) - margin
    if use_torso:
        lower[0], upper[0] = max(lower[0], torso_range[0]), min(upper[0], torso_range[1])
    else:
        lower[0], upper[0] = -math.inf, math.inf
    lower.setflags(write=False)
    upper.setflags(write=False)
    return lower, upper


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class LMProblem:
    """Constants of one IK problem, built once per (arm, use_torso, config).

    Attributes:
        lower, upper: (7,) bounds of the iterates [rad] (see ``solver_bounds``).
        free: indices of the joints IK may move.
        damping: (len(free),) constant damping [m^2].
        weights: (6,) task weights [1, 1, 1, L^2, L^2, L^2].
        length_sq: L^2, squared rotation length [m^2/rad^2].
        max_step: largest joint step per iteration (inf-norm) [rad].
    """

    lower: FloatArray
    upper: FloatArray
    free: npt.NDArray[np.intp]
    damping: FloatArray
    weights: FloatArray
    length_sq: float
    max_step: float


def lm_problem(
    arm: ArmName, use_torso: bool, *, torso_range: tuple[float, float], limit_margin: float,
    damping: float, torso_damping: float, rotation_length: float, max_step: float,
) -> LMProblem:  # fmt: skip
    """Build the problem constants (units as in ``planner.motion.ik.IKConfig``)."""
    lower, upper = solver_bounds(arm, use_torso, torso_range, limit_margin)
    free = np.arange(7) if use_torso else np.arange(1, 7)
    joint_damping = np.full(7, damping)
    joint_damping[0] += torso_damping
    length_sq = rotation_length**2
    weights = np.array([1.0, 1.0, 1.0, length_sq, length_sq, length_sq])
    return LMProblem(lower=lower, upper=upper, free=free, damping=joint_damping[free],
                     weights=weights, length_sq=length_sq, max_step=max_step)  # fmt: skip


def residual(
    arm: ArmName, q: FloatArray, target: Transform, tcp_offset: float | None
) -> tuple[FloatArray, float, float, FloatArray]:
    """TCP error of q (7,) [rad] w.r.t. a (4, 4) WAIST target [m].

    Returns:
        error (6,) [position [m]; rotation vector [rad]] in WAIST, its squared position [m^2]
        and rotation [rad^2] norms, and the (6, 7) Jacobian.
    """
    rot, pos, jac = tcp_kinematics(arm, q, tcp_offset)
    error = np.concatenate([target[:3, 3] - pos, so3_log(target[:3, :3] @ rot.T)])
    ex, ey, ez, wx, wy, wz = error.tolist()
    return error, ex * ex + ey * ey + ez * ez, wx * wx + wy * wy + wz * wz, jac


def lm_step(problem: LMProblem, q: FloatArray, jac: FloatArray, error: FloatArray) -> FloatArray:
    """One damped least-squares step from q (7,) [rad]; returns the clamped next iterate (7,)."""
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
