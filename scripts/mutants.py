"""``make mutants``: mutation testing of the planner with mutmut, then its score (docs/development.md).

mutmut (its configuration is ``[tool.mutmut]`` in pyproject.toml: what is mutated, the fast
subset of tests that must kill each mutant) copies the source into ``mutants/``, changes one
operator, number, name or argument at a time, and runs the tests that cover it. A mutant the
tests fail on is killed; one they pass on survives: either a test is missing, or the mutant is
equivalent (it changes nothing observable, e.g. a tolerance's last digit). Results are kept in
``mutants/``: a second run only runs the mutants of functions that changed since, so after
other work lands ``make mutants`` refreshes the score (``rm -rf mutants`` starts afresh).

Usage: ``python scripts/mutants.py [--max-children N] [--report-only]``. Prints the counts, the
score (killed / (killed + survived), timeouts count as killed) and every survivor's name;
``mutmut show NAME`` prints a survivor's diff.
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


def refresh_data_files() -> None:
    """Copy the package's data files (presets.toml, the FR3's URDF) into an existing ``mutants/``.

    mutmut 3.x regenerates the ``.py`` files it mutates but leaves the copies of other files in
    ``mutants/src`` as its first run made them: a preset added since would be missing there, and the
    tests fail before any mutant runs ("failed to collect stats")."""
    copy = ROOT / "mutants" / "src"
    if not copy.is_dir():
        return  # the first run copies everything itself
    for source in (ROOT / "src").rglob("*"):
        if source.is_file() and source.suffix != ".py" and "__pycache__" not in source.parts:
            target = copy / source.relative_to(ROOT / "src")
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-children", type=int, default=os.cpu_count() or 1, help="mutants run at once")
    parser.add_argument("--report-only", action="store_true", help="print the score of the last run, run nothing")
    args = parser.parse_args(argv)
    if not args.report_only:
        refresh_data_files()
        subprocess.run([*MUTMUT, "run", "--max-children", str(args.max_children)], cwd=ROOT, check=False)
    subprocess.run([*MUTMUT, "export-cicd-stats"], cwd=ROOT, check=True, capture_output=True)
    stats = json.loads((ROOT / "mutants" / "mutmut-cicd-stats.json").read_text())
    killed = stats.get("killed", 0) + stats.get("timeout", 0)
    survived = stats.get("survived", 0)
    print(json.dumps(stats))
    if killed + survived:
        print(f"score: {killed} of {killed + survived} killed ({killed / (killed + survived):.1%})")
    survivors = subprocess.run([*MUTMUT, "results"], cwd=ROOT, capture_output=True, text=True).stdout
    print(survivors, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
