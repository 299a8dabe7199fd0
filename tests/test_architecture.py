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
import functools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "toppra_contact"
#: The longest a function may be, ``def`` to its last line (issue 24: longer ones in named steps).
MAX_FUNCTION_LINES = 100
#: Earlier stages first. exceptions.py is imported by all; _toppra.py by every module that imports toppra;
#: cli.py and __init__.py by none.
STAGES = ("exceptions", "_toppra", "files", "interrupts", "options", "geometry", "robot", "constraints", "task", "inputs", "planning", "analysis", "batch", "drivers", "cli", "__init__")


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _stage(parts: list[str]) -> str:
    return parts[0].removesuffix(".py") if parts else "__init__"


def _imported_stages(path: Path, package_root: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, stage) of every relative import in ``path``, a module under ``package_root``
    (``from .. import x`` of a top-level module x: x's stage)."""
    found = []
    for line, target, names in _relative_imports(path, package_root):
        modules = [name for name in names if not target and _module_file([name], package_root)]
        found.extend((line, _stage([name])) for name in modules)
        if target or len(modules) < len(names):
            found.append((line, _stage(target)))
    return found


@functools.lru_cache(maxsize=None)
def _tree(source: str) -> ast.Module:
    """The syntax tree of a module's text, parsed once (the tests below walk each module's many times)."""
    return ast.parse(source)


@functools.lru_cache(maxsize=None)
def _import_nodes(source: str) -> tuple[ast.ImportFrom, ...]:
    """The relative ``from`` imports of a module's text, at any depth, found once."""
    return tuple(n for n in ast.walk(_tree(source)) if isinstance(n, ast.ImportFrom) and n.level)


def _relative_imports(path: Path, package_root: Path = PACKAGE) -> list[tuple[int, list[str], list[str]]]:
    """(line, module parts, names) of every ``from .x import y`` in ``path``, at any depth."""
    package = list(path.relative_to(package_root).parts[:-1])
    found = []
    for node in _import_nodes(path.read_text(encoding="utf-8")):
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
    fake.write_text("def f():\n    from ..planning.planner import plan_path\n    from . import path\n    from .. import cli\n")
    (tmp_path / "toppra_contact" / "cli.py").write_text("")
    assert _imported_stages(fake, tmp_path / "toppra_contact") == [(2, "planning"), (3, "geometry"), (4, "cli")]


def _module_file(parts: list[str], package_root: Path) -> str | None:
    """The module that import ``parts`` name, as a path under ``package_root`` (``x/y.py`` or ``x/y/__init__.py``)."""
    for candidate in (Path(*parts).with_suffix(".py") if parts else None, Path(*parts, "__init__.py")):
        if candidate is not None and (package_root / candidate).is_file():
            return str(candidate)
    return None


def _import_graph(package_root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the modules it imports by name: every relative import, at any depth, those for type
    checking and at call time included (``from . import x`` names the submodule x).

    A package's ``__init__.py``, which Python runs before any of its modules, is not counted as
    imported by them: only the imports a module writes are its edges.
    """
    graph = {}
    for path in sorted(package_root.rglob("*.py")):
        edges = set()
        for _, target, names in _relative_imports(path, package_root):
            submodules = [_module_file(target + [name], package_root) for name in names]
            edges.update(m for m in submodules if m is not None)
            if None in submodules:  # a name defined in the module itself
                edges.add(_module_file(target, package_root))
        graph[str(path.relative_to(package_root))] = edges - {None}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph``: its strongly connected sets of modules (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:  # v is the first of its set on the stack: pop the set
            members = stack[stack.index(v) :]
            del stack[stack.index(v) :]
            if len(members) > 1 or v in graph.get(v, ()):
                found.append(sorted(members))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every module ``start`` imports, directly or through others."""
    seen, todo = set(), [start]
    while todo:
        for w in graph.get(todo.pop(), ()):
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return seen


def test_no_import_cycles():
    """No modules import each other, even where one of the imports is for type checking only (issue 24)."""
    cycles = _cycles(_import_graph())
    assert cycles == [], f"modules that import each other (a circle to break): {cycles}"


def test_the_cycle_check_sees_a_type_checking_cycle(tmp_path):
    """The check above can fail: the circle ``trajectory.py`` once made with its helpers, one side for
    type checking only, is found, and a module importing into it from outside is not part of it."""
    root = tmp_path / "toppra_contact"
    (root / "planning").mkdir(parents=True)
    (root / "planning" / "trajectory.py").write_text("from .samples import plan_states\n")
    (root / "planning" / "samples.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .trajectory import ContourPlan\n"
    )
    (root / "planning" / "summary.py").write_text("from . import samples, trajectory\n")
    (root / "planning" / "__init__.py").write_text("")
    assert _cycles(_import_graph(root)) == [["planning/samples.py", "planning/trajectory.py"]]


@pytest.mark.parametrize(
    "lower, upper",
    [
        ("geometry/surfaces.py", "geometry/mesh.py"),  # issue 24: once a circle
        *(
            (f"planning/{helper}.py", "planning/trajectory.py")  # the plan's methods delegate down to these
            for helper in ("plan_types", "samples", "rates", "summary", "export", "animation")
        ),
    ],
)
def test_one_way_within_a_stage(lower, upper):
    """``upper`` imports ``lower`` (directly or through others) and nothing ``lower`` imports leads back."""
    graph = _import_graph()
    assert lower in _reachable(graph, upper), f"{upper} no longer uses {lower}: update this test"
    assert upper not in _reachable(graph, lower), f"{lower} imports {upper}, which imports it"


def _long_functions(path: Path, limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int, int]]:
    """(name, line, lines) of every function or method in ``path`` longer than ``limit`` lines, from its
    ``def`` to its last line (decorators not counted), nested ones on their own."""
    tree = _tree(path.read_text(encoding="utf-8"))
    functions = (n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)))
    sizes = ((f.name, f.lineno, f.end_lineno - f.lineno + 1) for f in functions)
    return sorted(size for size in sizes if size[2] > limit)


def test_no_function_is_over_100_lines():
    """A function longer than a screenful is split into named steps (issue 24): private helpers that say
    what each step does."""
    offenders = [
        f"{path.relative_to(PACKAGE)}:{line} {name} ({lines} lines)"
        for path in _modules()
        for name, line, lines in _long_functions(path)
    ]
    assert offenders == [], f"functions over {MAX_FUNCTION_LINES} lines: split them into named steps: {offenders}"


def test_the_length_check_sees_a_long_method(tmp_path):
    """The check above can fail: a method of 101 lines is found, one of 100 and its decorator are not."""
    body = "".join(f"        x{k} = {k}\n" for k in range(99))  # with its def: 100 lines
    fake = tmp_path / "long.py"
    fake.write_text(f"class A:\n    @staticmethod\n    def short():\n{body}\n    def long(self):\n{body}        return 1\n")
    assert _long_functions(fake) == [("long", 104, 101)]


def test_architecture_doc_maps_every_module():
    """Every module file appears in docs/architecture.md's module map (its second column), and no other."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = [line.split("|") for line in text.splitlines() if line.startswith("|")]
    named = {m for row in rows if len(row) > 2 for m in re.findall(r"`((?:[a-z_]+/)?[a-z_]+\.py)`", row[2])}
    actual = {str(p.relative_to(PACKAGE)) for p in _modules()}
    assert actual - named == set(), f"modules missing from docs/architecture.md: {sorted(actual - named)}"
    assert named - actual == set(), f"docs/architecture.md names modules that do not exist: {sorted(named - actual)}"
