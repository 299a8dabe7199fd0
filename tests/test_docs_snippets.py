"""Every example in README.md and docs/*.md runs as printed.

Each ```python block is run on its own, as ``python -c`` runs it (a module ``__main__`` of its
own; in this process, :func:`run_python`, or with ``DOCS_IN_PROCESS=0`` in a fresh interpreter),
and each ```sh block marked runnable is run line by line; both from a scratch directory where ``robots/``
and ``scripts/`` are links to the repository's, so that the shipped tasks are reached
by the same relative paths as from the repository root and whatever an example
writes (``out/``, ``plan.npz``, figures) lands in the scratch directory.

Conventions in the Markdown files:

- an HTML comment ``<!-- runnable -->`` on the line just before a ```sh fence marks
  that block as runnable; an unmarked ```sh block (``make demo``, which would build a
  virtual environment, or a usage synopsis) is not run;
- a ```text block right after a runnable block is the output it prints, compared in
  full (:func:`compare_output`): line by line, the words as shown, every number to the
  digits shown (durations, entry s, impulses, binding ratios, check figures, row counts),
  so that the documented figures cannot drift from the code. Three kinds of figure are
  volatile and compared as such, explicitly:

  - timings (``TOPP-RA in 0.063 s``, ``third-order program in 8.2 s``) and the third-order
    program's iterations: any non-negative number (speed is the benchmarks' to report, never a
    test's; where an interior-point method stops is its tolerance's);
  - rounding-level figures, shown below 1e-9 in magnitude (``impulse 5.55e-17``,
    ``max |phi| in contact 4.5e-13``): the run's must be below 1e-9 too, its digits and
    sign are the processor's;
  - the order of the limits on a ``binds in`` line: ties at a ratio of 1.0000 are
    ordered by rounding, so the items are compared as a set (each to its digits);

- a ```sh line that is exactly ``toppra-contact ARGS`` or ``python scripts/NAME.py ARGS`` (plain or
  single-quoted words: no pipe, redirection, ``&&``, variable or glob) runs in this process
  (tests/cli_runner.py, which answers as the process would), to save the 1 to 3 s a fresh
  interpreter spends importing; any other line runs in bash;
- a block with no shown output must not print anything (but ``toppra-contact --version``,
  which prints pyproject.toml's version); and every block's files that
  :data:`FILE_CHECKS` knows are checked: their columns and row counts as docs/usage.md
  and docs/batch.md state them.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from .cli_runner import run_cli, run_script

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUNNABLE = "<!-- runnable -->"
LINKED = ("robots", "scripts", "docs")  # what the examples reach by a relative path (docs: docs/examples)
TF = re.compile(r"\btf = ([0-9]+(?:\.[0-9]+)?) s\b")
#: A number as the docs print it: not part of a word (``panda_joint2``, ``wipe_table-001``) or a path.
NUMBER = re.compile(r"(?<![\w.\-/])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w/]|\.\w)")
#: Figures of timing: any value (see the module docstring).
VOLATILE = [re.compile(r"TOPP-RA in ([0-9.]+) s"), re.compile(r"third-order program in ([0-9.]+) s"),
            re.compile(r"\((\d+) iterations, ")]  # the program's iterations: where its interior point stops
#: Figures shown below this magnitude are rounding: the run's must be below it too.
ROUNDING = 1e-9
TIMEOUT = 300  # seconds per block: a hung example fails instead of stalling the suite
#: A shell line that is only ``toppra-contact`` and its arguments, each a plain word or single-quoted: no
#: shell syntax (pipes, redirection, ``&&``, ``$``, globs, assignments), so bash would pass them as written.
IN_PROCESS = re.compile(r"toppra-contact(?: +(?:[\w./,=:+@%-]+|'[^']*'))* *")
#: The same for ``python scripts/NAME.py`` and its arguments: the script runs here as ``__main__``.
SCRIPT_IN_PROCESS = re.compile(r"python +scripts/[\w-]+\.py(?: +(?:[\w./,=:+@%-]+|'[^']*'))* *")


@dataclass(frozen=True)
class Block:
    """A fenced code block: its language, first line number (the fence's), text and shown output."""

    document: Path
    line: int
    language: str
    text: str
    output: str | None

    @property
    def name(self) -> str:
        return f"{self.document.relative_to(ROOT)}:{self.line}"


def _blocks(document: Path) -> list[Block]:
    """The ```python blocks and the runnable ```sh blocks of a Markdown file, with their shown output."""
    lines = document.read_text(encoding="utf-8").splitlines()
    fences: list[tuple[int, int, str, str, bool]] = []  # (open, close: 0-based), language, text, marked
    i = 0
    while i < len(lines):
        match = re.match(r"^```(\w*)\s*$", lines[i])
        if match is None:
            i += 1
            continue
        start = i
        i += 1
        while i < len(lines) and lines[i].rstrip() != "```":
            i += 1
        marked = start > 0 and lines[start - 1].strip() == RUNNABLE
        fences.append((start, i, match.group(1), "\n".join(lines[start + 1 : i]), marked))
        i += 1
    blocks = []
    for k, (start, end, language, text, marked) in enumerate(fences):
        if language == "python" or (language == "sh" and marked):
            output = None
            if k + 1 < len(fences) and fences[k + 1][2] == "text":
                between = lines[end + 1 : fences[k + 1][0]]
                if not any(s.strip() for s in between):  # the output block follows directly
                    output = fences[k + 1][3]
            blocks.append(Block(document, start + 1, language, text, output))
    return blocks


def _commands(text: str) -> list[str]:
    """The shell commands of a block: one a line, backslash continuations joined, comments skipped."""
    commands, current = [], ""
    for raw in text.splitlines():
        line = raw.rstrip()
        if not current and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if line.endswith("\\"):
            current += line[:-1] + " "
            continue
        commands.append(current + line)
        current = ""
    if current:
        commands.append(current)
    return commands


BLOCKS = [block for document in DOCUMENTS for block in _blocks(document)]


@pytest.fixture
def scratch(tmp_path: Path) -> Path:
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    return tmp_path


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    # the venv's console scripts (toppra-contact) and its python come first on PATH
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def _run(args: list[str] | str, cwd: Path, shell: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run(
        args, cwd=cwd, env=_environment(), shell=shell, executable="/bin/bash" if shell else None,
        capture_output=True, text=True, timeout=TIMEOUT,
    )


#: ``DOCS_IN_PROCESS=0`` runs every python block in a fresh interpreter, as a reader's ``python -c`` would.
IN_THIS_PROCESS = os.environ.get("DOCS_IN_PROCESS", "1") != "0"


def run_python(text: str, name: str, cwd: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """What a python block prints, run in this process as ``python -c`` runs it: a fresh ``__main__``
    namespace, in ``cwd``, with Matplotlib on Agg; an exception fails the test with its traceback.

    A fresh interpreter would spend 1 to 2 s importing NumPy, SciPy, toppra and Pinocchio and
    loading the compiled passes before the block's first line; the blocks change no module's state.
    """
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setattr(sys, "argv", ["-c"])
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), warnings.catch_warnings():
        exec(compile(text, name, "exec"), {"__name__": "__main__"})  # exec adds the builtins
    return printed.getvalue()


def _run_line(command: str, cwd: Path) -> subprocess.CompletedProcess:
    """One line of a ```sh block: in this process when it is only ``toppra-contact ARGS`` (:data:`IN_PROCESS`)
    or ``python scripts/NAME.py ARGS`` (:data:`SCRIPT_IN_PROCESS`)."""
    if IN_PROCESS.fullmatch(command):
        return run_cli(*shlex.split(command)[1:], cwd=cwd)
    if SCRIPT_IN_PROCESS.fullmatch(command):
        script, *args = shlex.split(command)[1:]
        return run_script(Path(cwd) / script, *args, cwd=cwd)
    return _run(command, cwd, shell=True)


def test_only_plain_command_lines_run_in_this_process() -> None:
    for plain in ("toppra-contact plan robots/sigma/case2.toml --export case2.csv --rate 250",
                  "toppra-contact sweep robots/ur5/wipe_table.toml --set contact.normal_force=10,290 --out-dir feed/",
                  "toppra-contact batch 'robots/**/*.toml' --jobs 2"):
        assert IN_PROCESS.fullmatch(plain), plain
    for shell in ("toppra-contact plan robots/sigma/case2.toml --json > plan.json",
                  "toppra-contact check polish.csv --limits franka_panda || echo \"exit status $?\"",
                  "toppra-contact check franka.csv | head -n 1", "toppra-contact batch robots/*/*.toml",
                  "toppra-contact plan $TASK", "MPLBACKEND=Agg toppra-contact plan x.toml", "toppra-contact plan x.toml; ls",
                  "toppra-contact plan \"x y.toml\"", "toppra-contact plan ~/x.toml", "python scripts/plan_task.py x.toml"):
        assert not IN_PROCESS.fullmatch(shell), shell
    assert SCRIPT_IN_PROCESS.fullmatch("python scripts/plan_task.py robots/ur5/wipe_table.toml --plot figures/ur5")
    for shell in ("python -c 'print(1)'", "python scripts/plan_task.py x.toml > out.txt", "python ../x.py",
                  "python scripts/plan_task.py $TASK", "python -m toppra_contact.cli plan x.toml"):
        assert not SCRIPT_IN_PROCESS.fullmatch(shell), shell


def test_a_python_block_prints_the_same_in_this_process_and_in_a_fresh_interpreter(scratch, monkeypatch) -> None:
    """run_python against ``python -c`` on one block of the docs (the shortest that prints)."""
    block = min((b for b in BLOCKS if b.language == "python" and b.output), key=lambda b: len(b.text))
    fresh = _run([sys.executable, "-c", block.text], scratch)
    assert fresh.returncode == 0, fresh.stderr
    assert run_python(block.text, block.name, scratch, monkeypatch) == fresh.stdout != ""


def test_the_documents_have_examples() -> None:
    """The collection below is not empty by accident (a changed fence syntax would skip everything)."""
    assert any(b.document.name == "README.md" and b.language == "python" for b in BLOCKS)
    assert any(b.document.name == "README.md" and b.language == "sh" for b in BLOCKS)
    assert any(b.output is not None for b in BLOCKS)


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: f"{b.name}[{b.language}]")
def test_example_runs(block: Block, scratch: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if block.language == "python" and IN_THIS_PROCESS:
        printed = run_python(block.text, block.name, scratch, monkeypatch)
    elif block.language == "python":
        result = _run([sys.executable, "-c", block.text], scratch)
        assert result.returncode == 0, f"{block.name}: exit status {result.returncode}\n{result.stderr}"
        printed = result.stdout
    else:
        printed = ""
        for command in _commands(block.text):
            result = _run_line(command, scratch)
            assert result.returncode == 0, (
                f"{block.name}: `{command}` exited with status {result.returncode}\n{result.stderr}"
            )
            printed += result.stdout
    if block.output is None and block.text.strip() == "toppra-contact --version":  # each release changes it
        version = re.search(r'^version = "(.+)"$', (ROOT / "pyproject.toml").read_text(), re.M).group(1)
        assert printed == f"toppra-contact {version}\n", printed
    elif block.output is None:
        assert not printed.strip(), f"{block.name}: prints {printed!r}; show it in a ```text block after it"
    else:
        compare_output(block.name, block.output, printed)
    for relative, check in FILE_CHECKS.items():
        if (scratch / relative).exists():
            check(scratch / relative, block)


def _numbers(line: str) -> tuple[list[str], list[str]]:
    """The line's words between numbers, and its numbers (as text)."""
    words, numbers, at = [], [], 0
    for m in NUMBER.finditer(line):
        words.append(line[at : m.start()])
        numbers.append(m.group(0))
        at = m.end()
    words.append(line[at:])
    return words, numbers


def _same_figure(shown: str, ran: str) -> bool:
    """``ran`` is ``shown`` to the digits shown (half a unit of the last one), or both are rounding-level."""
    value, target = float(ran), float(shown)
    if abs(target) < ROUNDING:
        return abs(value) < ROUNDING
    mantissa, _, exponent = shown.lower().partition("e")
    digits = len(mantissa.partition(".")[2])
    unit = 10.0 ** (int(exponent or 0) - digits)
    return abs(value - target) <= 0.5 * unit + 1e-12 * abs(target)


def _volatile(line: str) -> str:
    """The line with its timings replaced by a marker (compared as a number >= 0 below)."""
    for pattern in VOLATILE:
        line = pattern.sub(lambda m: m.group(0).replace(m.group(1), "<volatile>"), line)
    return line


def _compare_line(name: str, k: int, shown: str, ran: str) -> None:
    where = f"{name}, output line {k + 1}"
    for pattern in VOLATILE:
        for m in pattern.finditer(ran):
            assert float(m.group(1)) >= 0.0, f"{where}: {ran!r}"
    shown, ran = _volatile(shown), _volatile(ran)
    if shown.lstrip().startswith("binds in") and ran.lstrip().startswith("binds in"):
        head_shown, _, items_shown = shown.partition(" binds in ")[2].partition(" ")
        head_ran, _, items_ran = ran.partition(" binds in ")[2].partition(" ")
        assert head_shown == head_ran, f"{where}: shows {shown!r}, the run printed {ran!r}"
        items_shown, items_ran = [x.strip() for x in items_shown.split(",")], [x.strip() for x in items_ran.split(",")]
        assert len(items_shown) == len(items_ran), f"{where}: shows {shown!r}, the run printed {ran!r}"
        for item in items_shown:  # each limit once, its ratio to the digits shown
            limit, _, ratio = item.rpartition(" ")
            matches = [x for x in items_ran if x.rpartition(" ")[0] == limit]
            assert matches and _same_figure(ratio, matches[0].rpartition(" ")[2]), (
                f"{where}: shows {item!r}, the run printed {ran!r}")
        return
    words_shown, numbers_shown = _numbers(shown)
    words_ran, numbers_ran = _numbers(ran)
    assert words_shown == words_ran and len(numbers_shown) == len(numbers_ran), (
        f"{where}: shows {shown!r}, the run printed {ran!r}")
    for a, b in zip(numbers_shown, numbers_ran):
        assert _same_figure(a, b), f"{where}: shows {a} in {shown!r}, the run printed {b} in {ran!r}"


def compare_output(name: str, shown: str, printed: str) -> None:
    """Every line of the shown output against the run's (module docstring)."""
    shown_lines, ran_lines = shown.rstrip("\n").splitlines(), printed.rstrip("\n").splitlines()
    assert len(shown_lines) == len(ran_lines), (
        f"{name}: the output shows {len(shown_lines)} lines, the run printed {len(ran_lines)}:\n{printed}")
    for k, (a, b) in enumerate(zip(shown_lines, ran_lines)):
        _compare_line(name, k, a, b)


def test_the_comparison_catches_a_changed_figure():
    """compare_output fails on a changed duration, word, line count or binding item; passes on volatile ones."""
    shown = "x.toml: tf = 3.9925 s\n  binds in contact  torque y 1.0000, torque x 0.9998\n  2000 gridpoints, TOPP-RA in 0.063 s\n  impulse 5.55e-17"
    same = "x.toml: tf = 3.9925 s\n  binds in contact  torque x 0.9998, torque y 1.0000\n  2000 gridpoints, TOPP-RA in 1.234 s\n  impulse -2e-16"
    compare_output("ok", shown, same)
    for changed in (same.replace("3.9925", "3.9926"), same.replace("0.9998", "0.9997"), same.replace("torque x", "torque z"),
                    same.replace("2000", "1000"), same.replace("-2e-16", "2e-9"), same + "\nmore", same.replace("tf =", "tf:")):
        with pytest.raises(AssertionError):
            compare_output("changed", shown, changed)


def _csv(path: Path) -> tuple[list[str], list[list[str]]]:
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _joint_columns(names: list[str]) -> list[str]:
    return [f"{q}_{j}" for q in ("q", "qd", "qdd", "tau") for j in names]


def _check_export_csv(path: Path, block: Block) -> None:
    """docs/usage.md, controller-rate export: t, q_, qd_, qdd_, tau_ per joint, n_, tool_, normal_force, in_contact;
    one row per t = k / rate up to tf, and tf itself when it is not one of those."""
    header, rows = _csv(path)
    frame = ["n_x", "n_y", "n_z", "tool_x", "tool_y", "tool_z", "tool_qx", "tool_qy", "tool_qz", "tool_qw"]
    assert header == ["t", *_joint_columns(["x", "y"]), *frame, "normal_force", "in_contact"], header
    rate = float(re.search(r"--rate (\S+)", block.text).group(1)) if "--rate" in block.text else 1000.0
    t = [float(r[0]) for r in rows]
    tf = t[-1]
    on_grid = int(np.floor(tf * rate + 1e-9)) + 1
    assert len(rows) == on_grid + (0 if abs(tf * rate - round(tf * rate)) < 1e-9 else 1)
    np.testing.assert_allclose(t[:on_grid], np.arange(on_grid) / rate, rtol=0, atol=1e-12)
    assert {r[-1] for r in rows} <= {"0", "1"}


def _check_samples_npz(path: Path, block: Block) -> None:
    """docs/usage.md, the --out rows: 11 (N - 1) rows of t, s, sd, sdd, q, qd, qdd, tau, normal_force, in_contact."""
    with np.load(path) as z:
        rows = z["t"].shape[0]
        assert rows == 11 * (2000 - 1)  # the default 2000 gridpoints
        for name in ("s", "sd", "sdd", "normal_force", "in_contact"):
            assert z[name].shape == (rows,), name
        for name in ("q", "qd", "qdd", "tau"):
            assert z[name].shape == (rows, 2), name
        assert list(z["joint_names"]) == ["x", "y"]


def _check_trajectory_json(path: Path, block: Block) -> None:
    """docs/usage.md: a ROS 2 JointTrajectory, one point per controller time, as many as the summary's rows."""
    message = json.loads(path.read_text())
    assert message["joint_names"] == ["x", "y"]
    summary = json.loads((path.parent / "plan.json").read_text())
    assert len(message["points"]) == summary["export"]["rows"]
    assert all(len(p["positions"]) == len(p["velocities"]) == len(p["effort"]) == 2 for p in message["points"])
    extra = message["toppra_contact"]  # the documented fields beside ROS's: one entry per point
    assert {"frame_id", "normal_force", "in_contact", "contact_normal", "tool_pose"} <= set(extra)
    assert all(len(extra[key]) == len(message["points"]) for key in ("normal_force", "contact_normal", "tool_pose"))
    assert set(extra["tool_pose"][0]) == {"position", "orientation"} and set(extra["tool_pose"][0]["orientation"]) == set("xyzw")


def _check_sweep_summary(path: Path, block: Block) -> None:
    """docs/batch.md: summary.csv, its documented columns then each swept key's, one row per combination."""
    header, rows = _csv(path)
    documented = ["task", "status", "tf", "approach", "contact", "retract", "binding", "max_torque_ratio", "error"]
    keys = re.findall(r"--set ([\w.]+)=(\S+)", block.text)
    assert header == documented + [key for key, _ in keys], header
    assert len(rows) == int(np.prod([len(values.split(",")) for _, values in keys]))
    for row in rows:
        assert row[1] == "0" and float(row[2]) == pytest.approx(sum(float(x) for x in row[3:6]), rel=1e-12)


#: Files the examples write, by their path relative to the scratch folder, and what they must hold.
FILE_CHECKS = {
    "case2.csv": _check_export_csv,
    "plan.npz": _check_samples_npz,
    "case2.json": _check_trajectory_json,
    "sweep/summary.csv": _check_sweep_summary,
}
