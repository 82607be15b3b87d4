"""The wheel: models inside the twin package, the cell layout inside the planner, no `models`.

Builds the wheel with pip (hatchling comes from the package index into pip's isolated build
environment), installs it with ``--no-deps`` into a folder and imports the resource lookups
from there with this interpreter's site-packages (MuJoCo, dm_control).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(ROOT), "-w",
                    str(out)], check=True, capture_output=True, text=True)
    (whl,) = out.glob("tangle_twin-*.whl")
    return whl


def test_the_wheel_ships_the_models_inside_the_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"twin", "planner", "drivers", "tangle_twin-0.1.0.dist-info"}
    committed = sorted(str(p.relative_to(ROOT / "models")) for p in (ROOT / "models").rglob("*")
                       if p.is_file())
    shipped = sorted(n.removeprefix("twin/assets/models/") for n in names
                     if n.startswith("twin/assets/models/"))
    assert shipped == committed and "cell/cell.xml" in shipped
    assert "parallel_gripper/gripper.xml" in shipped
    assert "planner/assets/cell.toml" in names
    assert zipfile.ZipFile(wheel).read("planner/assets/cell.toml") == \
        (ROOT / "config" / "cell.toml").read_bytes()


def test_the_installed_wheel_finds_its_models_and_layout(wheel, tmp_path):
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                    "--target", str(site), str(wheel)], check=True, capture_output=True)
    assert not (site / "models").exists() and (site / "twin" / "assets" / "models").is_dir()
    code = ("import json, mujoco\n"
            "import planner.layout as layout, twin.sim.paths as paths\n"
            "from twin.sim.scene import build_cell\n"
            "cell = build_cell([])\n"
            "print(json.dumps({'models': str(paths.MODELS_DIR), 'twin': paths.__file__,\n"
            "                  'layout': str(layout.default_cell_file()),\n"
            "                  'nbody': cell.model.nbody,\n"
            "                  'rim': layout.default_cell_layout().bin.rim_z}))\n")
    env = {**os.environ, "PYTHONPATH": str(site)}  # ahead of the checkout's editable path
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True,
                         capture_output=True, text=True)
    found = json.loads(out.stdout.strip().splitlines()[-1])
    assert Path(found["twin"]).is_relative_to(site)
    assert Path(found["models"]) == site / "twin" / "assets" / "models"
    assert Path(found["layout"]) == site / "planner" / "assets" / "cell.toml"
    assert found["rim"] == 1.039 and found["nbody"] > 10


def test_a_checkout_reads_the_repository_folders():
    from planner.layout import default_cell_file
    from twin.sim.paths import MODELS_DIR

    assert MODELS_DIR == ROOT / "models"
    assert default_cell_file() == ROOT / "config" / "cell.toml"
