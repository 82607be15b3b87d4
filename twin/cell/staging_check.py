"""The camera check of the staging spot: what lies there now, compared with a reference frame.

One check counts the parts that appeared on the staging surface between two frames of the bin
camera (``planner.verify``), with the robot masked out by projecting its own geometry at the
measured joints. It reads no driver itself: the caller passes the joints.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from planner.errors import PlannerError
from planner.types import DepthFrame
from planner.verify.config import VerifyConfig
from planner.verify.robot_mask import project_robot_mask
from planner.verify.staging import StagingVerdict, count_parts_on_surface, staging_roi
from twin.cell.recovery import Verdict, verdict_of


@dataclass(frozen=True, slots=True)
class StagingCheck:
    """One camera check of the staging spot.

    Attributes:
        stage: "laid" (after a pick was laid down), "start" (emptiness before a cycle) or
            "cleared" (after a pick back into the bin).
        verdict: "none", "one" or "several".
        before, after: the frames compared (before is None for an absolute check).
        detail: the counter's measurements (area, volume ratio per component, mask).
    """

    stage: str
    verdict: Verdict
    before: DepthFrame | None
    after: DepthFrame
    detail: StagingVerdict = field(repr=False)

    @property
    def changed(self) -> npt.NDArray[np.bool_]:
        """(H, W) bool: pixels counted as parts on the staging spot."""
        return self.detail.changed


def check_staging(stage: str, before: DepthFrame | None, after: DepthFrame,
                  q: npt.NDArray[np.float64], cfg: VerifyConfig) -> StagingCheck:
    """Count what lies on the staging spot in ``after`` (relative to ``before``; None: count
    absolutely), the robot at joints ``q`` (15,) [rad] masked out.

    Raises:
        PlannerError: a frame without intrinsics or camera pose, frames that do not match, or
            a frame without valid depth.
    """
    if after.intrinsics is None or after.world_T_cam is None:
        raise PlannerError("the staging check needs a frame with intrinsics and the "
                           "camera pose (hand-eye calibration)")
    if before is not None and (before.depth.shape != after.depth.shape
                               or before.intrinsics != after.intrinsics):
        raise PlannerError(f"frames do not match: {before.depth.shape} with "
                           f"{before.intrinsics} against {after.depth.shape} with "
                           f"{after.intrinsics}")
    if not np.any(after.depth > 0):
        raise PlannerError("the staging frame has no valid depth")
    mask = project_robot_mask(q, after.world_T_cam, after.intrinsics, after.depth.shape,
                              cfg.robot_margin_px)
    roi = staging_roi(cfg, after.world_T_cam, after.intrinsics)
    # no reference: a before frame with nothing seen makes the count absolute
    ref = before if before is not None else dataclasses.replace(
        after, depth=np.zeros_like(after.depth))
    detail = count_parts_on_surface(ref, after, mask, cfg.surface_z, roi, cfg)
    return StagingCheck(stage=stage, verdict=verdict_of(detail.count), before=before,
                        after=after, detail=detail)
