"""The real run's start-of-run cell check, as a depth source: the first frame is checked.

``planner.verify.cell_check`` measures the table and the bin rim through the intrinsics and
the hand-eye pose; this wrapper runs it on the run's first frame, before the first pick moves
anything, and refuses the frame (a ``CameraError`` naming the calibration: the run ends in a
fault with nothing picked) when they are off the cell's layout.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from drivers.depth_source import CameraError, DepthSource, WrappedSource
from planner.layout import CellLayout
from planner.nextage import ArmName
from planner.types import DepthFrame
from planner.verify.cell_check import (
    CellCheck,
    CellCheckTolerance,
    CellGeometry,
    check_cell,
    view_problem,
)


def cell_geometry(layout: CellLayout) -> CellGeometry:
    """What a calibrated camera over the cell of ``layout`` must see [m]: the table top and
    the bin rim (``config/cell.toml``, or the run's ``--cell`` file)."""
    table, box = layout.table, layout.bin
    return CellGeometry(
        table_z=table.top_z, table_center_xy=table.center_xy,
        table_half_xy=(table.size_xy[0] / 2, table.size_xy[1] / 2),
        bin_center_xy=box.center_xy, bin_outer_half_xy=box.outer_half, bin_rim_z=box.rim_z)


def checked_areas(layout: CellLayout, arm: ArmName) -> dict[str, npt.NDArray[np.float64]]:
    """What the camera check of ``arm``'s verified picks must see: the corners (4, 3) [m] of
    its staging spot's watched area on the table top, and of the buffer bin's floor if the
    layout has one."""
    z = layout.table.top_z
    areas: dict[str, npt.NDArray[np.float64]] = {}
    for k, rect in enumerate(layout.staging[arm].watched_rects):
        (x0, y0), (x1, y1) = rect.lo, rect.hi
        name = f"staging spot of {arm}" + (f" (watched rectangle {k + 1})" if k else "")
        areas[name] = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
    if layout.buffer is not None:
        b = layout.buffer
        (bx, by), (hx, hy) = b.center_xy, b.inner_half
        areas["buffer bin"] = np.array([[bx + sx * hx, by + sy * hy, b.floor_z]
                                        for sx in (-1, 1) for sy in (-1, 1)])
    return areas


def view_refusal(frame: DepthFrame, areas: dict[str, npt.NDArray[np.float64]]) -> str | None:
    """Why ``frame``'s camera cannot check ``areas`` (None: it can, or the frame carries no
    calibration to tell)."""
    if frame.intrinsics is None or frame.world_T_cam is None:
        return None
    return view_problem(dict(areas), frame.intrinsics, frame.world_T_cam)


class StartChecked(WrappedSource):
    """A DepthSource whose first frame must pass the cell check (later frames pass through).

    Args:
        source: the wrapped depth source (its frames carry intrinsics and world_T_cam).
        cell: what the layout says the camera sees.
        tol: accepted offsets.
        areas: what the camera check must see (``checked_areas``; empty: nothing more).
    """

    def __init__(self, source: DepthSource, cell: CellGeometry,
                 tol: CellCheckTolerance = CellCheckTolerance(),  # noqa: B008
                 areas: dict[str, npt.NDArray[np.float64]] | None = None) -> None:
        super().__init__(source)
        self.cell = cell
        self.tol = tol
        self.areas = areas or {}
        self.verdict: CellCheck | None = None  # the first frame's, once checked

    def capture(self) -> DepthFrame:
        """The wrapped source's frame; the first one only if the cell check passes.

        Raises:
            CameraError: the first frame has no calibration, or the check failed (its reason).
        """
        frame = self.source.capture()
        if self.verdict is not None and self.verdict.ok:
            return frame
        if frame.world_T_cam is None or frame.intrinsics is None:
            raise CameraError("the start-of-run cell check needs the camera's intrinsics and "
                              "hand-eye pose (--handeye, or world_T_cam in the sidecar)")
        self.verdict = check_cell(frame.depth, frame.intrinsics, frame.world_T_cam, self.cell,
                                  self.tol)
        if not self.verdict.ok:
            raise CameraError(f"refusing to pick: {self.verdict.reason}")
        problem = view_refusal(frame, self.areas)
        if problem:
            raise CameraError(f"refusing to pick: {problem}")
        return frame
