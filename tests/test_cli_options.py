"""The command line's options as parsed (plan, check, the top level, verify's model errors and
tolerances, the output options plan and verify share): types, ranges, defaults, help and metavars
as docs/usage.md states them.

Written for the mutants of ``cli._parser``, ``_plan_parser``, ``_check_parser``, ``_output_options``,
``_model_error_options``, ``_tolerance_options`` and the value types ``_positive_int``,
``_non_negative``, ``_positive``, ``_gains``, ``_finite`` (and run's ``_fraction``) (docs/development.md, "Mutation testing"):
no plan is made here, only the parser runs (``tests/test_verify_options.py`` does the same for
verify's own options and its controller).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from toppra_contact import cli

#: docs/usage.md's synopsis: each option's metavar as printed there (plan's, and verify's model errors
#: and tolerances, which tests/test_verify_options.py leaves out).
PLAN_METAVARS = {"--gridpoints": "N", "--out": "FILE", "--export": "FILE", "--rate": "HZ", "--plot": "DIR", "--animate": "FILE"}
VERIFY_METAVARS = {
    "--payload": "KG", "--mass-scale": "K", "--approach-error": "M", "--tilt": "RAD", "--friction": "MU", "--jobs": "N",
    "--max-deviation": "M", "--max-force-error": "R", "--max-penetration": "M", "--max-touchdown-speed": "V",
    "--plot": "DIR", "--animate": "FILE",
}


def _commands(parser: argparse.ArgumentParser | None = None) -> argparse._SubParsersAction:
    parser = cli._parser() if parser is None else parser
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def _sub(name: str) -> argparse.ArgumentParser:
    return _commands().choices[name]


def _actions(name: str) -> dict[str, argparse.Action]:
    return {a.option_strings[0] if a.option_strings else a.dest: a for a in _sub(name)._actions}


def _parse(*argv: str) -> argparse.Namespace:
    return cli._parser().parse_args(list(argv))


def _usage_error(*argv: str) -> str:
    with pytest.raises(cli.UsageError) as error:
        _parse(*argv)
    return str(error.value)


# the top level


def test_the_top_parser_names_the_program_and_needs_a_command() -> None:
    """``toppra-contact`` alone is a usage error naming the missing COMMAND and where help is (exit 2 in main)."""
    parser = cli._parser()
    assert parser.prog == "toppra-contact" and isinstance(parser, cli._Parser)
    assert parser.description == cli.DESCRIPTION and parser.epilog == cli.TOP_EPILOG
    assert parser.formatter_class is argparse.RawDescriptionHelpFormatter
    assert _usage_error() == "the following arguments are required: COMMAND (see toppra-contact --help)"
    assert "invalid choice: 'plot'" in _usage_error("plot")


def test_every_command_is_listed_with_its_parser_class_and_its_own_prog() -> None:
    """plan, verify, check, batch, sweep and run (docs/usage.md); each refuses a bad line as a usage error
    naming its own --help."""
    commands = _commands()
    assert (commands.dest, commands.required, commands.metavar) == ("command", True, "COMMAND")
    assert set(commands.choices) == {"plan", "verify", "check", "batch", "sweep", "run"}
    for name, sub in commands.choices.items():
        assert isinstance(sub, cli._Parser), name
        assert sub.prog == f"toppra-contact {name}"
        assert sub.formatter_class is argparse.RawDescriptionHelpFormatter, name
    groups = [g.title for g in cli._parser()._action_groups]
    assert "commands" in groups
    assert _usage_error("plan") == (
        "the following arguments are required: task (see toppra-contact plan --help)")
    assert _usage_error("check", "traj.csv") == (
        "one of the arguments --task --limits is required (see toppra-contact check --help)")
    helps = {c.dest: c.help for c in commands._choices_actions}
    assert helps["plan"] == "plan a contour-following task"
    assert helps["check"] == "check a trajectory file against a robot's limits, as its controller would"


def test_the_version_option_takes_no_value_and_leaves_no_attribute() -> None:
    version = next(a for a in cli._parser()._actions if a.option_strings == ["--version"])
    assert isinstance(version, cli._Version)
    assert version.nargs == 0 and version.default is argparse.SUPPRESS
    assert version.help == "print the version and exit"
    assert not hasattr(_parse("plan", "t.toml"), "version")


# plan


def test_plan_defaults_as_parsed() -> None:
    """docs/usage.md, plan: no option given: the task's or the default gridpoints (None here), text output,
    no files, the export rate left to the default (1000 Hz, applied when --export is given), rest at kinks."""
    args = _parse("plan", "robots/sigma/case1.toml")
    assert args.command == "plan"
    assert args.task == Path("robots/sigma/case1.toml") and isinstance(args.task, Path)
    assert (args.gridpoints, args.out, args.export, args.rate, args.plot, args.animate) == (None,) * 6
    assert (args.json, args.export_failed, args.no_rest) == (False, False, False)


def test_plan_option_types() -> None:
    args = _parse("plan", "t.toml", "--gridpoints", "300", "--json", "--out", "s.npz", "--export", "e.csv",
                  "--rate", "250", "--export-failed", "--plot", "figs", "--animate", "a.html", "--no-rest")
    assert args.gridpoints == 300 and type(args.gridpoints) is int
    assert args.rate == 250.0 and type(args.rate) is float
    assert (args.out, args.export, args.plot, args.animate) == (Path("s.npz"), Path("e.csv"), Path("figs"), Path("a.html"))
    assert all(isinstance(p, Path) for p in (args.out, args.export, args.plot, args.animate))
    assert args.json and args.export_failed and args.no_rest


@pytest.mark.parametrize("option", ["--json", "--export-failed", "--no-rest"])
def test_plans_flags_take_no_value(option: str) -> None:
    assert "unrecognized arguments: x" in _usage_error("plan", "t.toml", option, "x")


def test_plan_help_states_its_metavars_and_the_rate_default() -> None:
    """docs/usage.md: ``--export FILE [--rate HZ]``, "The default rate is 1000 Hz"; every option has a help line."""
    plan = _sub("plan")
    assert plan.description.startswith("Plan the task's motion with TOPP-RA")
    assert plan.epilog == cli.PLAN_EPILOG
    actions = _actions("plan")
    for key, action in actions.items():
        assert action.help, key
    assert {key: actions[key].metavar for key in PLAN_METAVARS} == PLAN_METAVARS
    assert "(default 1000)" in actions["--rate"].help
    assert actions["--gridpoints"].help == cli.GRIDPOINTS_HELP and "2000" in cli.GRIDPOINTS_HELP
    assert actions["task"].help == "task file (TOML)"


# plan and verify: the output options


@pytest.mark.parametrize("command", ["plan", "verify"])
def test_the_output_options_are_alike_for_plan_and_verify(command: str) -> None:
    """--plot DIR, --animate FILE (paths), --no-rest (a flag, rest at kinks by default)."""
    assert (lambda a: (a.plot, a.animate, a.no_rest))(_parse(command, "t.toml")) == (None, None, False)
    args = _parse(command, "t.toml", "--plot", "d", "--animate", "p.html", "--no-rest")
    assert (args.plot, args.animate, args.no_rest) == (Path("d"), Path("p.html"), True)
    assert isinstance(args.plot, Path) and isinstance(args.animate, Path)
    actions = _actions(command)
    assert (actions["--plot"].metavar, actions["--animate"].metavar) == ("DIR", "FILE")
    assert actions["--plot"].help.startswith("write the plan's figures (PNG) into DIR")
    assert "HTML page" in actions["--animate"].help and "kink" in actions["--no-rest"].help
    # docs/usage.md: with verify both draw the rigid engine's run only (--engine mujoco: the plan alone)
    assert all("(verify: the rigid engine's " in actions[option].help for option in ("--plot", "--animate"))
    assert "unrecognized arguments: x" in _usage_error(command, "t.toml", "--no-rest", "x")


# check


def test_check_takes_a_trajectory_and_either_a_task_or_a_preset() -> None:
    """docs/usage.md: ``check TRAJ (--task TASK.toml | --limits PRESET) [--json]``: one of the two, not both."""
    args = _parse("check", "traj.csv", "--task", "t.toml")
    assert (args.command, args.trajectory, args.task, args.limits, args.json) == (
        "check", Path("traj.csv"), Path("t.toml"), None, False)
    assert isinstance(args.trajectory, Path) and isinstance(args.task, Path)
    args = _parse("check", "traj.csv", "--limits", "franka_panda", "--json")
    assert (args.task, args.limits, args.json) == (None, "franka_panda", True)
    assert _usage_error("check", "traj.csv", "--task", "t.toml", "--limits", "franka_panda") == (
        "argument --limits: not allowed with argument --task (see toppra-contact check --help)")
    check = _sub("check")
    assert check.description.startswith("Check a joint trajectory") and check.epilog == cli.CHECK_EPILOG
    actions = _actions("check")
    assert all(a.help for a in actions.values())
    assert (actions["--task"].metavar, actions["--limits"].metavar) == ("TASK", "PRESET")


# verify's model errors and tolerances


def test_verify_model_error_and_tolerance_defaults() -> None:
    """docs/usage.md and verification.md: none by default (the planned model), the tolerances left to
    verify's own (applied by the verdict), no robustness grid, the worker count left to one per core."""
    args = _parse("verify", "t.toml")
    assert (args.payload, args.mass_scale, args.approach_error, args.tilt) == (0.0, 1.0, 0.0, 0.0)
    assert args.friction is None and args.robustness is False and args.jobs is None
    assert (args.max_deviation, args.max_force_error, args.max_penetration, args.max_touchdown_speed) == (None,) * 4


def test_verify_model_error_and_tolerance_types() -> None:
    args = _parse("verify", "t.toml", "--payload", "0.5", "--mass-scale", "1.1", "--approach-error", "-0.001",
                  "--tilt", "0.02", "--friction", "0.3", "--robustness", "--jobs", "3", "--max-deviation", "0.002",
                  "--max-force-error", "0.05", "--max-penetration", "1e-3", "--max-touchdown-speed", "0.02")
    values = (args.payload, args.mass_scale, args.approach_error, args.tilt, args.friction, args.max_deviation,
              args.max_force_error, args.max_penetration, args.max_touchdown_speed)
    assert values == (0.5, 1.1, -0.001, 0.02, 0.3, 0.002, 0.05, 1e-3, 0.02)
    assert all(type(v) is float for v in values)
    assert args.robustness is True and args.jobs == 3 and type(args.jobs) is int


@pytest.mark.parametrize("option, value, says", [
    ("--payload", "-0.1", "must be a finite number >= 0"), ("--payload", "inf", "must be a finite number >= 0"),
    ("--mass-scale", "0", "must be a finite number > 0"), ("--mass-scale", "-1", "must be a finite number > 0"),
    ("--approach-error", "nan", "must be a finite number"), ("--tilt", "inf", "must be a finite number"),
    ("--friction", "-0.1", "must be a Coulomb coefficient in [0, 10]"),
    ("--friction", "50", "must be a Coulomb coefficient in [0, 10]"), ("--friction", "nan", "must be a Coulomb coefficient in [0, 10]"),
    ("--jobs", "0", "must be a positive integer"),
    ("--max-deviation", "0", "must be a finite number > 0"), ("--max-force-error", "-1", "must be a finite number > 0"),
    ("--max-penetration", "0", "must be a finite number > 0"), ("--max-touchdown-speed", "inf", "must be a finite number > 0"),
])
def test_verify_refuses_model_errors_and_tolerances_outside_their_ranges(option: str, value: str, says: str) -> None:
    assert _usage_error("verify", "t.toml", f"{option}={value}") == (
        f"argument {option}: {says}, got {value} (see toppra-contact verify --help)")


def test_verify_help_states_the_model_errors_and_the_tolerances_defaults() -> None:
    """The tolerances' defaults --help prints are verify's (docs/verification.md: 1e-3 m, 0.01, 1e-4 m, 0.01 m/s)
    and the robustness grid's criteria (analysis.robustness: 1e-3 m sideways, 0.05); the synopsis's metavars."""
    actions = _actions("verify")
    assert {key: actions[key].metavar for key in VERIFY_METAVARS} == VERIFY_METAVARS
    assert all(a.help for a in actions.values())
    assert "(default 0.001;" in actions["--max-deviation"].help and actions["--max-deviation"].help.endswith(" 0.001)")
    assert "(default 0.01;" in actions["--max-force-error"].help and actions["--max-force-error"].help.endswith(" 0.05)")
    assert "(default 0.0001)" in actions["--max-penetration"].help
    assert "(default 0.01)" in actions["--max-touchdown-speed"].help
    assert "payload 0.5 kg" in actions["--robustness"].help and "one per core" in actions["--jobs"].help
    groups = {g.title for g in _sub("verify")._action_groups}
    assert "model error (none by default: the planned model)" in groups
    assert "tolerances (beyond any: exit status 3)" in groups


# the value types, one by one


@pytest.mark.parametrize("text, value", [("1", 1), ("7", 7), ("+2", 2)])
def test_a_positive_int_is_an_int_of_at_least_1(text: str, value: int) -> None:
    assert cli._positive_int(text) == value and type(cli._positive_int(text)) is int


@pytest.mark.parametrize("text", ["0", "-1", "-30"])
def test_a_positive_int_refuses_0_and_below_and_says_what_it_got(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._positive_int(text)
    assert str(error.value) == f"must be a positive integer, got {text}"


@pytest.mark.parametrize("text", ["1.5", "two", "", "1e3"])
def test_a_positive_int_refuses_what_is_not_an_integer_and_says_what_it_expects(text: str) -> None:
    """As a usage error of its own: a ValueError would have argparse print the function's name."""
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._positive_int(text)
    assert str(error.value) == f"must be a positive integer, got {text}"


@pytest.mark.parametrize("text, value", [("0", 0.0), ("-0", 0.0), ("1e-300", 1e-300), ("2.5", 2.5), ("1e308", 1e308)])
def test_a_non_negative_number_is_finite_and_at_least_0(text: str, value: float) -> None:
    assert cli._non_negative(text) == value and type(cli._non_negative(text)) is float


@pytest.mark.parametrize("text", ["-1e-300", "-1", "inf", "nan", "-inf", "1e309"])
def test_a_non_negative_number_refuses_negatives_and_non_finite_ones(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._non_negative(text)
    assert str(error.value) == f"must be a finite number >= 0, got {text}"


@pytest.mark.parametrize("text, value", [("1e-300", 1e-300), ("0.5", 0.5), ("1", 1.0), ("1e308", 1e308)])
def test_a_positive_number_is_finite_and_above_0(text: str, value: float) -> None:
    assert cli._positive(text) == value and type(cli._positive(text)) is float


@pytest.mark.parametrize("text", ["0", "-0", "-1e-300", "inf", "nan", "-inf"])
def test_a_positive_number_refuses_0_negatives_and_non_finite_ones(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._positive(text)
    assert str(error.value) == f"must be a finite number > 0, got {text}"


@pytest.mark.parametrize("text, value", [("100", (100.0,)), ("100,10", (100.0, 10.0)), ("0,0", (0.0, 0.0)),
                                         ("0", (0.0,)), ("1e308, 2", (1e308, 2.0))])
def test_gains_are_one_or_two_finite_numbers_at_least_0(text: str, value: tuple) -> None:
    gains = cli._gains(text)
    assert gains == value and type(gains) is tuple and all(type(g) is float for g in gains)


@pytest.mark.parametrize("text", ["1,2,3", "-1", "1,-2", "-1,2", "1,inf", "inf,1", "nan", "1,nan", "-1e-300"])
def test_gains_refuse_three_values_negatives_and_non_finite_ones(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._gains(text)
    assert str(error.value) == f"must be one or two finite numbers >= 0, comma-separated, got {text}"


@pytest.mark.parametrize("text", ["", "1;2", "1,,2", "abc", "1,abc"])
def test_gains_refuse_what_are_not_numbers_and_say_what_they_expect(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._gains(text)
    assert str(error.value) == f"must be one or two finite numbers >= 0, comma-separated, got {text}"


@pytest.mark.parametrize("kind, expected", [
    (cli._non_negative, "a finite number >= 0"), (cli._positive, "a finite number > 0"), (cli._finite, "a finite number"),
])
@pytest.mark.parametrize("text", ["abc", "", "1,2", "0x10"])
def test_the_number_types_refuse_what_is_not_a_number_and_say_what_they_expect(kind, expected: str, text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        kind(text)
    assert str(error.value) == f"must be {expected}, got {text}"


@pytest.mark.parametrize("argv, says", [
    (["verify", "t.toml", "--kp", "abc"], "argument --kp: must be a finite number >= 0, got abc"),
    (["verify", "t.toml", "--baumgarte", "fast"], "argument --baumgarte: must be a finite number >= 0, got fast"),
    (["verify", "t.toml", "--stiffness", "abc"],
     "argument --stiffness: must be one or two finite numbers >= 0, comma-separated, got abc"),
    (["verify", "t.toml", "--substeps", "1.5"], "argument --substeps: must be a positive integer, got 1.5"),
    (["verify", "t.toml", "--jobs", "two"], "argument --jobs: must be a positive integer, got two"),
    (["verify", "t.toml", "--approach-error", "1mm"], "argument --approach-error: must be a finite number, got 1mm"),
    (["verify", "t.toml", "--mass-scale", "x"], "argument --mass-scale: must be a finite number > 0, got x"),
    (["run", "t.toml", "--speed", "half"], "argument --speed: must be a number in (0, 1], got half"),
    (["run", "t.toml", "--start-speed", "slow"], "argument --start-speed: must be a number in (0, 1], got slow"),
])
def test_a_value_that_is_not_a_number_says_what_is_expected_not_the_functions_name(argv: list[str], says: str) -> None:
    """argparse prints ``invalid <type.__name__> value`` for a ValueError: ``invalid _non_negative value: 'abc'``
    named the parser's function. Each type says what it expects instead, as for a number out of range."""
    command = argv[0]
    message = _usage_error(*argv)
    assert message == f"{says} (see toppra-contact {command} --help)" and "invalid" not in message


GRIDPOINTS_SAYS = "must be a whole number of gridpoints, 10 to 50000, got"


@pytest.mark.parametrize("argv, says", [
    *[([command, "t.toml", "--gridpoints", text], f"argument --gridpoints: {GRIDPOINTS_SAYS} {text}")
      for command in ("plan", "verify", "run", "batch", "sweep") for text in ("abc", "1.5", "1e3")],
    (["batch", "t.toml", "--jobs", "two"],
     "argument --jobs: must be a whole number of worker processes (0: plan in this process), got two"),
    (["sweep", "t.toml", "--jobs", "0.5"],
     "argument --jobs: must be a whole number of worker processes (0: plan in this process), got 0.5"),
    *[([command, "t.toml", "--rate", text], f"argument --rate: must be a rate in Hz, a finite number, got {text}")
      for command in ("plan", "batch", "sweep") for text in ("fast", "nan", "inf", "1e999")],
])
def test_every_commands_whole_numbers_and_rates_say_what_they_take(argv: list[str], says: str) -> None:
    """They were argparse's plain int and float: ``invalid int value: 'abc'``, and a rate of nan or inf passed on
    (refused later as out of range, or not at all: batch's NaN rate went to every task). run and sweep need
    their other required arguments for the parser to reach the option: given here."""
    command = argv[0]
    extra = {"run": ["--franka", "sim"], "sweep": ["--set", "a.b=1"]}.get(command, [])
    message = _usage_error(*argv, *extra)
    assert message == f"{says} (see toppra-contact {command} --help)" and "invalid" not in message


@pytest.mark.parametrize("argv, key, value", [
    (["plan", "t.toml", "--gridpoints", "300"], "gridpoints", 300), (["batch", "t.toml", "--jobs", "0"], "jobs", 0),
    (["batch", "t.toml", "--jobs", "-1"], "jobs", -1),  # below 0: batch's own BatchError, naming it
    (["plan", "t.toml", "--rate", "0"], "rate", 0.0),  # out of the export's range: its ExportError, as from Python
    (["sweep", "t.toml", "--set", "a.b=1", "--rate", "250.5"], "rate", 250.5),
])
def test_the_converters_leave_the_ranges_to_the_checks_that_python_shares(argv: list[str], key: str, value) -> None:
    parsed = getattr(_parse(*argv), key)
    assert parsed == value and type(parsed) is type(value)


def test_the_gridpoints_range_the_converter_names_is_the_tasks() -> None:
    from toppra_contact.options import GRIDPOINTS
    from toppra_contact.task import MAX_GRIDPOINTS, MIN_GRIDPOINTS

    assert GRIDPOINTS == (MIN_GRIDPOINTS, MAX_GRIDPOINTS)


@pytest.mark.parametrize("text, value", [("0", 0.0), ("0.3", 0.3), ("10", 10.0)])
def test_a_friction_is_a_coulomb_coefficient_up_to_a_tasks_largest(text: str, value: float) -> None:
    assert cli._friction(text) == value and type(cli._friction(text)) is float


@pytest.mark.parametrize("text", ["-0.1", "10.001", "50", "inf", "nan", "mu"])
def test_a_friction_beyond_a_tasks_range_is_refused_before_any_simulation(text: str) -> None:
    """docs/errors.md: a task's friction outside [0, 10] is a TaskError; --friction keeps the same range (at 50 the
    4-step RK4 run on SIGMA's case 1 overflowed, and read as Painleve's paradox with a NaN)."""
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._friction(text)
    assert str(error.value) == f"must be a Coulomb coefficient in [0, 10], got {text}"


@pytest.mark.parametrize("text, value", [("0", 0.0), ("-0.5", -0.5), ("1e308", 1e308), ("-1e308", -1e308)])
def test_a_finite_number_is_any_sign(text: str, value: float) -> None:
    assert cli._finite(text) == value and type(cli._finite(text)) is float


@pytest.mark.parametrize("text", ["inf", "-inf", "nan", "1e309"])
def test_a_finite_number_refuses_infinities_and_nan(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        cli._finite(text)
    assert str(error.value) == f"must be a finite number, got {text}"


# docs/usage.md's synopsis, every command


def _synopsis() -> list[tuple[str, str, str]]:
    """(command, option, what follows it) for each ``--option VALUE`` in docs/usage.md's synopsis block."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "usage.md").read_text(encoding="utf-8")
    block = text.split("## Command line", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    found, command = [], None
    for line in block.splitlines():
        words = line.split()
        if words and words[0] == "toppra-contact":
            command = words[1]
        for match in re.finditer(r"(--[a-z][a-z-]*) (?=[A-Z])", line):  # an option printed with a value
            found.append((command, match.group(1), line[match.end():]))
    return found


def test_every_value_the_synopsis_prints_is_the_options_metavar() -> None:
    """docs/usage.md prints each option's value as ``--help`` does: the parser's metavar (not left to argparse,
    which would print the destination's name, e.g. BAUMGARTE for OMEGA); the docs may name the file kinds
    after it (``--out FILE.npz|FILE.csv`` for FILE)."""
    synopsis = _synopsis()
    assert len({command for command, _, _ in synopsis}) >= 6 and len(synopsis) >= 40  # the block was found whole
    for command, option, printed in synopsis:
        actions = {name: action for action in _sub(command)._actions for name in action.option_strings}
        metavar = actions[option].metavar
        assert isinstance(metavar, str) and printed.startswith(metavar), (command, option, metavar, printed)
