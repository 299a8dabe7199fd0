"""The package's layout keeps its data flow one-way, and docs/architecture.md maps every module.

Stages, in the order data flows through them (docs/architecture.md): a module may import from its
own stage and from earlier ones, never from a later one. The check reads the relative imports of
every module (at any depth, lazy imports inside functions and those for type checking included),
so a dependency that runs backwards fails here rather than as an import cycle later. No module is
excused: ``ContourPlan.animate``'s page is written by ``planning/animation.py``, in the plan's own
stage as its export is.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "toppra_contact"
#: Earlier stages first. exceptions.py is imported by all; cli.py and __init__.py by none.
STAGES = ("exceptions", "files", "interrupts", "geometry", "robot", "constraints", "task", "inputs", "planning", "analysis", "batch", "drivers", "cli", "__init__")


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _stage(parts: list[str]) -> str:
    return parts[0].removesuffix(".py") if parts else "__init__"


def _imported_stages(path: Path, package_root: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, stage) of every relative import in ``path``, a module under ``package_root``."""
    return [(line, _stage(target)) for line, target, _ in _relative_imports(path, package_root)]


def _relative_imports(path: Path, package_root: Path = PACKAGE) -> list[tuple[int, list[str], list[str]]]:
    """(line, module parts, names) of every ``from .x import y`` in ``path``, at any depth."""
    package = list(path.relative_to(package_root).parts[:-1])
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level:
            if node.level - 1 > len(package):
                raise AssertionError(f"{path}:{node.lineno}: import beyond the package")
            base = package[: len(package) - (node.level - 1)]
            target = base + (node.module.split(".") if node.module else [])
            found.append((node.lineno, target, [alias.name for alias in node.names]))
    return found


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_only_from_earlier_stages(path):
    mine = _stage(list(path.relative_to(PACKAGE).parts))
    assert mine in STAGES, f"{path.relative_to(PACKAGE)} is in no stage: add it to STAGES and the docs"
    later = [
        f"line {line}: {stage}" for line, stage in _imported_stages(path) if STAGES.index(stage) > STAGES.index(mine)
    ]
    assert not later, f"{path.relative_to(PACKAGE)} ({mine}) imports from later stages: {later}"


def test_the_layering_check_sees_a_backward_import(tmp_path):
    """The check above can fail: a lazy import of the planner in a geometry module is seen."""
    fake = tmp_path / "toppra_contact" / "geometry" / "bad.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("def f():\n    from ..planning.planner import plan_path\n    from . import path\n")
    assert _imported_stages(fake, tmp_path / "toppra_contact") == [(2, "planning"), (3, "geometry")]


def test_architecture_doc_maps_every_module():
    """Every module file appears in docs/architecture.md's module map (its second column), and no other."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = [line.split("|") for line in text.splitlines() if line.startswith("|")]
    named = {m for row in rows if len(row) > 2 for m in re.findall(r"`((?:[a-z_]+/)?[a-z_]+\.py)`", row[2])}
    actual = {str(p.relative_to(PACKAGE)) for p in _modules()}
    assert actual - named == set(), f"modules missing from docs/architecture.md: {sorted(actual - named)}"
    assert named - actual == set(), f"docs/architecture.md names modules that do not exist: {sorted(named - actual)}"
