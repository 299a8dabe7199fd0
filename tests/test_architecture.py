"""The package's layout keeps its data flow one-way, and docs/architecture.md maps every module.

Stages, in the order data flows through them (docs/architecture.md): a module may import from its
own stage and from earlier ones, never from a later one. The check reads the relative imports of
every module (at any depth, lazy imports inside functions included), so a dependency that runs
backwards fails here rather than as an import cycle later.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "toppra_contact"
#: Imports that run backwards on purpose, each by a call-time import in one named function: (module,
#: function, stage imported). ``ContourPlan.animate`` is the API the users asked for (issue 16) beside
#: ``plan.export``; the page needs meshcat and the simulation's types, which belong to analysis.
LATE_IMPORTS = {("planning/trajectory.py", "animate", "analysis")}
#: Earlier stages first. exceptions.py is imported by all; cli.py and __init__.py by none.
STAGES = ("exceptions", "files", "interrupts", "geometry", "robot", "constraints", "task", "inputs", "planning", "analysis", "batch", "drivers", "cli", "__init__")


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _stage(parts: list[str]) -> str:
    return parts[0].removesuffix(".py") if parts else "__init__"


def _imported_stages(path: Path, package_root: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, stage) of every relative import in ``path``, a module under ``package_root``, but the
    call-time imports that :data:`LATE_IMPORTS` names."""
    package = list(path.relative_to(package_root).parts[:-1])
    module = "/".join(path.relative_to(package_root).parts)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    enclosing = {}  # import node -> name of the innermost function around it
    for function in (n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))):
        for inner in ast.walk(function):
            enclosing[inner] = function.name  # inner functions are walked later and overwrite
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            if node.level - 1 > len(package):
                raise AssertionError(f"{path}:{node.lineno}: import beyond the package")
            base = package[: len(package) - (node.level - 1)]
            target = base + (node.module.split(".") if node.module else [])
            stage = _stage(target)
            if (module, enclosing.get(node), stage) not in LATE_IMPORTS:
                found.append((node.lineno, stage))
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


def test_a_late_import_is_allowed_only_where_named(tmp_path):
    """ContourPlan.animate may import analysis at call time; the same import elsewhere in that module is caught."""
    fake = tmp_path / "toppra_contact" / "planning" / "trajectory.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(
        "class ContourPlan:\n"
        "    def animate(self):\n        from ..analysis.animation import animate_plan\n"
        "    def sample(self):\n        from ..analysis.checks import check_plan\n"
    )
    assert _imported_stages(fake, tmp_path / "toppra_contact") == [(5, "analysis")]


def test_architecture_doc_maps_every_module():
    """Every module file appears in docs/architecture.md's module map (its second column), and no other."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = [line.split("|") for line in text.splitlines() if line.startswith("|")]
    named = {m for row in rows if len(row) > 2 for m in re.findall(r"`((?:[a-z_]+/)?[a-z_]+\.py)`", row[2])}
    actual = {str(p.relative_to(PACKAGE)) for p in _modules()}
    assert actual - named == set(), f"modules missing from docs/architecture.md: {sorted(actual - named)}"
    assert named - actual == set(), f"docs/architecture.md names modules that do not exist: {sorted(named - actual)}"
