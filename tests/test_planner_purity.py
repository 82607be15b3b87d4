"""The planning core stays pure: importing it loads neither MuJoCo, dm_control nor rerun."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULES = sorted(f"planner.{p.stem}" for p in (ROOT / "planner").glob("*.py")
                 if p.stem != "__init__")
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


def test_every_planner_module_is_checked():
    assert {"planner.plan", "planner.motion", "planner.ik", "planner.pick"} <= set(MODULES)


def test_package_layering():
    """twin may import planner and drivers; drivers never import twin except drivers/sim.py."""
    import ast

    for path in (ROOT / "drivers").glob("*.py"):
        tree = ast.parse(path.read_text())
        imported = {n.module.split(".")[0] for n in ast.walk(tree)
                    if isinstance(n, ast.ImportFrom) and n.module}
        imported |= {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                     for a in n.names}
        if path.name != "sim.py":
            assert "twin" not in imported, path.name
    for path in (ROOT / "planner").glob("*.py"):
        text = path.read_text()
        assert "import twin" not in text and "from twin" not in text, path.name
        assert "from drivers" not in text and "import drivers" not in text, path.name
