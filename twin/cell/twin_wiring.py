"""The twin's wiring of the pick cycle: the oracle judges every lift, the twin collision-checks
every planned motion. Only the twin's runs (and tests, benchmarks) import this module: the
shared cycle modules know no simulator.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from drivers.base import CellDriver
from planner.config import PlannerConfig
from planner.layout import ARMS, CellLayout
from planner.motion.place import world_tcp
from planner.nextage import ArmName, arm_chain_index
from planner.presets import DEFAULT_PRESET, preset
from planner.verify.config import VerifyConfig
from planner.verify.load import LoadConfig
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.judges import LiftVerdict
from twin.cell.observer import CycleObserver
from twin.cell.ops import Ranker
from twin.cell.poses import drop_pose, observe_pose, staging_config
from twin.cell.recovery import RecoveryConfig
from twin.cell.strategy import strategy_for
from twin.sim.census import at_staging
from twin.sim.collision import CellCollisionChecker
from twin.sim.oracle import lift_report
from twin.sim.parts import PartShape
from twin.sim.world import TwinWorld


class OracleJudge:
    """The pick cycle's ``LiftJudge`` on the twin: counts lifted parts with ground truth.

    ``own_arm``: both arms work at once, and a lift counts only the parts that lay nearer this
    arm's hand than the other's when it went in (the other arm may lift its own part meanwhile).
    """

    def __init__(self, world: TwinWorld, own_arm: ArmName | None = None) -> None:
        self.world = world
        self.own_arm = own_arm
        self._z_before: npt.NDArray[np.float64] | None = None
        self._mine: npt.NDArray[np.bool_] | None = None
        self._in_tray: dict[str, npt.NDArray[np.bool_]] = {}
        self._pickable: npt.NDArray[np.bool_] | None = None

    def start_cycle(self) -> None:
        """Remember which parts already lie in each output tray, and which the cycle can pick
        (in the bin or at a staging spot)."""
        w = self.world
        self._in_tray = {arm: w.parts_in_tray(arm) for arm in ("larm", "rarm")}
        self._pickable = w.parts_in_bin() | at_staging(w, "larm") | at_staging(w, "rarm")

    def delivered(self, arm: str) -> int:
        """Parts newly resting in ``arm``'s output tray since ``start_cycle`` that the cycle
        could have picked: a part an earlier delivery left on the tray's wall, knocked in by
        this one, is not this cycle's (a soak counted such a cycle as a false accept)."""
        now = self.world.parts_in_tray(arm)
        before = self._in_tray.get(arm, np.zeros_like(now))
        pickable = self._pickable if self._pickable is not None else np.ones_like(now)
        return int(np.sum(now & ~before & pickable))

    def before_pick(self) -> None:
        """Remember every part's height before the hand enters the pile."""
        parts = self.world.part_positions()
        self._z_before = parts[:, 2].copy()
        if self.own_arm is not None:
            q = self.world.robot_q()
            hands = {arm: world_tcp(arm, q[list(arm_chain_index(arm))])[:2, 3] for arm in ARMS}
            other = next(a for a in ARMS if a != self.own_arm)
            self._mine = (np.linalg.norm(parts[:, :2] - hands[self.own_arm], axis=1)
                          < np.linalg.norm(parts[:, :2] - hands[other], axis=1))

    def after_lift(self, arm: str, width: float) -> LiftVerdict:
        """Count the parts that rose with the hand and those held between the fingers."""
        if self._z_before is None:
            raise RuntimeError("after_lift() before before_pick()")
        report = lift_report(self.world, self._z_before, arm)
        lifted = report.lifted
        if self._mine is not None:
            lifted = tuple(i for i in lifted if self._mine[i])
        return LiftVerdict(n_lifted=len(lifted), held=len(report.held), lifted=lifted)


def staging_for_parts(cfg: VerifyConfig, shapes: Sequence[PartShape]) -> VerifyConfig:
    """``cfg`` with its "one part lying flat is never taller" bound raised for parts that lie
    higher than the thickest calibrated kind (the C ring's 10 mm): by the difference, so a
    lone 28 mm coil spring is not taken for a part standing in another. Parts no thicker
    than C and S leave ``cfg`` as it is."""
    calibrated = max(m.thickness for m in cfg.kinds.values())
    thickest = max((s.thickness for s in shapes), default=0.0)
    if thickest <= calibrated:
        return cfg
    return dataclasses.replace(cfg, tall_height=cfg.tall_height + thickest - calibrated)


def twin_cycle(world: TwinWorld, driver: CellDriver, method: str, arm: str = "larm", *,
               verify: bool, planner: PlannerConfig | None = None,
               rerank: Ranker | None = None, observers: Sequence[CycleObserver] = (),
               layout: CellLayout | None = None, load_check: bool = True,
               learned_masses: bool = True, recovery: RecoveryConfig | None = None,
               both_arms: bool = False) -> PickCycle:
    """The twin's pick cycle for grasp method ``method`` (``planner.grasp.methods``).

    The oracle judges every lift, the twin collision-checks every planned motion, and
    ``rerank`` (``CnnRanker.rank`` for "cnn") re-orders the planner's candidates.
    ``planner`` is the starting configuration (default: ``planner.presets.DEFAULT_PRESET``).
    ``verify`` picks the camera-checked strategy (the oracle then only measures what reached
    the tray); the caller says which: its default lives in ``twin.cell.run_config``. The
    cell's geometry is the twin's own layout (``layout``, if given, must be that one).
    ``load_check``: verified picks weigh each lift with the wrist force sensor, against the
    nominal masses of the twin's part kinds (their definitions, not the perturbed physics);
    ``learned_masses``: and by the masses the cell learns from its own single lifts.
    ``recovery``: what a verified cycle does when a check fails (default ``RecoveryConfig()``).
    ``both_arms``: the other arm works at the same time (``twin.cell.both_arms``): the shared
    torso stays straight, and the oracle counts only this arm's lifts.
    """
    if layout is not None and layout != world.layout:
        raise ValueError("twin_cycle: the layout differs from the one the twin was built from")
    layout = world.layout
    if arm not in ARMS:
        raise ValueError(f"arm must be larm or rarm, got {arm!r}")
    side: ArmName = arm
    cfg = CycleConfig(method=method, arm=side, planner=planner or preset(DEFAULT_PRESET),
                      staging=staging_for_parts(staging_config(side, layout),
                                                world.cell.part_shapes), layout=layout,
                      load=LoadConfig(part_masses=world.nominal_part_masses(),
                                      part_widths=world.nominal_part_widths(),
                                      learn_masses=learned_masses)
                      if verify and load_check else None,
                      recovery=recovery or RecoveryConfig(), use_torso=not both_arms)
    judge = OracleJudge(world, side if both_arms else None)
    return PickCycle(driver, judge, cfg, observe_pose(side, layout), drop_pose(side, layout),
                     strategy=strategy_for(verify), ranker=rerank,
                     motion_check=CellCollisionChecker(world).check, observers=observers)
