"""``cli.main`` around the commands: which command runs, and how a usage error, bad input, an
unwritable file, a closed stdout and a Ctrl-C are answered (docs/usage.md, docs/errors.md), and
``--version``.

Written for the mutants of ``cli.main``, ``_error``, ``_ended``, ``_wants_json``, ``_Parser.error``,
``_Version`` and ``version`` (docs/development.md, "Mutation testing"). The commands themselves
are stubbed: what is tested is ``main``'s handling, in this process and without a plan.
"""

from __future__ import annotations

import io
import json
import os
import signal
import sys
import tempfile
from importlib import metadata

import pytest

from toppra_contact import cli
from toppra_contact.exceptions import DynamicsError, TaskError


@pytest.fixture
def sigint():
    """A Ctrl-C's answer sets a SIGINT handler (a second Ctrl-C exits at once): put Python's back."""
    saved = signal.getsignal(signal.SIGINT)
    yield
    signal.signal(signal.SIGINT, saved)


def _stub(monkeypatch, name: str, outcome) -> list:
    """Replace ``cli.NAME`` (a command) by one that records its arguments and returns or raises ``outcome``."""
    calls = []

    def command(args):
        calls.append(args)
        if isinstance(outcome, BaseException):
            raise outcome
        return outcome

    monkeypatch.setattr(cli, name, command)
    return calls


# which command runs


def test_each_command_runs_its_own_function_with_the_parsed_line(monkeypatch) -> None:
    plans, verifies, checks = _stub(monkeypatch, "_plan", 0), _stub(monkeypatch, "_verify", 3), _stub(monkeypatch, "_check", 7)
    assert cli.main(["plan", "a.toml", "--gridpoints", "50"]) == 0
    assert cli.main(["verify", "b.toml"]) == 3
    assert cli.main(["check", "c.csv", "--limits", "franka_panda"]) == 7
    assert [(a.command, str(a.task), a.gridpoints) for a in plans] == [("plan", "a.toml", 50)]
    assert [(a.command, str(a.task)) for a in verifies] == [("verify", "b.toml")]
    assert [(a.command, str(a.trajectory), a.limits) for a in checks] == [("check", "c.csv", "franka_panda")]


def test_batch_sweep_and_run_are_handed_to_their_stages(monkeypatch) -> None:
    from toppra_contact.batch import command as batch
    from toppra_contact.drivers import command as drivers

    seen = []
    monkeypatch.setattr(batch, "run", lambda args: seen.append(("batch", args.command)) or 3)
    monkeypatch.setattr(drivers, "run", lambda args: seen.append(("drivers", args.command)) or 4)
    for name in ("_plan", "_verify", "_check"):
        _stub(monkeypatch, name, AssertionError(f"{name} called"))
    assert cli.main(["batch", "a.toml", "b.toml"]) == 3
    assert cli.main(["sweep", "a.toml", "--set", "contact.normal_force=1,2"]) == 3
    assert cli.main(["run", "a.toml", "--franka", "sim"]) == 4
    assert seen == [("batch", "batch"), ("batch", "sweep"), ("drivers", "run")]


def test_main_reads_sys_argv_without_an_argument(monkeypatch) -> None:
    plans = _stub(monkeypatch, "_plan", 0)
    monkeypatch.setattr(sys, "argv", ["toppra-contact", "plan", "from_argv.toml"])
    assert cli.main() == 0
    assert [str(a.task) for a in plans] == ["from_argv.toml"]


class _Exited(Exception):
    """``os._exit`` stubbed: the process would have ended here with this status."""


def _no_exit(monkeypatch) -> list:
    exits = []

    def exit_now(status):
        exits.append(status)
        raise _Exited(status)

    monkeypatch.setattr(os, "_exit", exit_now)
    return exits


def test_a_cluster_batch_stopped_by_ctrl_c_ends_its_own_process_at_once(monkeypatch) -> None:
    """docs/usage.md: status 130 after a Ctrl-C; a batch on a Dask cluster then skips the interpreter's teardown
    (os._exit), but only in a process of its own (the console script: ``main()`` without argv)."""
    from toppra_contact.batch import command as batch

    exits = _no_exit(monkeypatch)
    monkeypatch.setattr(batch, "run", lambda args: 130)
    line = ["batch", "a.toml", "--cluster", "tcp://scheduler:8786"]
    assert cli.main(line) == 130 and exits == []  # called with argv: not its own process
    monkeypatch.setattr(sys, "argv", ["toppra-contact", *line])
    with pytest.raises(_Exited):
        cli.main()
    assert exits == [130]
    monkeypatch.setattr(sys, "argv", ["toppra-contact", "batch", "a.toml"])  # no cluster: the usual teardown
    assert cli.main() == 130 and exits == [130]


def test_ended_exits_at_once_only_after_a_ctrl_c_and_when_asked(monkeypatch, capsys) -> None:
    exits = _no_exit(monkeypatch)
    assert cli._ended(130, False) == 130
    assert cli._ended(3, True) == 3 and cli._ended(0, True) == 0
    assert exits == []
    print("written before", end="")
    with pytest.raises(_Exited):
        cli._ended(130, True)
    assert exits == [130]
    assert capsys.readouterr().out == "written before"


# usage errors: argparse's, answered as bad input


def test_a_usage_error_is_one_line_on_stderr_and_status_2(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["plan", "t.toml", "--gridpoints", "many"])
    assert exc.value.code == 2 and exc.value.__cause__ is None and exc.value.__suppress_context__
    out, err = capsys.readouterr()
    assert out == ""
    assert err == ("toppra-contact: error: argument --gridpoints: must be a whole number of gridpoints, 10 to 50000, "
                   "got many (see toppra-contact plan --help)\n")


@pytest.mark.parametrize("json_option", ["--json", "--jso", "--j"])
def test_a_usage_error_with_json_also_prints_the_error_object(capsys, json_option: str) -> None:
    """docs/usage.md: with --json (argparse takes an unambiguous prefix of it), stdout gets
    {"error", "type", "status"} even for a line argparse refuses."""
    with pytest.raises(SystemExit) as exc:
        cli.main(["plan", "t.toml", json_option, "--bogus"])
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    message = "unrecognized arguments: --bogus (see toppra-contact --help)"
    assert err == f"toppra-contact: error: {message}\n"
    assert json.loads(out) == {"error": message, "type": "UsageError", "status": 2}


@pytest.mark.parametrize("argv, wanted", [
    (["plan", "t.toml", "--json"], True), (["--json"], True), (["plan", "--js"], True), (["plan", "--j"], True),
    (["plan", "t.toml"], False), (["plan", "-j"], False), (["plan", "-"], False), (["plan", "--jsonx"], False),
    (["plan", "--export", "x"], False), (["plan", "--", "--json"], False), (["plan", "--json", "--", "x"], True),
    (["plan", "--", "x", "--", "--json"], False), ([], False),
])
def test_wants_json_reads_the_options_before_a_double_dash(argv: list, wanted: bool) -> None:
    assert cli._wants_json(argv) is wanted
    assert cli._wants_json(tuple(argv)) is wanted


def test_parser_error_raises_a_usage_error_naming_its_help() -> None:
    parser = cli._Parser(prog="toppra-contact demo")
    with pytest.raises(cli.UsageError) as error:
        parser.error("argument --x: bad")
    assert str(error.value) == "argument --x: bad (see toppra-contact demo --help)"


# bad input from a command: one line, the task named, --json's object


def test_error_prints_one_line_and_with_json_the_object(capsys) -> None:
    assert cli._error("line one\n   and   two ", TaskError("x"), False) == 2
    assert capsys.readouterr() == ("", "toppra-contact: error: line one and two\n")
    assert cli._error("a  b", DynamicsError("y"), True) == 2
    out, err = capsys.readouterr()
    assert err == "toppra-contact: error: a b\n"
    assert out == '{"error": "a b", "type": "DynamicsError", "status": 2}\n'


def test_bad_input_names_the_task_once(monkeypatch, capsys) -> None:
    """docs/errors.md: every error line names the file it is about; a message that names it already is kept."""
    _stub(monkeypatch, "_plan", DynamicsError("the torque limits\n  cannot hold the path"))
    assert cli.main(["plan", "t.toml"]) == 2
    assert capsys.readouterr() == ("", "toppra-contact: error: t.toml: the torque limits cannot hold the path\n")
    _stub(monkeypatch, "_plan", TaskError("t.toml: [contact] normal_force: must be >= 0"))
    assert cli.main(["plan", "t.toml", "--json"]) == 2
    out, err = capsys.readouterr()
    assert err == "toppra-contact: error: t.toml: [contact] normal_force: must be >= 0\n"
    assert json.loads(out) == {"error": "t.toml: [contact] normal_force: must be >= 0", "type": "TaskError", "status": 2}
    _stub(monkeypatch, "_verify", TaskError("no contact"))
    assert cli.main(["verify", "v.toml"]) == 2
    assert capsys.readouterr().err == "toppra-contact: error: v.toml: no contact\n"


def test_checks_errors_name_the_trajectory_unless_they_name_the_task(monkeypatch, capsys) -> None:
    _stub(monkeypatch, "_check", TaskError("not at a uniform rate"))
    assert cli.main(["check", "traj.csv", "--task", "t.toml"]) == 2
    assert capsys.readouterr().err == "toppra-contact: error: traj.csv: not at a uniform rate\n"
    _stub(monkeypatch, "_check", TaskError("t.toml: [limits] preset: unknown"))
    assert cli.main(["check", "traj.csv", "--task", "t.toml"]) == 2
    assert capsys.readouterr().err == "toppra-contact: error: t.toml: [limits] preset: unknown\n"
    _stub(monkeypatch, "_check", TaskError("traj.csv: no q columns"))
    assert cli.main(["check", "traj.csv", "--limits", "franka_panda", "--json"]) == 2
    out, err = capsys.readouterr()
    assert err == "toppra-contact: error: traj.csv: no q columns\n" and json.loads(out)["type"] == "TaskError"


def test_a_file_that_cannot_be_written_is_bad_input_naming_it(monkeypatch, capsys) -> None:
    _stub(monkeypatch, "_plan", PermissionError(13, "Permission denied", "/ro/out.npz"))
    assert cli.main(["plan", "t.toml", "--json"]) == 2
    out, err = capsys.readouterr()
    message = ("t.toml: cannot write /ro/out.npz: Permission denied; give a writable --out file, --plot directory, "
               "--animate file or --export file")
    assert err == f"toppra-contact: error: {message}\n"
    assert json.loads(out) == {"error": message, "type": "PermissionError", "status": 2}


def test_a_bug_is_not_answered_as_bad_input(monkeypatch) -> None:
    """docs/usage.md: "only a bug gives a traceback": an error that is neither the package's nor an OSError escapes."""
    _stub(monkeypatch, "_plan", ZeroDivisionError("a bug"))
    with pytest.raises(ZeroDivisionError):
        cli.main(["plan", "t.toml"])


def test_ctrl_c_is_one_line_and_status_130(monkeypatch, capsys, sigint) -> None:
    """docs/usage.md: "130 interrupted (Ctrl-C): one line; no file is left half-written"."""
    _stub(monkeypatch, "_plan", KeyboardInterrupt())
    assert cli.main(["plan", "t.toml"]) == 130
    assert capsys.readouterr() == (
        "", "toppra-contact: interrupted: t.toml: stopped before it finished; no file is left half-written\n")
    _stub(monkeypatch, "_check", KeyboardInterrupt())
    assert cli.main(["check", "traj.csv", "--task", "t.toml"]) == 130  # names the task given (check's --task)
    assert capsys.readouterr().err == (
        "toppra-contact: interrupted: t.toml: stopped before it finished; no file is left half-written\n")


def test_a_closed_stdout_is_status_141_with_no_error_line(monkeypatch) -> None:
    """docs/usage.md: a reader that closes stdout early gives status 141 and no error line; stdout is then
    pointed at os.devnull, so that what is written after (the interpreter's last flush) goes nowhere."""
    def plan(args):
        print("summary", flush=True)
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(cli, "_plan", plan)
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        saved = os.dup(1), os.dup(2), sys.stdout, sys.stderr
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        sys.stdout = io.TextIOWrapper(open(1, "wb", buffering=0, closefd=False), encoding="utf-8", write_through=True)
        sys.stderr = io.TextIOWrapper(open(2, "wb", buffering=0, closefd=False), encoding="utf-8", write_through=True)
        try:
            status = cli.main(["plan", "t.toml"])
            os.write(1, b" after")
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sys.stdout, sys.stderr = saved[2], saved[3]
        out.seek(0)
        err.seek(0)
        written, errors = out.read(), err.read()
    assert status == 141 == cli.EXIT_PIPE
    assert written == b"summary\n" and errors == b""


# --version


def test_version_prints_the_program_and_its_version_and_exits_0(monkeypatch, capsys) -> None:
    monkeypatch.setattr(metadata, "version", lambda name: {"toppra-contact": "9.8.7"}[name])
    assert cli.version() == "9.8.7"
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code in (0, None)
    assert capsys.readouterr() == ("toppra-contact 9.8.7\n", "")
    with pytest.raises(SystemExit):
        cli.main(["--version", "plan", "t.toml"])  # answered at once, the rest not read
    assert capsys.readouterr().out == "toppra-contact 9.8.7\n"


def test_version_without_metadata_says_how_to_install(monkeypatch) -> None:
    def not_installed(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", not_installed)
    assert cli.version() == "unknown (not installed: run pip install -e . in the repository)"


def test_the_installed_version_is_the_distributions() -> None:
    try:
        installed = metadata.version("toppra-contact")
    except metadata.PackageNotFoundError:
        pytest.skip("toppra-contact is not installed in this environment")
    assert cli.version() == installed
