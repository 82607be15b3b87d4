"""The simulated cell behind the driver interface: MuJoCo stepping, 200 Hz streaming.

Like hrpsys on the real robot, the driver streams position setpoints at the controller period
(5 ms) and clamps each step to the real per-joint velocity limit (the SoftErrorLimiter's job).
Between two setpoints the simulated servo holds a first-order ramp along the commanded
velocity, and adds velocity and inverse-dynamics feed-forward (ctrl = q + (kv qd + tau) / kp,
tau = M(q) qdd + bias - passive, contacts ignored) so that the position actuator tracks a
moving setpoint within ~1 mrad, as the real robot's stiff geared servos do.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from drivers.base import (
    Arm,
    ExecutionReport,
    GripperCommand,
    GripperState,
    JointState,
    Wrench,
    validate_trajectories,
)
from drivers.errors import ExecutionFault, NotConnectedError, SensorUnavailableError
from planner.gripper import GRIPPER
from planner.nextage import JOINT_BY_NAME, JOINT_NAMES
from planner.types import DepthFrame, Intrinsics, JointTrajectory
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.world import TwinWorld

log = logging.getLogger(__name__)

CONTROL_PERIOD = 0.005  # s, hrpsys dt on the real robot (200 Hz)
FAULT_TRACKING_ERROR = 0.05  # rad; beyond this the arm is blocked (collision) -> stop, fault
GRIPPER_OPEN_CTRL = GRIPPER.half_opening  # m half opening (48 mm gap)
GRIPPER_CLOSE_CTRL = -0.01  # m, below the range: the grip force saturates at forcerange
GRIPPER_TIMEOUT = 0.6  # s of sim time to let a pneumatic stroke settle
FT_NOISE = 0.05  # N, white noise of one wrist force sample (a Dynpick-class 6-axis sensor)
FT_SETTLE = 1 / 3  # share of a wrench window discarded while the arm's sway decays


class SimDriver:
    """CellDriver on a TwinWorld (the twin's physics and its top-down camera).

    ``on_step``, if set, is called with the sim time after every physics step (telemetry
    uses it to sample body poses while the robot moves).
    """

    joint_names = JOINT_NAMES

    def __init__(self, world: TwinWorld, camera: CameraConfig | None = None,
                 on_step: Callable[[float], None] | None = None, *,
                 ft_noise: float = FT_NOISE, ft_seed: int = 0) -> None:
        self.world = world
        self.ft_noise = ft_noise
        self._ft_rng = np.random.default_rng(ft_seed)
        self.camera_config = camera if camera is not None else CameraConfig()
        self._camera: SimDepthCamera | None = None
        self._connected = False
        m = world.model
        act = world.robot_act
        self._kp = m.actuator_gainprm[act, 0].copy()
        self._kv = -m.actuator_biasprm[act, 2].copy()
        self._vmax = np.array([JOINT_BY_NAME[n].velocity for n in JOINT_NAMES])
        self._lo = m.actuator_ctrlrange[act, 0].copy()
        self._hi = m.actuator_ctrlrange[act, 1].copy()
        self._qacc = np.zeros(m.nv)
        self._tau = np.zeros(m.nv)
        self.intrinsics: Intrinsics | None = None
        self.on_step = on_step
        # the joints this driver commands (all 15 here; one arm's in a two-arm cell)
        self._commands = np.ones(len(JOINT_NAMES), bool)

    # ---- lifecycle ----------------------------------------------------------------------
    def connect(self) -> None:
        """Create the camera renderer; the world itself is always there."""
        self._camera = SimDepthCamera(self.world, self.camera_config)
        self.intrinsics = self._camera.intrinsics
        self._connected = True

    def disconnect(self) -> None:
        """Release the renderer (idempotent)."""
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        self._connected = False

    def __enter__(self) -> SimDriver:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()

    def _require(self) -> None:
        if not self._connected:
            raise NotConnectedError("sim driver: call connect() first")

    # ---- state --------------------------------------------------------------------------
    def read_joints(self) -> JointState:
        """Measured joint positions and velocities, stamped with sim time."""
        self._require()
        return JointState(position=self.world.robot_q(), velocity=self.world.robot_qd(),
                          stamp=float(self.world.data.time))

    # ---- motion -------------------------------------------------------------------------
    def _merge(self, trajectories: Sequence[JointTrajectory], q_now: npt.NDArray[np.float64]
               ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Resample groups onto one 5 ms grid as (N, 15) positions; untouched joints hold."""
        duration = max(t.duration for t in trajectories)
        n = int(np.ceil(duration / CONTROL_PERIOD - 1e-9)) + 1
        grid = np.minimum(np.arange(n) * CONTROL_PERIOD, duration)
        q = np.tile(q_now, (n, 1))
        moving = np.zeros(len(JOINT_NAMES), bool)
        for traj in trajectories:
            for col, name in enumerate(traj.joint_names):
                j = JOINT_NAMES.index(name)
                q[:, j] = np.interp(grid, traj.t, traj.q[:, col])
                moving[j] = True
        return grid, q, moving

    def execute(self, trajectories: Sequence[JointTrajectory]) -> ExecutionReport:
        """Stream the trajectories at 200 Hz through the velocity limiter; block until done."""
        self._require()
        w = self.world
        q_now = w.robot_q()
        planned = validate_trajectories(trajectories, q_now)
        grid, q_plan, moving = self._merge(trajectories, q_now)
        # SoftErrorLimiter: each 5 ms step moves at most vmax * dt.
        q_cmd = q_plan.copy()
        step_max = self._vmax * CONTROL_PERIOD
        limited = False
        for k in range(1, len(q_cmd)):
            delta = q_plan[k] - q_cmd[k - 1]
            clipped = np.clip(delta, -step_max, step_max)
            limited |= bool(np.any(np.abs(delta - clipped) > 1e-9))
            q_cmd[k] = q_cmd[k - 1] + clipped
        qd_cmd = np.zeros_like(q_cmd)
        qd_cmd[:-1] = np.diff(q_cmd, axis=0) / CONTROL_PERIOD
        qdd_cmd = np.zeros_like(q_cmd)
        qdd_cmd[1:-1] = np.diff(qd_cmd[:-1], axis=0) / CONTROL_PERIOD
        measured = np.empty_like(q_cmd)
        d = w.data
        act = w.robot_act[self._commands]
        own = self._commands
        self._before_motion(grid, q_cmd)  # may hold still first (a two-arm twin's bin claim)
        t0 = d.time
        k_last = -1
        total = grid[-1]
        while True:
            tau = d.time - t0
            k = min(int(tau / CONTROL_PERIOD + 1e-9), len(grid) - 1)
            if k != k_last:
                measured[k] = w.robot_q()
                err = np.abs(measured[k] - q_cmd[k])[moving]
                if err.size and err.max() > FAULT_TRACKING_ERROR:
                    self.stop()
                    joint = JOINT_NAMES[int(np.flatnonzero(moving)[err.argmax()])]
                    raise ExecutionFault(
                        f"tracking error {err.max():.3f} rad at t={tau:.3f} s ({joint}): the "
                        f"arm is blocked (collision?); stopped and holding")
                k_last = k
                self._at_sample(k)
            if tau >= total - 1e-9:
                break
            setpoint = q_cmd[k] + qd_cmd[k] * (tau - grid[k])
            ff = (self._kv * qd_cmd[k] + self._inverse_dynamics(qdd_cmd[k])) / self._kp
            d.ctrl[act] = np.clip(setpoint + ff, self._lo, self._hi)[own]
            self._step()
        d.ctrl[act] = np.clip(q_cmd[-1], self._lo, self._hi)[own]
        self._after_motion()
        w.check_health()
        err = np.abs(measured - q_cmd)[:, moving]
        return ExecutionReport(
            groups=tuple(t.group for t in trajectories), t=grid, q_commanded=q_cmd,
            q_measured=measured, planned_duration=planned, duration=float(d.time - t0),
            max_tracking_error=float(err.max()) if err.size else 0.0, velocity_limited=limited)

    def _step(self) -> None:
        """One physics step (``on_step`` after it)."""
        mujoco.mj_step(self.world.model, self.world.data)
        if self.on_step is not None:
            self.on_step(self.world.data.time)

    def _before_motion(self, grid: npt.NDArray[np.float64], q_cmd: npt.NDArray[np.float64]
                       ) -> None:
        """Called with a validated motion's (N,) time grid [s] and (N, 15) commands [rad]
        before its first step (a two-arm cell claims the bin here)."""

    def _at_sample(self, k: int) -> None:
        """Called when a motion reaches its sample ``k``."""

    def _after_motion(self) -> None:
        """Called after a motion's last step."""

    def _inverse_dynamics(self, qdd: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(15,) joint torques [Nm] for accelerations ``qdd`` at the current state, no contacts."""
        w = self.world
        dof = w.robot_dof
        self._qacc[dof] = qdd
        mujoco.mj_mulM(w.model, w.data, self._tau, self._qacc)
        return self._tau[dof] + w.data.qfrc_bias[dof] - w.data.qfrc_passive[dof]

    def stop(self) -> None:
        """Hold the current position."""
        w = self.world
        w.data.ctrl[w.robot_act[self._commands]] = np.clip(
            w.robot_q(), self._lo, self._hi)[self._commands]

    # ---- gripper ------------------------------------------------------------------------
    def gripper(self, arm: Arm, command: GripperCommand) -> GripperState:
        """Pneumatic on/off: drive the fingers open or closed and wait until they settle."""
        self._require()
        if arm not in ("larm", "rarm") or command not in ("open", "close"):
            raise ValueError(f"gripper({arm!r}, {command!r}): arm larm|rarm, command open|close")
        w = self.world
        w.data.ctrl[w.gripper_act[arm]] = GRIPPER_OPEN_CTRL if command == "open" \
            else GRIPPER_CLOSE_CTRL
        dof = w.finger_dof[arm]
        t0 = float(w.data.time)
        steps = int(GRIPPER_TIMEOUT / w.model.opt.timestep)
        for i in range(steps):
            self._step()
            if i > 25 and abs(w.data.qvel[dof]) < 1e-4:
                break
        return GripperState(arm=arm, command=command, width=w.finger_opening(arm), measured=True,
                            duration=float(w.data.time) - t0)

    # ---- wrist force/torque -------------------------------------------------------------
    def has_wrist_sensor(self, arm: Arm) -> bool:
        """Both hands of the twin carry a wrist F/T sensor."""
        return arm in self.world.wrist_ft

    def wrist_noise_state(self) -> dict[str, Any]:
        """The wrist force sensor's noise generator state (``numpy`` bit-generator state): a
        replay that puts it back (``set_wrist_noise_state``) draws the same noise again."""
        return copy.deepcopy(dict(self._ft_rng.bit_generator.state))

    def set_wrist_noise_state(self, state: dict[str, Any]) -> None:
        """Put back a state from ``wrist_noise_state``.

        Raises:
            ValueError: ``state`` is not a state of this driver's generator.
        """
        try:
            self._ft_rng.bit_generator.state = copy.deepcopy(state)
        except (TypeError, ValueError, KeyError) as e:
            raise ValueError(f"not a wrist noise state of this driver: {e}") from e

    def measure_wrench(self, arm: Arm, window: float) -> Wrench:
        """Hold position for ``window`` [s] of sim time and average the wrist sensor over its
        last two thirds (the first third lets the arm's sway decay), with sensor noise."""
        self._require()
        if not self.has_wrist_sensor(arm):
            raise SensorUnavailableError(f"no wrist force sensor on {arm}")
        if not window > 0:
            raise ValueError(f"wrench window must be > 0 s, got {window}")
        w = self.world
        steps = max(3, int(round(window / w.model.opt.timestep)))
        forces, torques = [], []
        for i in range(steps):
            self._step()
            if i >= steps * FT_SETTLE:
                f, t = w.wrist_wrench(arm)
                forces.append(f)
                torques.append(t)
        w.check_health()
        n = len(forces)
        noise = self._ft_rng.normal(0.0, self.ft_noise, size=(n, 3))
        return Wrench(arm=arm, force=np.mean(np.asarray(forces) + noise, axis=0),
                      torque=np.mean(torques, axis=0), samples=n,
                      window=steps * w.model.opt.timestep)

    # ---- camera -------------------------------------------------------------------------
    def capture(self) -> DepthFrame:
        """Render one depth frame of the current world."""
        self._require()
        assert self._camera is not None
        mujoco.mj_forward(self.world.model, self.world.data)
        return self._camera.capture()
