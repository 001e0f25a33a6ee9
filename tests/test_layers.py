"""Imports flow one way: each module imports only from its own layer or the ones below.

smismo's layers, bottom first; a module of a layer may import modules of
the layers before it (and of its own package), never of the layers after it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SOURCE = Path(__file__).parents[1] / "src" / "smismo"
LAYERS = (
    (
        "errors",
        "_validated",
        "_numerics",
        "_jit",
        "_vecmath",
        "_noise",
        "_atomic",
        "_csv",
        "_signals",
    ),
    ("units",),
    ("supply",),
    ("params",),
    ("config",),
    ("plant",),
    ("openloop", "trim"),
    ("linear",),
    ("supplied",),
    ("analysis", "control"),
    ("export",),
    ("scenario",),
    ("simulation",),
    ("metrics",),
    ("study",),
    ("identify",),
    ("report",),
    ("serve",),
    ("cli", "__main__", "__init__"),
    ("thesis",),
)
"""Each layer's top-level modules and packages of smismo; the last, the thesis study, is an
application on top of the library."""
RANK = {name: rank for rank, layer in enumerate(LAYERS) for name in layer}


def _top(module: str) -> str:
    name = module.split(".")[1]
    return "__init__" if name == "__version__" else name


def _modules() -> list[Path]:
    return sorted(SOURCE.rglob("*.py"))


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "smismo" and node.level == 0:
            found += [f"smismo.{alias.name}" for alias in node.names]  # from smismo import plant
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
        elif isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
    return [name for name in found if name.startswith("smismo.")]


def _thesis_imports(source: Path) -> list[str]:
    """``path: module`` for each import of the thesis package outside it, under ``source``."""
    return [
        f"{path.relative_to(source)}: {module}"
        for path in sorted(source.rglob("*.py"))
        if path.relative_to(source).parts[0] != "thesis"
        for module in _imports(path)
        if _top(module) == "thesis"
    ]


def test_the_library_never_imports_the_thesis_study() -> None:
    """The command line finds ``reproduce`` by its module's name, never by an import."""
    assert _thesis_imports(SOURCE) == []


def test_an_import_of_the_thesis_study_is_caught(tmp_path: Path) -> None:
    for folder, text in (
        ("study", "from smismo.thesis.numbers import THESIS\n"),
        ("cli", "from smismo import thesis\n"),
        ("thesis", "from smismo.thesis.study import run_thesis_study\n"),  # its own: allowed
    ):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "module.py").write_text(text)
    assert _thesis_imports(tmp_path) == [
        "cli/module.py: smismo.thesis",
        "study/module.py: smismo.thesis.numbers",
    ]


def test_every_module_has_a_layer() -> None:
    tops = {path.relative_to(SOURCE).parts[0].removesuffix(".py") for path in _modules()}
    assert tops <= set(RANK), sorted(tops - set(RANK))


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SOURCE)))
def test_imports_flow_down_the_layers(path: Path) -> None:
    own = path.relative_to(SOURCE).parts[0].removesuffix(".py")
    for module in _imports(path):
        target = _top(module)
        assert RANK[target] <= RANK[own], f"{own} (layer {RANK[own]}) imports {module}"


_COMPILED = ("numba", "scipy", "control", "slycot", "osqp", "llvmlite")
"""Libraries whose threads (or whose dependencies' BLAS threads) must leave Ctrl-C alone."""


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SOURCE)))
def test_compiled_libraries_are_loaded_through_smismo_numerics(path: Path) -> None:
    """A module that uses them imports :mod:`smismo._numerics` first, at its top."""
    if path.name == "_numerics.py":
        return
    tree = ast.parse(path.read_text(encoding="utf-8"))
    uses = [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for name in _imported(node)
        if name.split(".")[0] in _COMPILED
    ]
    if not uses:
        return
    first = [
        node.lineno
        for node in tree.body
        if isinstance(node, ast.Import) and [a.name for a in node.names] == ["smismo._numerics"]
    ]
    assert first and first[0] < min(uses), f"import smismo._numerics before line {min(uses)}"


def _imported(node: ast.Import | ast.ImportFrom) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        return [node.module]
    return []


def test_the_code_cites_only_documents_its_users_have() -> None:
    """Sources cite smismo's own documentation, never the specification it was built to."""
    cited = [
        f"{path.relative_to(SOURCE)}:{number}"
        for path in sorted(SOURCE.rglob("*"))
        if path.suffix in {".py", ".json", ".toml", ".c", ".h", ".st"}
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"\bSPEC\b|DESIGN\.md", line)
    ]
    assert not cited, cited


LONGEST_MODULE = 500
"""Lines a module may have: one job each, so that a reader holds it in mind."""


def test_no_module_is_over_500_lines() -> None:
    long = {
        str(path.relative_to(SOURCE)): count
        for path in _modules()
        if (count := len(path.read_text(encoding="utf-8").splitlines())) > LONGEST_MODULE
    }
    assert not long, long
