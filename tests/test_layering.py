"""The package layering: which layer may import which (one table, every other arrow fails).

Layers are packages or subpackages. An import of ``planner.grasp.depth`` from
``twin/sim/camera.py`` is the arrow ``twin.sim -> planner.grasp``. Every module is parsed
(lazy imports inside functions count too), so a new arrow fails here until it is added to
``ALLOWED`` on purpose.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planner", "drivers", "twin")

# layer -> the layers it may import (besides itself). Read top to bottom: lower layers
# never import higher ones.
_PLANNER_CORE = {"planner"}  # planner/*.py: types, config, errors, nextage
ALLOWED: dict[str, set[str]] = {
    "planner": set(),
    "planner.grasp": _PLANNER_CORE,
    "planner.motion": _PLANNER_CORE,
    "planner.verify": _PLANNER_CORE | {"planner.grasp", "planner.motion"},
    "drivers": _PLANNER_CORE,
    "drivers.nextage": {"drivers"} | _PLANNER_CORE,
    "drivers.loopback": {"drivers", "drivers.nextage"} | _PLANNER_CORE,
    "twin": set(),
    # job engines (local pool, Ray) and the resume journal: generic, they know no job's content
    "twin.scale": {"twin"},
    "twin.sim": {"twin", "drivers"} | _PLANNER_CORE | {"planner.grasp", "planner.motion"},
    "twin.cell": {"twin", "twin.sim", "drivers", "drivers.nextage", "planner",
                  "planner.grasp", "planner.motion", "planner.verify"},
    "twin.learn": {"twin", "twin.sim", "twin.cell", "twin.scale", "drivers", "planner",
                   "planner.grasp"},
    "twin.bench": {"twin", "twin.sim", "twin.cell", "twin.learn", "twin.scale", "planner",
                   "planner.grasp", "planner.motion", "planner.verify"},
    "twin.cli": {"twin", "twin.sim", "twin.cell", "twin.learn", "twin.bench", "twin.scale",
                 "drivers",
                 "drivers.nextage", "planner", "planner.grasp", "planner.motion",
                 "planner.verify"},
}
# Inside twin.cli, each subcommand stands alone: only main (the registry of subcommands)
# imports the others, and any of them may use common and panels (shared, not subcommands).
CLI_SHARED = {"twin.cli.common", "twin.cli.panels"}
CLI_MAIN = "twin.cli.main"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    """The layer of a module: its package, or its subpackage when it has one."""
    parts = module.split(".")
    if len(parts) >= 2 and (ROOT / parts[0] / parts[1]).is_dir():
        return ".".join(parts[:2])
    return parts[0]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names
                      if (ROOT / node.module.replace(".", "/") / f"{a.name}.py").exists()}
    return {m for m in found if m.split(".")[0] in PACKAGES}


def _modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def arrows() -> set[tuple[str, str, str]]:
    """(importing module, imported module, why it is forbidden) for every forbidden import."""
    bad = set()
    for path in _modules():
        src = _module_name(path)
        src_layer = _layer(src)
        for dst in _imports(path):
            dst_layer = _layer(dst)
            if dst_layer == src_layer:
                if src_layer == "twin.cli" and src != CLI_MAIN and dst not in CLI_SHARED \
                        and dst != "twin.cli" and dst != src:
                    bad.add((src, dst, "one CLI module imports another"))
                continue
            if dst_layer not in ALLOWED.get(src_layer, set()):
                bad.add((src, dst, f"{src_layer} -> {dst_layer} is not an allowed arrow"))
    return bad


# The modules of twin.cell that wire the simulator in (the twin's oracle and collision checks,
# the twin's run, the real run's twin of the cell, the recordings' geometry); every other module
# of twin.cell is the shared cycle, which runs the real cell too and imports no twin.sim.
CELL_SIM_WIRING = {"twin.cell.twin_wiring", "twin.cell.sim_run", "twin.cell.real",
                   "twin.cell.telemetry", "twin.cell.registry", "twin.cell.driver_factories",
                   "twin.cell.both_arms",  # the twin's two-arm run (twin.sim.lockstep)
                   "twin.cell.sim_setup"}  # what both twin runs do around their cycles


def import_graph(package: str = "twin") -> dict[str, set[str]]:
    """module -> the modules of ``package`` it imports (lazy and TYPE_CHECKING ones too)."""
    graph = {}
    for path in _modules():
        src = _module_name(path)
        if src.split(".")[0] == package:
            graph[src] = {d for d in _imports(path) if d.split(".")[0] == package}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph``: its strongly connected parts of two or more modules
    (each sorted), found with Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                circles.append(sorted(part))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_import_circles_in_twin():
    assert import_circles(import_graph()) == []


def test_the_circle_finder_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert import_circles(graph) == [["a", "b", "c"]]


def test_the_shared_cycle_imports_no_simulator():
    """The cycle, its strategies, ops, recovery, poses and runs' shared parts run the real cell:
    only the wiring modules may reach twin.sim."""
    shared = {m: deps for m, deps in import_graph().items()
              if m.startswith("twin.cell") and m not in CELL_SIM_WIRING}
    assert {m: sorted(d for d in deps if d.startswith("twin.sim"))
            for m, deps in shared.items() if any(d.startswith("twin.sim") for d in deps)} == {}


def test_every_layer_is_in_the_table():
    layers = {_layer(_module_name(p)) for p in _modules()}
    assert layers <= set(ALLOWED), f"add these layers to ALLOWED: {layers - set(ALLOWED)}"


def test_only_allowed_arrows():
    assert sorted(arrows()) == []


def test_the_table_forbids_what_the_design_forbids():
    for low, high in [("planner", "drivers"), ("planner", "twin"), ("planner.grasp", "drivers"),
                      ("planner.grasp", "planner.motion"), ("planner.motion", "planner.grasp"),
                      ("drivers", "twin"), ("drivers.nextage", "twin.sim"),
                      ("twin.sim", "twin.cli"), ("twin.sim", "twin.cell"),
                      ("twin.cell", "twin.cli"), ("drivers", "drivers.nextage"),
                      ("twin.scale", "twin.sim"), ("twin.scale", "twin.bench"),
                      ("twin.sim", "twin.scale")]:
        assert high not in ALLOWED[low], f"{low} must not import {high}"


def test_the_checker_catches_a_forbidden_arrow(tmp_path, monkeypatch):
    """The checker itself fails on a planted import (a test that can fail)."""
    fake = tmp_path / "planner" / "grasp"
    fake.mkdir(parents=True)
    (tmp_path / "planner" / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "bad.py").write_text("from planner.motion.ik import solve_grasp_ik\n")
    (tmp_path / "planner" / "motion").mkdir()
    (tmp_path / "planner" / "motion" / "ik.py").write_text("")
    (tmp_path / "twin" / "cli").mkdir(parents=True)
    (tmp_path / "twin" / "cli" / "pick.py").write_text("from twin.cli import plan\n")
    (tmp_path / "twin" / "cli" / "plan.py").write_text("")
    (tmp_path / "drivers").mkdir()
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    found = {(a, b) for a, b, _ in arrows()}
    assert ("planner.grasp.bad", "planner.motion.ik") in found
    assert ("twin.cli.pick", "twin.cli.plan") in found


PURE = [_module_name(p) for p in sorted((ROOT / "planner").rglob("*.py"))]
FORBIDDEN_IN_PLANNER = ["mujoco", "rerun", "dm_control"]


def test_planner_imports_no_simulator_or_viewer():
    """Importing every planner module loads neither MuJoCo, dm_control nor rerun."""
    code = ("import json, sys\n"
            f"for m in {PURE!r}: __import__(m)\n"
            "print(json.dumps(sorted(sys.modules)))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT),
                                                        os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env, cwd=ROOT)
    loaded = json.loads(out.stdout)
    assert {"planner.grasp.plan", "planner.motion.trajectory", "planner.motion.pick"} <= set(loaded)
    assert [m for m in loaded if m.split(".")[0] in FORBIDDEN_IN_PLANNER] == []
