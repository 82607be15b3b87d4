"""The planning core stays pure: importing it loads neither MuJoCo, dm_control nor rerun."""

import json
import os
import subprocess
import sys
from pathlib import Path

MODULES = ["planner.plan", "planner.io", "planner.config", "planner.grasps", "planner.synthetic",
           "planner.depth", "planner.segments", "planner.writhe", "planner.topology",
           "planner.entanglement", "planner.graspability", "planner.select"]
FORBIDDEN = ["mujoco", "rerun", "dm_control"]


def test_planner_imports_no_simulator_or_viewer():
    code = (
        "import json, sys\n"
        f"for m in {MODULES!r}: __import__(m)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    root = Path(__file__).resolve().parents[1]
    path = os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env, cwd=root)
    loaded = json.loads(out.stdout)
    assert "planner.plan" in loaded
    bad = [m for m in loaded if m.split(".")[0] in FORBIDDEN]
    assert bad == []
