"""``make mutants``: mutation testing of the planner with mutmut, then its score (docs/development.md).

mutmut (its configuration is ``[tool.mutmut]`` in pyproject.toml: what is mutated, the fast
subset of tests that must kill each mutant) copies the source into ``mutants/``, changes one
operator, number, name or argument at a time, and runs the tests that cover it. A mutant the
tests fail on is killed; one they pass on survives: either a test is missing, or the mutant is
equivalent (it changes nothing observable, e.g. a tolerance's last digit). Results are kept in
``mutants/``: a second run only runs the mutants of functions that changed since, so after
other work lands ``make mutants`` refreshes the score (``rm -rf mutants`` starts afresh).

Usage: ``python scripts/mutants.py [--max-children N] [--report-only] [--seidel]``. Prints the counts, the
score (killed / (killed + survived), timeouts count as killed) and every survivor's name;
``mutmut show NAME`` prints a survivor's diff.

``--seidel`` (``make mutants-seidel``): ``planning/_seidel.py``, the numba kernels, alone, in a scratch
copy of the repository (``build/mutants-seidel``: its own ``[tool.mutmut]``, :data:`SEIDEL_CONFIG`,
so that ``make mutants``' configuration and results stay as they are), with numba's JIT off
(``NUMBA_DISABLE_JIT=1``: ``njit`` returns the Python function, so mutmut's trampolines run) against
the tests that exercise the kernels and run fast in pure Python. ``mutmut show NAME`` for its
survivors runs in ``build/mutants-seidel``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTMUT = [sys.executable, "-m", "mutmut"]
#: --seidel: the scratch copy, and its [tool.mutmut] (in place of pyproject.toml's)
SEIDEL_ROOT = ROOT / "build" / "mutants-seidel"
SEIDEL_CONFIG = """[tool.mutmut]
source_paths = ["src/"]
only_mutate = ["src/toppra_contact/planning/_seidel.py"]
disable_mutation_types = ["string.lower", "string.upper", "string.wrap"]
also_copy = ["robots/"]
pytest_add_cli_args = ["-p", "no:cacheprovider", "-p", "no:xdist", "-p", "no:randomly", "-q", "-x"]
pytest_add_cli_args_test_selection = [
    "tests/test_seidel_kernels.py",
    "tests/test_stage_lp.py",
    "tests/test_passes.py::test_compiled_pass_is_toppras_on_random_rows",
    "tests/test_passes.py::test_random_rows_reach_every_outcome",
    "tests/test_passes.py::test_compiled_forward_pass_retries_as_toppras",
    "tests/test_passes.py::test_the_outcome_codes_are_the_kernels",
]
"""


def refresh_data_files(root: Path = ROOT) -> None:
    """Copy the package's data files (presets.toml, the FR3's URDF) into an existing ``mutants/``.

    mutmut 3.x regenerates the ``.py`` files it mutates but leaves the copies of other files in
    ``mutants/src`` as its first run made them: a preset added since would be missing there, and the
    tests fail before any mutant runs ("failed to collect stats")."""
    copy = root / "mutants" / "src"
    if not copy.is_dir():
        return  # the first run copies everything itself
    for source in (root / "src").rglob("*"):
        if source.is_file() and source.suffix != ".py" and "__pycache__" not in source.parts:
            target = copy / source.relative_to(root / "src")
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def seidel_scratch() -> Path:
    """The --seidel run's copy of src/, tests/, robots/ and pyproject.toml (with :data:`SEIDEL_CONFIG` as its
    [tool.mutmut]), refreshed from the repository; mutmut's own ``mutants/`` in it is kept."""
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", ".hypothesis")
    for folder in ("src", "tests", "robots"):
        shutil.copytree(ROOT / folder, SEIDEL_ROOT / folder, ignore=ignore, dirs_exist_ok=True)
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    start = text.index("[tool.mutmut]")
    end = text.find("\n[", start)
    rest = "" if end < 0 else text[end + 1 :]
    (SEIDEL_ROOT / "pyproject.toml").write_text(text[:start] + SEIDEL_CONFIG + rest, encoding="utf-8")
    return SEIDEL_ROOT


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-children", type=int, default=os.cpu_count() or 1, help="mutants run at once")
    parser.add_argument("--report-only", action="store_true", help="print the score of the last run, run nothing")
    parser.add_argument("--seidel", action="store_true", help="planning/_seidel.py alone, JIT off, in build/mutants-seidel")
    args = parser.parse_args(argv)
    root, env = ROOT, None
    if args.seidel:
        root, env = seidel_scratch(), {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    if not args.report_only:
        refresh_data_files(root)
        subprocess.run([*MUTMUT, "run", "--max-children", str(args.max_children)], cwd=root, env=env, check=False)
    subprocess.run([*MUTMUT, "export-cicd-stats"], cwd=root, env=env, check=True, capture_output=True)
    stats = json.loads((root / "mutants" / "mutmut-cicd-stats.json").read_text())
    killed = stats.get("killed", 0) + stats.get("timeout", 0)
    survived = stats.get("survived", 0)
    print(json.dumps(stats))
    if killed + survived:
        print(f"score: {killed} of {killed + survived} killed ({killed / (killed + survived):.1%})")
    survivors = subprocess.run([*MUTMUT, "results"], cwd=root, env=env, capture_output=True, text=True).stdout
    print(survivors, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
