"""A staging spot (or buffer) the camera cannot see is refused before anything moves."""

import json
import re

import numpy as np
import pytest

from planner.layout import default_cell_file
from planner.types import Intrinsics
from planner.verify.cell_check import outside_view, view_problem
from twin.cli.main import main

INTR = Intrinsics(fx=100.0, fy=100.0, cx=49.5, cy=39.5, width=100, height=80)
DOWN = np.diag([1.0, -1.0, -1.0, 1.0])  # camera 1 m above the origin, looking down
DOWN[2, 3] = 1.0


def test_corners_in_view_pass_and_those_outside_are_named():
    inside = [[0.0, 0.0, 0.0], [0.3, 0.2, 0.0]]
    assert outside_view(inside, INTR, DOWN) == []
    (uv,) = outside_view([[0.6, 0.0, 0.0]], INTR, DOWN)  # u = 100 * 0.6 + 49.5 > 99
    assert uv[0] == pytest.approx(109.5)
    assert outside_view([[0.0, 0.0, 2.0]], INTR, DOWN)  # behind the camera
    problem = view_problem({"staging spot of rarm": [[0.0, 0.0, 0.0], [0.0, -0.5, 0.0]]},
                           INTR, DOWN)
    assert problem is not None and "staging spot of rarm" in problem and "100x80" in problem


@pytest.mark.slow
def test_twin_pick_refuses_a_staging_spot_out_of_view(tmp_path):
    text = default_cell_file().read_text()
    moved = re.sub(r"\[staging\.rarm\]\nplace_xy_m = \[0\.47, -0\.325\]\n"
                   r"watched_center_xy_m = \[0\.51, -0\.325\]\n"
                   r"watched_size_xy_m = \[0\.22, 0\.11\]",
                   "[staging.rarm]\nplace_xy_m = [0.47, -0.39]\nwatched_center_xy_m = "
                   "[0.51, -0.39]\nwatched_size_xy_m = [0.22, 0.10]", text)
    assert moved != text
    cell = tmp_path / "cell.toml"
    cell.write_text(moved)
    rc = main(["pick", "--cell", str(cell), "--arm", "right", "--cycles", "1", "--count", "2",
               "--logs", str(tmp_path / "logs")])
    assert rc == 2
    (run,) = (tmp_path / "logs").iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert "outside the camera" in summary["stop_reason"] and summary["cycles"] == []
