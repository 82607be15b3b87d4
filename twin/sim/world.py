"""The simulated cell: one MuJoCo model and data with named handles to robot, hands and parts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from planner.layout import CellLayout, default_cell_layout
from planner.nextage import JOINTS, POSE_ORDER, named_pose
from twin.errors import SimulationError
from twin.sim.scene import ARMS, PARKING_XY, PARKING_Z, CellModel, build_cell

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)  # hrpsys names, table order

# The default cell's bin and trays (config/cell.toml), for code not yet handed a layout: a
# TwinWorld reads its own ``layout``, which may be another cell's.
_CELL = default_cell_layout()
BIN_CENTER_XY = np.array(_CELL.bin.center_xy)  # bin interior centre (x, y) [m]
BIN_INNER_HALF = np.array(_CELL.bin.inner_half)  # its half extents [m]
BIN_FLOOR_Z = _CELL.bin.floor_z
BIN_RIM_Z = _CELL.bin.rim_z
TRAY_CENTER: dict[str, npt.NDArray[np.float64]] = {
    a: np.array([*t.center_xy, t.floor_z]) for a, t in _CELL.trays.items()}
TRAY_INNER_HALF = np.array(_CELL.trays["larm"].inner_half)

_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_INERTIA,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


@dataclass(frozen=True, slots=True, eq=False)
class NominalPhysics:
    """The compiled model's parameters that physics jitter scales (``twin.sim.jitter``).

    Attributes:
        geom_friction: (ngeom, 3) sliding, torsional, rolling friction.
        body_mass: (nbody,) [kg].
        body_inertia: (nbody, 3) principal inertia [kg m^2].
    """

    geom_friction: npt.NDArray[np.float64]
    body_mass: npt.NDArray[np.float64]
    body_inertia: npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class PartHandle:
    """Ids of one free part.

    Attributes:
        index: slot index.
        kind: part kind: "c", "s", a shipped shape's stem or a part file's path.
        body: free (root) body id; its qpos position is the part's centre of mass.
        link: id of the child body that carries the geoms and the mass.
        qpos: qpos address of its free joint (7 values: pos, quat wxyz).
        dof: dof address (6 values).
        geoms: geom ids of its capsules/boxes.
        weld: id of its (inactive) lifter weld.
    """

    index: int
    kind: str
    body: int
    link: int
    qpos: int
    dof: int
    geoms: tuple[int, ...]
    weld: int


class TwinWorld:
    """MuJoCo model + data of the cell, with id lookups done once at construction."""

    def __init__(self, part_kinds: Sequence[str], cell: CellModel | None = None,
                 layout: CellLayout | None = None) -> None:
        """Build the cell with ``part_kinds`` laid out as ``layout`` (default config/cell.toml),
        or wrap an already built ``cell`` (then ``layout`` must be None or its own)."""
        if cell is not None and layout is not None and layout != cell.layout:
            raise ValueError("TwinWorld: the given cell was built from another layout")
        self.cell = cell or build_cell(part_kinds, layout)
        self.layout: CellLayout = self.cell.layout
        self.model: mujoco.MjModel = self.cell.model
        self.data = mujoco.MjData(self.model)
        m, names = self.model, self.cell.names
        self.joint_qpos = {n: int(m.joint(names.joints[n]).qposadr[0]) for n in JOINT_NAMES}
        self.joint_dof = {n: int(m.joint(names.joints[n]).dofadr[0]) for n in JOINT_NAMES}
        self.actuator = {n: int(m.actuator(names.actuators[n]).id) for n in JOINT_NAMES}
        self.robot_body = int(m.body(names.robot).id)  # the robot's root (attachment frame)
        self.link_body = {n: int(m.body(b).id) for n, b in names.links.items()}
        self.robot_qpos = np.array([self.joint_qpos[n] for n in JOINT_NAMES])
        self.robot_dof = np.array([self.joint_dof[n] for n in JOINT_NAMES])
        self.robot_act = np.array([self.actuator[n] for n in JOINT_NAMES])
        self.gripper_act = {a: int(m.actuator(names.gripper[a]).id) for a in ARMS}
        self.finger_qpos = {a: int(m.joint(names.fingers[a][0]).qposadr[0]) for a in ARMS}
        self.finger_dof = {a: int(m.joint(names.fingers[a][0]).dofadr[0]) for a in ARMS}
        self.finger_geoms = {
            a: (m.geom(names.finger_geoms[a][0]).id, m.geom(names.finger_geoms[a][1]).id)
            for a in ARMS
        }  # fmt: skip
        self.tcp_site = {a: int(m.site(names.tcp[a]).id) for a in ARMS}
        # sensordata slices of each wrist's (force, torque), 3 values each [N], [Nm]
        self.wrist_ft = {a: tuple(slice(int(m.sensor(n).adr[0]), int(m.sensor(n).adr[0]) + 3)
                                  for n in names.wrist_ft[a]) for a in ARMS}
        self.lifter_mocap = int(m.body_mocapid[m.body(names.lifter).id])
        self.parts: tuple[PartHandle, ...] = tuple(self._part_handle(i, k)
                                                   for i, k in enumerate(self.cell.part_kinds))
        self._part_of_body = np.full(m.nbody, -1)
        for p in self.parts:
            self._part_of_body[m.body_rootid == p.body] = p.index
        self.part_of_geom = self._part_of_body[m.geom_bodyid]
        self.nominal = NominalPhysics(geom_friction=m.geom_friction.copy(),
                                      body_mass=m.body_mass.copy(),
                                      body_inertia=m.body_inertia.copy())
        self.reset(dict(zip(POSE_ORDER, named_pose("off"), strict=True)))

    def _part_handle(self, i: int, kind: str) -> PartHandle:
        m, names = self.model, self.cell.names
        body = m.body(names.parts[i]).id
        jnt = m.body_jntadr[body]
        geoms = tuple(int(g) for g in np.nonzero(m.body_rootid[m.geom_bodyid] == body)[0])
        link = m.body(names.part_links[i]).id
        return PartHandle(index=i, kind=kind, body=body, link=link, qpos=int(m.jnt_qposadr[jnt]),
                          dof=int(m.jnt_dofadr[jnt]), geoms=geoms,
                          weld=m.equality(names.welds[i]).id)

    # ---- robot -------------------------------------------------------------------------
    def set_robot_pose(self, q: npt.ArrayLike | Mapping[str, float]) -> None:
        """Teleport the robot to joint positions (15 values in JOINT_NAMES order, or a dict).

        Only for resets between runs: the pick cycle moves the robot through the driver.
        """
        if isinstance(q, Mapping):
            for name, value in q.items():
                self.data.qpos[self.joint_qpos[name]] = value
                self.data.ctrl[self.actuator[name]] = value
        else:
            q = np.asarray(q, dtype=np.float64)
            self.data.qpos[self.robot_qpos] = q
            self.data.ctrl[self.robot_act] = q
        self.data.qvel[self.robot_dof] = 0.0

    def robot_q(self) -> npt.NDArray[np.float64]:
        """(15,) measured joint positions [rad] in JOINT_NAMES order."""
        return self.data.qpos[self.robot_qpos].copy()

    def robot_qd(self) -> npt.NDArray[np.float64]:
        """(15,) measured joint velocities [rad/s] in JOINT_NAMES order."""
        return self.data.qvel[self.robot_dof].copy()

    def finger_opening(self, arm: str) -> float:
        """Gap between the finger pads [m] (twice the coupled half-opening)."""
        return float(2.0 * max(self.data.qpos[self.finger_qpos[arm]], 0.0))

    def nominal_part_masses(self) -> tuple[float, ...]:
        """The nominal mass [kg] of each part kind in the twin (its definition's, whatever
        physics perturbation is applied), in the order the kinds first appear."""
        masses: dict[str, float] = {}
        for p in self.parts:
            sub = self.model.body_rootid == p.body
            masses.setdefault(p.kind, float(self.nominal.body_mass[sub].sum()))
        return tuple(masses.values())

    def nominal_part_widths(self) -> tuple[float, ...]:
        """The thinnest section [m] of each part kind (a wire's diameter, a strip's
        thickness), in the order of ``nominal_part_masses``: the narrowest finger gap a part
        of that kind leaves (``planner.verify.load.LoadConfig.part_widths``)."""
        widths: dict[str, float] = {}
        for p in self.parts:
            widths.setdefault(p.kind, self.cell.part_shapes[p.index].min_section)
        return tuple(widths.values())

    def wrist_wrench(self, arm: str) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(force (3,) [N], torque (3,) [Nm]) of ``arm``'s wrist F/T sensor in its frame, as
        the last physics step computed them."""
        f, t = self.wrist_ft[arm]
        return self.data.sensordata[f].copy(), self.data.sensordata[t].copy()

    # ---- parts -------------------------------------------------------------------------
    def part_positions(self) -> npt.NDArray[np.float64]:
        """(N, 3) part centre-of-mass positions [m] in the world.

        Read from qpos (always current, unlike xpos after mj_step): part geometry is centred on
        its centre of mass, so the free joint's position is the COM.
        """
        return np.array([self.data.qpos[p.qpos:p.qpos + 3] for p in self.parts]).reshape(-1, 3)

    def set_part_pose(self, i: int, pos: npt.ArrayLike, quat: npt.ArrayLike) -> None:
        """Place part ``i`` at ``pos`` [m] with orientation ``quat`` (w, x, y, z), at rest."""
        p = self.parts[i]
        self.data.qpos[p.qpos:p.qpos + 3] = pos
        self.data.qpos[p.qpos + 3:p.qpos + 7] = np.asarray(quat) / np.linalg.norm(quat)
        self.data.qvel[p.dof:p.dof + 6] = 0.0

    def park_part(self, i: int) -> None:
        """Move part ``i`` out of play: lying flat on the floor, 10 m away from the cell."""
        z = PARKING_Z + self.cell.part_shapes[i].thickness / 2
        self.set_part_pose(i, [PARKING_XY[0] + 0.3 * i, PARKING_XY[1], z], [1, 0, 0, 0])

    def parts_in_bin(self, margin: float = 0.0) -> npt.NDArray[np.bool_]:
        """(N,) True for parts whose centre lies inside the bin interior (above its floor)."""
        pos = self.part_positions()
        b = self.layout.bin
        inside = np.all(np.abs(pos[:, :2] - np.array(b.center_xy)) <= np.array(b.inner_half)
                        + margin, axis=1)
        return inside & (pos[:, 2] > b.floor_z - 0.005) & (pos[:, 2] < b.rim_z + 0.3)

    def parts_in_tray(self, arm: str) -> npt.NDArray[np.bool_]:
        """(N,) True for parts resting in the drop tray on ``arm``'s side."""
        pos = self.part_positions()
        t = self.layout.trays[arm]  # type: ignore[index]  # arm: "larm" | "rarm"
        inside = np.all(np.abs(pos[:, :2] - np.array(t.center_xy)) <= np.array(t.inner_half)
                        + 0.01, axis=1)
        return inside & (pos[:, 2] > t.floor_z - 0.005) & (pos[:, 2] < t.floor_z + 0.15)

    # ---- state -------------------------------------------------------------------------
    def reset(self, q: npt.ArrayLike | Mapping[str, float]) -> None:
        """Forget all history: MuJoCo's reset, every part parked, the robot at ``q``.

        What follows then depends on ``q`` alone (a benchmark "repour" pours the same pile
        whatever the previous picks did; solver warm starts and time are reset too).
        """
        mujoco.mj_resetData(self.model, self.data)
        for p in self.parts:
            self.park_part(p.index)
        self.set_robot_pose(q)
        mujoco.mj_forward(self.model, self.data)

    def snapshot(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        """The integration state (time, qpos, qvel, ctrl, mocap, active welds, warmstart) and
        the solver-warning counters that :meth:`check_health` reads.

        With :meth:`restore`, try a pick and undo it exactly (``twin dataset`` labels several
        candidates of one pile state this way). The sim driver keeps no state of its own. Model
        fields are not part of it (``oracle.weld_lift`` edits ``eq_data``; picks do not).
        """
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        warnings = np.array([self.data.warning[i].number for i in range(len(self.data.warning))])
        return state, warnings

    def restore(self, snap: tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]) -> None:
        """Return to a :meth:`snapshot` (bit-exact: the next steps repeat what followed it)."""
        state, warnings = snap
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        for i, n in enumerate(warnings):
            self.data.warning[i].number = int(n)
        mujoco.mj_forward(self.model, self.data)

    # ---- stepping ----------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps of ``model.opt.timestep``."""
        mujoco.mj_step(self.model, self.data, nstep=n)

    def check_health(self) -> None:
        """Raise SimulationError on NaN state or any solver warning since the last reset."""
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationError("NaN or inf in the simulation state")
        fired = [mujoco.mjtWarning(w).name for w in _BAD_WARNINGS if d.warning[w].number > 0]
        if fired:
            raise SimulationError(f"MuJoCo warnings fired: {', '.join(fired)}")

    def kinetic_energy_parts(self) -> float:
        """Kinetic energy [J] of all parts (a settling measure)."""
        total = 0.0
        for p in self.parts:
            v = self.data.qvel[p.dof:p.dof + 6]
            total += 0.5 * self.model.body_subtreemass[p.body] * float(v[:3] @ v[:3])
        return total
