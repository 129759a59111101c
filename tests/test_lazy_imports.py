"""The public face imports its names on first use (PEP 562), and each is the package's own.

``import heartspline`` must stay cheap (no scipy, no matplotlib, no reader): checked in
a fresh interpreter by the modules it loads, never by a clock.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import heartspline

INIT = Path(heartspline.__file__)


def _loaded_after(code: str) -> set[str]:
    script = f"{code}\nimport sys\nprint(' '.join(sys.modules))"
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True,
                         env={"PYTHONPATH": str(INIT.parents[1])})
    return set(out.stdout.split())


def test_import_heartspline_loads_no_heavy_module():
    loaded = _loaded_after("import heartspline")
    heavy = sorted(m for m in loaded if m.split(".")[0] in ("scipy", "matplotlib", "nibabel",
                                                           "pydicom", "skimage", "numpy"))
    assert not heavy, f"import heartspline loaded {heavy[:10]}; import them where used"


@pytest.mark.parametrize("name", heartspline.__all__)
def test_every_public_name_is_its_packages_object(name):
    value = getattr(heartspline, name)
    package = heartspline._LAZY.get(name)
    if package is not None:
        module = importlib.import_module(f"heartspline.{package}")
        assert value is (module if name == package else getattr(module, name))


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        heartspline.nope  # noqa: B018


def test_type_only_imports_name_the_lazy_exports():
    """The TYPE_CHECKING block (what mypy sees) and the runtime table name the same objects."""
    tree = ast.parse(INIT.read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If)
                 and getattr(n.test, "id", "") == "TYPE_CHECKING")
    typed = {}
    for stmt in block.body:
        assert isinstance(stmt, ast.ImportFrom)
        for alias in stmt.names:
            package = stmt.module.split(".")[1] if stmt.module != "heartspline" else alias.name
            typed[alias.name] = package
    assert typed == heartspline._LAZY
