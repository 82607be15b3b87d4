"""The real run's start-of-run cell check, as a depth source: the first frame is checked.

``planner.verify.cell_check`` measures the table and the bin rim through the intrinsics and
the hand-eye pose; this wrapper runs it on the run's first frame, before the first pick moves
anything, and refuses the frame (a ``CameraError`` naming the calibration: the run ends in a
fault with nothing picked) when they are off the cell's layout (issue 23.3).
"""

from __future__ import annotations

from drivers.depth_source import CameraError, DepthSource, WithBinRoi
from planner.types import DepthFrame, Intrinsics
from planner.verify.cell_check import CellCheck, CellCheckTolerance, CellGeometry, check_cell
from twin.sim.world import BIN_CENTER_XY, BIN_INNER_HALF, BIN_RIM_Z

# The cell of docs/cell.md §5.1 (table top 0.60 x 0.90 m at z 0.911, centred at x 0.54; bin
# walls 20 mm). With the cell layout file these come from it: table.top_z, table.footprint,
# bin.center_xy, bin.outer_half, bin.rim_z.
TABLE_TOP_Z = 0.911
TABLE_CENTER_XY = (0.54, 0.0)
TABLE_HALF_XY = (0.30, 0.45)
BIN_WALL = 0.020


def default_cell_geometry() -> CellGeometry:
    """The twin's cell: what a calibrated camera over it must see [m]."""
    return CellGeometry(
        table_z=TABLE_TOP_Z, table_center_xy=TABLE_CENTER_XY, table_half_xy=TABLE_HALF_XY,
        bin_center_xy=(float(BIN_CENTER_XY[0]), float(BIN_CENTER_XY[1])),
        bin_outer_half_xy=(float(BIN_INNER_HALF[0]) + BIN_WALL,
                           float(BIN_INNER_HALF[1]) + BIN_WALL),
        bin_rim_z=BIN_RIM_Z)


class StartChecked:
    """A DepthSource whose first frame must pass the cell check (later frames pass through).

    Args:
        source: the wrapped depth source (its frames carry intrinsics and world_T_cam).
        cell: what the layout says the camera sees.
        tol: accepted offsets.
    """

    def __init__(self, source: DepthSource | WithBinRoi, cell: CellGeometry,
                 tol: CellCheckTolerance = CellCheckTolerance()) -> None:  # noqa: B008
        self.source = source
        self.cell = cell
        self.tol = tol
        self.verdict: CellCheck | None = None  # the first frame's, once checked

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The wrapped source's intrinsics."""
        return self.source.intrinsics

    def open(self, client: object | None) -> None:
        """Open the wrapped source."""
        self.source.open(client)

    def close(self) -> None:
        """Close the wrapped source."""
        self.source.close()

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
        return frame
