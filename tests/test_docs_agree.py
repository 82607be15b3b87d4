"""The docs say what the code does (issue 23, Docs): synopsis flags, pinned versions, the
real-robot steps and the proxy option."""

import re
from pathlib import Path

from twin.cli.main import build_parser

ROOT = Path(__file__).parents[1]


def _pick_options() -> set[str]:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return {o for a in sub.choices["pick"]._actions for o in a.option_strings}


def test_the_readme_pick_synopsis_names_the_main_options():
    row = next(ln for ln in (ROOT / "README.md").read_text().splitlines()
               if ln.startswith("| `twin pick ["))
    for flag in ("--preset", "--driver", "--max-failures", "--cycles", "--no-verify"):
        assert flag in _pick_options() and flag in row, flag


def test_twin_physics_names_the_pinned_rerun_sdk():
    pin = re.search(r"^rerun-sdk==([\d.]+)", (ROOT / "requirements.lock").read_text(), re.M)
    text = (ROOT / "docs" / "twin-physics.md").read_text()
    assert pin and f"rerun-sdk {pin.group(1)}" in text and "0.41 and later" not in text


def test_real_robot_docs_describe_the_checked_cycle_and_the_proxy_flag():
    text = " ".join((ROOT / "docs" / "real-robot.md").read_text().split())
    assert "--proxy" in _pick_options() and "twin pick --proxy" in text
    step3 = text[text.index("3. Run the cycles"):text.index("Once one slow cycle")]
    assert "staging spot" in step3 and "--no-verify" in step3


def test_the_roi_recipe_in_the_docs_runs():
    """Docs: how to choose a roi; the recipe's functions exist and give a box in the image."""
    import numpy as np

    from drivers.depth_source import project_roi
    from planner.layout import load_cell_layout
    from twin.cell.real import bin_interior_corners
    from twin.sim.camera import CameraConfig, SimDepthCamera
    from twin.sim.pile import PileConfig, new_pile

    text = (ROOT / "docs" / "real-robot.md").read_text()
    assert "### Choosing the bin ROI for your own camera" in text and "project_roi(" in text
    world, _ = new_pile(PileConfig(kind="c", count=3, seed=0))
    with SimDepthCamera(world, CameraConfig()) as cam:
        frame = cam.capture()
    assert "bin_interior_corners(load_cell_layout(" in text
    corners = bin_interior_corners(load_cell_layout(ROOT / "config" / "cell.toml"))
    roi = project_roi(corners, frame.world_T_cam, frame.intrinsics)
    assert roi is not None and np.all(np.abs(np.subtract(roi, frame.roi)) <= 8), (roi, frame.roi)
