"""The house reads one way: who may import whom (docs/architecture.md, DESIGN.md's table).

Every ``import`` under ``src/heartspline`` is read with :mod:`ast`, at module level and
inside functions, absolute and relative, and mapped to the package it reaches. Two rules:

(a) a package imports only the packages its row of the table allows (its own modules
    always; the base modules ``errors``, ``_typing`` and ``_atomic`` from every package
    but ``cli``, which may use ``errors`` and ``study`` only);
(b) no cycle among modules: the module graph, with an arrow for every import of another
    heartspline module, has no strongly connected component of more than one module.

Imports under ``if TYPE_CHECKING:`` count too. They do not run, but they are knowledge:
a module annotated with a higher layer's type cannot be read, typed or moved without
that layer, and a cycle closed by a type-only import is a cycle that merely does not
crash (the phantom's ``shapes``/``closest`` circle was one). Function-level imports count
for the same reason: deferring an import hides an arrow, it does not turn it around
(``fitting/api``'s circle with ``bias``, ``paper`` and ``refine`` was one).

Failures name the module, the line, the import and the rule broken, so that each
owner can see their own; the layer test is parametrised by package for the same reason.
"""

from __future__ import annotations

import ast
import itertools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "heartspline"

BASE = "base"  # errors.py, _typing.py, _atomic.py, _version.py, _threads.py
FACADE = "heartspline"  # heartspline/__init__.py, the public face
BASE_MODULES = {"errors", "_typing", "_atomic", "_version", "_threads"}
PACKAGES = ("spline", "geometry", "models", "fitting", "imaging", "analysis", "phantom",
            "io", "segment", "viz", "study")

#: DESIGN.md "Packages and who may import whom", row by row (the base is implied for all
#: but cli). The facade is not a row of the table: it is the public face, and may gather
#: every package below the study.
ALLOWED: dict[str, frozenset[str]] = {
    BASE: frozenset(),
    "spline": frozenset({BASE}),
    "geometry": frozenset({BASE, "spline"}),
    "models": frozenset({BASE, "spline", "geometry"}),
    "fitting": frozenset({BASE, "spline", "geometry", "models"}),
    "imaging": frozenset({BASE, "geometry"}),
    "analysis": frozenset({BASE, "spline", "geometry", "models"}),
    "phantom": frozenset({BASE, "imaging", "geometry"}),
    "io": frozenset({BASE, "models", "geometry", "imaging"}),
    "segment": frozenset({BASE, "spline", "geometry", "models", "fitting", "imaging", "io"}),
    "viz": frozenset({BASE, "spline", "geometry", "models", "fitting", "imaging", "analysis",
                      "phantom", "io"}),
    "study": frozenset({BASE, "spline", "geometry", "models", "fitting", "imaging",
                        "analysis", "phantom", "io", "segment", "viz"}),
    "cli": frozenset({"study"}),  # and heartspline.errors and _version, see _allowed
    FACADE: frozenset({BASE, "spline", "geometry", "models", "fitting", "imaging",
                       "analysis", "phantom", "io", "viz"}),
}


@dataclass(frozen=True)
class Import:
    """One import statement's arrow from a module to another heartspline module."""

    source: str        # importing module, dotted
    target: str        # imported module, dotted (a module file that exists)
    line: int
    text: str          # the statement as written
    where: str         # "module level", "in a function" or "type-only"

    def __str__(self) -> str:
        return f"{path_of(self.source)}:{self.line}: {self.text}  [{self.where}]"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def path_of(module: str) -> str:
    return str(MODULES[module].relative_to(SRC.parent))


def package_of(module: str) -> str | None:
    """The table row a module belongs to, or None when it has no row."""
    parts = module.split(".")
    if parts == ["heartspline"]:
        return FACADE
    if len(parts) >= 2 and parts[1] in PACKAGES:
        return parts[1]
    if len(parts) == 2 and parts[1] in BASE_MODULES:
        return BASE
    if parts[1:] == ["cli"]:
        return "cli"
    return None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _ancestors(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _resolve(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The heartspline modules an import statement runs, as dotted names of files.

    ``from X import n`` takes ``n`` from X's namespace (an arrow to X) unless ``X.n`` is
    a module file (an arrow to that module). Running a module first runs its packages'
    ``__init__``: those are arrows too, except the importing module's own ancestors,
    which are initialised (or initialising) before it anyway.
    """
    own = set(_ancestors(module)) | ({module} if is_package else set())
    if isinstance(node, ast.Import):
        named = [a.name for a in node.names]
        paths = named
    else:
        if node.level:
            package = module if is_package else module.rpartition(".")[0]
            for _ in range(node.level - 1):
                package = package.rpartition(".")[0]
            base = f"{package}.{node.module}" if node.module else package
        else:
            base = node.module or ""
        subs = [f"{base}.{a.name}" for a in node.names]
        named = [sub if sub in MODULES else base for sub in subs]
        paths = [base]
    out = [m for m in named if m.split(".")[0] == "heartspline"]
    for path in paths:
        if path.split(".")[0] == "heartspline":
            out += [a for a in [*_ancestors(path), path] if a not in own]
    return [m for m in dict.fromkeys(out) if m in MODULES]


def imports_of(module: str, source: str | None = None, is_package: bool | None = None
               ) -> list[Import]:
    """Every import of another heartspline module in ``module`` (or in ``source``)."""
    path = MODULES.get(module)
    if source is None:
        assert path is not None
        source = path.read_text()
    if is_package is None:
        is_package = path is not None and path.name == "__init__.py"
    found: list[Import] = []

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    visit_one(stmt, "type-only")
                for stmt in child.orelse:
                    visit_one(stmt, where)
            else:
                visit_one(child, where)

    def visit_one(node: ast.AST, where: str) -> None:
        if isinstance(node, ast.Import | ast.ImportFrom):
            text = ast.unparse(node)
            for target in dict.fromkeys(_resolve(module, bool(is_package), node)):
                if target != module:
                    found.append(Import(module, target, node.lineno, text, where))
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            visit(node, "type-only" if where == "type-only" else "in a function")
        else:
            visit(node, where)

    visit(ast.parse(source), "module level")
    return found


IMPORTS: list[Import] = [i for m in MODULES for i in imports_of(m)]


def _allowed(source_pkg: str, target: str) -> bool:
    target_pkg = package_of(target)
    if target_pkg == source_pkg:
        return True
    if source_pkg == "cli":
        return target in ("heartspline.errors", "heartspline._version") or target_pkg == "study"
    return target_pkg in ALLOWED[source_pkg]


# -- the parser itself ---------------------------------------------------------------------
def test_the_parser_sees_every_kind_of_import():
    """Module level, in a function, relative, type-only; submodule vs name resolution."""
    code = (
        "from __future__ import annotations\n"
        "import numpy as np\n"
        "import heartspline.spline.knots\n"
        "from heartspline.geometry import AxisFrame\n"
        "from heartspline.models import base\n"
        "from heartspline import errors, __version__\n"
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n"
        "    from heartspline.imaging import Volume\n"
        "def f():\n"
        "    from ..fitting import lsq\n"
        "    try:\n"
        "        from . import basis\n"
        "    except ImportError:\n"
        "        import heartspline.viz\n"
    )
    got = {(i.target, i.where) for i in imports_of("heartspline.spline._probe", code, False)}
    assert got == {
        ("heartspline.spline.knots", "module level"),
        ("heartspline.geometry", "module level"),
        ("heartspline.models.base", "module level"),
        ("heartspline.models", "module level"),  # its __init__ runs first
        ("heartspline.errors", "module level"),
        ("heartspline", "module level"),  # __version__ is a name of the facade
        ("heartspline.imaging", "type-only"),
        ("heartspline.fitting.lsq", "in a function"),
        ("heartspline.fitting", "in a function"),
        ("heartspline.spline.basis", "in a function"),
        ("heartspline.viz", "in a function"),
    }


# -- (0) every module has a row --------------------------------------------------------------
def test_every_module_belongs_to_a_package_of_the_table():
    orphans = [path_of(m) for m in MODULES if package_of(m) is None]
    assert not orphans, (
        "modules outside every package of the layer table (DESIGN.md); move them into a "
        "package or add a row to the table and docs/architecture.md:\n  "
        + "\n  ".join(orphans))


# -- (a) the layer table ----------------------------------------------------------------------
@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_imports_follow_the_layer_table(package):
    bad = []
    seen = set()
    for imp in IMPORTS:
        if package_of(imp.source) != package or _allowed(package, imp.target):
            continue
        if (key := (imp.source, imp.line, package_of(imp.target))) in seen:
            continue  # one line per statement and package reached (module and its __init__)
        seen.add(key)
        allowed = "study, heartspline.errors and _version" if package == "cli" else (
            ", ".join(sorted(ALLOWED[package])) or "nothing of the package")
        bad.append(f"{imp}\n      {package} imports {package_of(imp.target) or imp.target}; "
                   f"{package} may import only {allowed}")
    assert not bad, (f"{len(bad)} import(s) against the layer table (docs/architecture.md):\n  "
                     + "\n  ".join(bad))


def test_analysis_never_reads_images_or_fits():
    """DESIGN.md: analysis measures models and label volumes; it never reads images or fits."""
    bad = list(dict.fromkeys(f"{imp}  -> {package_of(imp.target)}" for imp in IMPORTS
                             if package_of(imp.source) == "analysis"
                             and package_of(imp.target) in ("imaging", "fitting")))
    assert not bad, "analysis/ imports imaging or fitting:\n  " + "\n  ".join(bad)


# -- (b) no cycles ------------------------------------------------------------------------------
def _components(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components (Tarjan, iterative) with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        comp.append(top)
                        if top == node:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _shortest_cycle(start: str, members: set[str], graph: dict[str, set[str]]) -> list[str]:
    """A shortest cycle start -> ... -> start inside one component (breadth-first)."""
    parent: dict[str, str | None] = {start: None}
    frontier = [start]
    while frontier:
        nxt = []
        for node in frontier:
            for child in sorted(graph[node] & members):
                if child == start:
                    path = [node]
                    while (up := parent[path[-1]]) is not None:
                        path.append(up)
                    return [*reversed(path), start]
                if child not in parent:
                    parent[child] = node
                    nxt.append(child)
        frontier = nxt
    raise AssertionError(f"{start} is in a component but on no cycle")


def test_no_import_cycles():
    graph: dict[str, set[str]] = defaultdict(set)
    edge: dict[tuple[str, str], Import] = {}
    for m in MODULES:
        graph[m]
    for imp in IMPORTS:
        graph[imp.source].add(imp.target)
        edge.setdefault((imp.source, imp.target), imp)
    reports = []
    for comp in _components(graph):
        seen: set[frozenset[tuple[str, str]]] = set()
        for start in comp:  # one shortest cycle through each module, each cycle once
            cycle = _shortest_cycle(start, set(comp), graph)
            arrows = frozenset(itertools.pairwise(cycle))
            if arrows in seen:
                continue
            seen.add(arrows)
            steps = "\n      ".join(str(edge[a]) for a in itertools.pairwise(cycle))
            reports.append(f"{' -> '.join(cycle)}\n      {steps}")
    assert not reports, (f"{len(reports)} import cycle(s); every arrow must point one way:\n  "
                         + "\n  ".join(reports))
