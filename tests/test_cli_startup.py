"""A newcomer's first commands: --version, --help, and imports that leave the numerics alone.

Speed itself is not asserted (timed tests are flaky on shared machines); what makes
--help fast is: NumPy, toppra, Pinocchio and matplotlib are not imported by it.
"""

import ast
import json
import re
import subprocess
import sys
from importlib import import_module, metadata
from pathlib import Path

import pytest

import toppra_contact
from toppra_contact import cli

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "toppra_contact.cli"]
HEAVY = ("numpy", "scipy", "toppra", "pinocchio", "matplotlib")


def heavy_modules_after(code: str) -> list[str]:
    """The heavy modules a fresh interpreter has imported after running ``code``."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]), file=sys.stderr)"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stderr.strip().splitlines()[-1])


def help_text(capsys, *command: str) -> str:
    with pytest.raises(SystemExit) as exc:
        cli.main([*command, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


# --version


def test_version_is_the_installed_metadata():
    res = subprocess.run(CLI + ["--version"], capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == ""
    assert res.stdout == f"toppra-contact {metadata.version('toppra-contact')}\n"


def test_version_without_metadata_says_it_is_not_installed(monkeypatch, capsys):
    def not_installed(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", not_installed)
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("toppra-contact unknown") and "not installed" in out


# --help


@pytest.mark.parametrize("command", [(), ("plan",), ("verify",), ("check",)], ids=["top", "plan", "verify", "check"])
def test_help_is_plain_text(capsys, command):
    text = help_text(capsys, *command)
    assert "`" not in text
    assert not re.search(r":[a-z]+:", text), "a reStructuredText role (:mod:, :func:, ...) in --help"


@pytest.mark.parametrize(
    "command, commands, statuses",
    [((), {"plan", "verify"}, {0, 2, 3}), (("plan",), {"plan"}, {0, 2, 3}), (("verify",), {"verify"}, {0, 2, 3})],
    ids=["top", "plan", "verify"],
)
def test_help_examples_are_real_commands_and_statuses_are_stated(capsys, command, commands, statuses):
    """Each example names a shipped task file and parses; the exit statuses listed are the ones used."""
    text = help_text(capsys, *command)
    examples = [line.split() for line in text.splitlines() if line.startswith("  toppra-contact ")]
    assert 2 <= len(examples) <= 4, examples
    assert {words[1] for words in examples} == commands
    for words in examples:
        args = cli._parser().parse_args(words[1:])
        assert (ROOT / args.task).is_file(), words
    section = text.split("exit status:\n", 1)[1]
    listed = {int(m) for m in re.findall(r"^  (\d)  ", section, flags=re.M)}
    assert listed == statuses
    assert {cli.EXIT_OK, cli.EXIT_INPUT, cli.EXIT_CHECKS} <= listed


def test_check_help_examples_parse_and_its_statuses_are_stated(capsys):
    """check's examples: a shipped task exported, then checked against a preset and against the task."""
    from toppra_contact.constraints.presets import presets

    text = help_text(capsys, "check")
    examples = [line.split() for line in text.splitlines() if line.startswith("  toppra-contact ")]
    assert [words[1] for words in examples] == ["plan", "check", "check"]
    exported = cli._parser().parse_args(examples[0][1:]).export
    for words in examples[1:]:
        args = cli._parser().parse_args(words[1:])
        assert args.trajectory == exported
        assert (args.limits in presets()) if args.limits is not None else (ROOT / args.task).is_file()
    section = text.split("exit status:\n", 1)[1]
    assert {int(m) for m in re.findall(r"^  (\d)  ", section, flags=re.M)} == {0, 2, 3}


def test_top_help_shows_the_promised_examples(capsys):
    text = help_text(capsys)
    for example in (
        "toppra-contact plan robots/sigma/case2.toml",
        "toppra-contact plan robots/ur5/wipe_table.toml --json",
        "--out plan.npz",
        "--plot figures/",
        "toppra-contact verify robots/sigma/case1.toml",
    ):
        assert example in text


def test_verify_defaults_in_the_help_are_the_simulators():
    """The CLI repeats them so that --help needs no NumPy: they must not drift apart."""
    from toppra_contact.analysis.simulate import DEFAULT_BAUMGARTE, DEFAULT_SUBSTEPS

    from toppra_contact.analysis.verdict import VERIFY_TOLERANCES

    from toppra_contact.analysis.force_control import FORCE_KI, FORCE_KP
    from toppra_contact.analysis.robustness import PROCESS_CRITERIA
    from toppra_contact.constraints.forces import MAX_FRICTION

    args = cli._parser().parse_args(["verify", "task.toml"])
    assert (args.substeps, args.baumgarte) == (DEFAULT_SUBSTEPS, DEFAULT_BAUMGARTE)
    assert cli.TOLERANCES == VERIFY_TOLERANCES
    assert cli.CRITERIA == PROCESS_CRITERIA
    assert cli.FORCE_GAINS == (FORCE_KP, FORCE_KI)
    assert cli.MAX_FRICTION == MAX_FRICTION
    assert args.refine == 1  # the steps' rules as they are; verify doubles it to re-run a failed run
    # not given: verify's tolerances for a run, the process criteria for --robustness (filled in by _verify)
    assert (args.max_deviation, args.max_force_error, args.max_penetration, args.max_touchdown_speed) == (None,) * 4


# lazy imports


@pytest.mark.parametrize(
    "code",
    [
        "import toppra_contact.cli",
        "import toppra_contact, toppra_contact.exceptions",
        "from toppra_contact.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass",
        "from toppra_contact.cli import main\ntry:\n    main(['plan', '--help'])\nexcept SystemExit:\n    pass",
        "from toppra_contact.cli import main\ntry:\n    main(['check', '--help'])\nexcept SystemExit:\n    pass",
        "from toppra_contact.cli import main\ntry:\n    main(['--version'])\nexcept SystemExit:\n    pass",
        "from toppra_contact.cli import main\ntry:\n    main(['plan', 'x.toml', '--gridpoints', 'abc', '--json'])\n"
        "except SystemExit:\n    pass",
    ],
    ids=["import cli", "import package", "--help", "plan --help", "check --help", "--version", "usage error"],
)
def test_startup_does_not_import_the_numerics(code):
    assert heavy_modules_after(code) == []


def test_the_probe_sees_the_numerics_when_a_name_is_used():
    """The check above can fail: the first use of a public name does import them."""
    assert {"numpy", "toppra", "pinocchio"} <= set(heavy_modules_after("import toppra_contact\ntoppra_contact.plan_contour"))


def _type_checking_imports() -> dict[str, str]:
    """{name: module} of the ``if TYPE_CHECKING:`` block of toppra_contact/__init__.py."""
    tree = ast.parse(Path(toppra_contact.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", None) == "TYPE_CHECKING")
    return {alias.name: "." * imp.level + imp.module for imp in block.body for alias in imp.names}


def test_public_names_type_checking_block_and_lazy_table_agree():
    sources = _type_checking_imports()
    assert len(toppra_contact.__all__) == len(set(toppra_contact.__all__))
    assert set(sources) == set(toppra_contact.__all__)
    assert sources == toppra_contact._SOURCES


def test_public_names_are_their_submodules_objects_in_a_fresh_interpreter():
    """Resolved lazily, from scratch, each name is the very object of the module it is imported from."""
    code = (
        "import json, sys\nfrom importlib import import_module\nimport toppra_contact as tc\n"
        "names = [n for n in tc.__all__ if n not in vars(tc)]\n"  # none resolved yet
        "same = [getattr(tc, n) is getattr(import_module(tc._SOURCES[n], 'toppra_contact'), n) for n in tc.__all__]\n"
        "star = {}\nexec('from toppra_contact import *', star)\n"
        "print(json.dumps([names, same, sorted(k for k in star if k != '__builtins__')]))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    unresolved, same, star = json.loads(res.stdout)
    assert unresolved == toppra_contact.__all__
    assert all(same) and len(same) == len(toppra_contact.__all__)
    assert star == sorted(toppra_contact.__all__)


def test_public_names_in_process():
    for name in toppra_contact.__all__:
        obj = getattr(toppra_contact, name)
        assert obj is getattr(import_module(toppra_contact._SOURCES[name], "toppra_contact"), name)
        assert obj is getattr(sys.modules[obj.__module__], name)  # and where it is defined, not a copy
    assert set(toppra_contact.__all__) <= set(dir(toppra_contact))


def test_unknown_public_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'plan_everything'"):
        toppra_contact.plan_everything
    assert not hasattr(toppra_contact, "plan_everything")


def test_a_plan_imports_only_what_it_needs():
    """``plan --json`` (plan, dense samples, checks, summary) imports no figure, animation, mesh, YAML,
    MuJoCo or compiler module, and none of SciPy's submodules that toppra does not import itself. Nor
    matplotlib, which toppra imports for its plotting methods (``_toppra``): those still get the real pyplot,
    and so does a later ``import matplotlib.pyplot``."""
    code = (
        "import sys, io, contextlib, types, pinocchio\n"
        "from toppra_contact import _toppra  # toppra, as the package imports it\n"
        "before = set(sys.modules)\n"
        "from toppra_contact.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['plan', 'robots/sigma/case2.toml', '--json', '--gridpoints', '200']) == 0\n"
        "new = sorted(m for m in set(sys.modules) - before)\n"
        "matplotlib = sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')\n"
        "import toppra.algorithm.algorithm as algorithm, toppra.parametrizer as parametrizer\n"
        "import matplotlib.pyplot as plt\n"
        "report = {'new': new, 'matplotlib': matplotlib, 'real': type(plt) is types.ModuleType and sys.modules['matplotlib.pyplot'] is plt,\n"
        "          'toppras': [algorithm.plt.plot is plt.plot, parametrizer.plt.subplot is plt.subplot]}\n"
        "print(json.dumps(report), file=sys.stderr)"
    )
    res = subprocess.run([sys.executable, "-c", "import json\n" + code], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stderr.strip().splitlines()[-1])
    new = report["new"]
    unwanted = ("matplotlib", "meshcat", "trimesh", "yaml", "mujoco", "numba", "scipy", "dask", "PIL")
    assert not [m for m in new if m.split(".")[0] in unwanted], new
    late = ("animation", "figures", "simulate", "mujoco_engine", "perturbation", "phaseplane")
    stages = ("toppra_contact.analysis.", "toppra_contact.planning.")  # the page is planning's, on call
    assert not [m for m in new if m.startswith(stages) and m.split(".")[-1] in late], new
    assert report["matplotlib"] == [], report["matplotlib"]
    assert report["real"] and report["toppras"] == [True, True]


def test_every_module_that_imports_toppra_imports_it_through_toppra_contact_toppra():
    """``_toppra`` keeps matplotlib out of a plan only if it is imported before toppra, wherever that is first."""
    importers, late = [], []
    for path in sorted((ROOT / "src" / "toppra_contact").rglob("*.py")):
        toppra, ours = [], []
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "toppra" for a in node.names):
                toppra.append(node.lineno)
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module.split(".")[0] == "toppra":
                toppra.append(node.lineno)
            elif isinstance(node, ast.ImportFrom) and node.level and "_toppra" in [node.module, *(a.name for a in node.names)]:
                ours.append(node.lineno)
        if toppra and path.name != "_toppra.py":
            importers.append(path.name)
            if not ours or min(ours) > min(toppra):
                late.append(f"{path.relative_to(ROOT)}:{min(toppra)}")
    assert importers and not late, late


def _console_probe(*argv: str) -> dict:
    """Run ``cli.console()`` (the console script's function) in a fresh interpreter on ``argv``; report the
    collector's state and the heavy modules afterwards."""
    probe = (
        "import gc, json, sys\n"
        f"sys.argv = ['toppra-contact', *{list(argv)!r}]\n"
        "from toppra_contact import cli\n"
        "try:\n    status = cli.console()\nexcept SystemExit as exc:\n    status = exc.code\n"
        f"print(json.dumps({{'status': status, 'enabled': gc.isenabled(), 'frozen': gc.get_freeze_count(), "
        f"'heavy': [m for m in {HEAVY!r} if m in sys.modules]}}), file=sys.stderr)"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT)
    return json.loads(res.stderr.strip().splitlines()[-1])


def test_the_console_script_is_console():
    """pyproject.toml's script is cli.console, which python -m toppra_contact.cli runs too."""
    scripts = {e.name: e.value for e in metadata.entry_points(group="console_scripts")}
    assert scripts["toppra-contact"] == "toppra_contact.cli:console"
    assert "sys.exit(console())" in (ROOT / "src" / "toppra_contact" / "cli.py").read_text()


def test_a_planning_command_imports_with_the_collector_off_then_runs_with_it_on():
    """docs/performance.md: plan's dependencies are imported with the cyclic collector off and then frozen
    out of its sight; the command runs with it on, and plans as main does."""
    report = _console_probe("plan", "robots/sigma/case2.toml", "--gridpoints", "100", "--json")
    assert report["status"] == 0 and report["enabled"] is True and report["frozen"] > 10000
    assert {"numpy", "toppra", "pinocchio"} <= set(report["heavy"])


@pytest.mark.parametrize("argv", [("--help",), ("plan", "--help"), ("--version",)], ids=["help", "plan help", "version"])
def test_help_and_version_leave_the_collector_and_the_numerics_alone(argv):
    report = _console_probe(*argv)
    assert report["status"] == 0 and report["enabled"] is True and report["frozen"] == 0
    assert report["heavy"] == []
