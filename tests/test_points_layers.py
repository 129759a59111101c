"""The fitting package's modules import one way only: api -> refine/bias/paper -> prepare."""

from __future__ import annotations

import ast
from pathlib import Path

import heartspline.fitting

FITTING = Path(heartspline.fitting.__file__).parent

# Floors, highest first; a module may import only modules on lower floors.
FLOORS = [
    {"api"},
    {"refine", "bias", "paper"},
    {"prepare"},
    {"channels", "residuals", "grid"},
    {"axis", "graph", "parametrize", "lsq"},
    {"_kernels", "layout"},
]


def _imports(path: Path) -> set[str]:
    """Names of the fitting modules ``path`` imports, at any depth of the file."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            mod = node.module
        elif isinstance(node, ast.Import):
            mod = node.names[0].name
        else:
            continue
        if mod.startswith("heartspline.fitting."):
            found.add(mod.split(".")[2])
    return found


def test_every_fitting_import_points_down_one_way() -> None:
    floor = {name: i for i, names in enumerate(FLOORS) for name in names}
    modules = {p.stem for p in FITTING.glob("*.py")} - {"__init__"}
    assert modules <= set(floor), f"place new modules on a floor: {modules - set(floor)}"
    for name in sorted(modules):
        for dep in _imports(FITTING / f"{name}.py"):
            assert floor[dep] > floor[name], f"fitting.{name} imports fitting.{dep} (upwards)"
