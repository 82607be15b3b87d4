"""Where the MJCF models live, resolved once (mjlab-style constants)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from planner.gripper import GRIPPER
from twin.errors import ModelNotFoundError


def _models_dir() -> Path:
    """The wheel ships the models inside the package (``twin/assets/models``, pyproject's
    force-include); a source checkout (editable install, CI) reads the repository's models/."""
    packaged = resources.files("twin") / "assets" / "models"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / "models"


MODELS_DIR = _models_dir()

NEXTAGE_XML = MODELS_DIR / "kawada_nextage" / "nextage.xml"
GRIPPER_XML = MODELS_DIR / GRIPPER.mjcf
CELL_XML = MODELS_DIR / "cell" / "cell.xml"
PARTS_DIR = MODELS_DIR / "parts"


def require(path: Path) -> Path:
    """Return ``path`` if it exists, else raise ModelNotFoundError naming what is there."""
    if not path.is_file():
        parent = path.parent
        have = sorted(p.name for p in parent.glob("*")) if parent.is_dir() else []
        raise ModelNotFoundError(
            f"model file not found: {path} (models dir {MODELS_DIR}; files there: {have or 'none'})"
        )
    return path
