"""verify's options as parsed: the types, choices, defaults and help that docs/usage.md states.

Written for the mutants of ``cli._verify_parser`` and ``cli._controller_options`` that survived the
mutation-testing subset (docs/development.md, "Score"): no plan is made here, only the parser runs.
"""

from __future__ import annotations

import argparse

from types import SimpleNamespace

import pytest

from toppra_contact import cli
from toppra_contact.analysis.controller import JointPD
from toppra_contact.drivers.franka import DEFAULT_GAINS

#: docs/usage.md's verify synopsis: each option's metavar as printed there.
DOCUMENTED_METAVARS = {
    "--gridpoints": "N", "--substeps": "M", "--baumgarte": "OMEGA", "--controller": "{pd,impedance,force}", "--kp": "KP", "--kd": "KD",
    "--stiffness": "KT[,KR]", "--damping": "DT[,DR]", "--force-kp": "KP", "--force-ki": "KI", "--force-noise": "N",
    "--force-lag": "S",
}


def _verify_parser() -> argparse.ArgumentParser:
    """The ``verify`` subcommand's parser, as ``main`` builds it."""
    commands = next(a for a in cli._parser()._actions if isinstance(a, argparse._SubParsersAction))
    return commands.choices["verify"]


def _parse(*options: str) -> argparse.Namespace:
    return cli._parser().parse_args(["verify", "task.toml", *options])


def test_verify_defaults_as_parsed() -> None:
    """docs/usage.md, verify: rigid engine, 4 RK4 steps per interval, Baumgarte 5 1/s, no PD gains given."""
    args = _parse()
    assert (args.engine, args.substeps, args.baumgarte, args.kp, args.kd) == ("rigid", 4, 5.0, None, None)
    assert args.controller is None and args.stiffness is None and args.damping is None


@pytest.mark.parametrize("preset_name", ["franka_panda", "franka_fr3"])
def test_verify_runs_a_franka_task_under_the_arms_joint_impedance(preset_name: str) -> None:
    """docs/usage.md, verify: with no controller option, a task whose preset gives a joint impedance is
    simulated under it, per joint: libfranka's joint impedance example, 600, 600, 600, 600, 250, 150, 50 N m/rad
    and 50, 50, 50, 50, 30, 25, 15 N m s/rad (presets.toml, sources: gains), the gains `run` streams with."""
    task = SimpleNamespace(preset=preset_name)
    controller = cli._controller(_parse(), None, task)
    assert isinstance(controller, JointPD)
    assert controller.kp == (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
    assert controller.kd == (50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0)
    assert (controller.kp, controller.kd) == (DEFAULT_GAINS[preset_name].stiffness, DEFAULT_GAINS[preset_name].damping)
    # --kp 0 --kd 0: the plan's torques alone; one gain given: that PD, the other 0
    assert cli._controller(_parse("--kp", "0", "--kd", "0"), None, task) == JointPD(0.0, 0.0)
    assert cli._controller(_parse("--kd", "3"), None, task) == JointPD(0.0, 3.0)


@pytest.mark.parametrize("preset_name", [None, "universal_robots_ur5"])
def test_verify_feeds_forward_where_the_task_names_no_arm_impedance(preset_name) -> None:
    """No preset, or one without gains (the UR5's: Universal Robots publishes none): feed-forward, as before."""
    assert cli._controller(_parse(), None, SimpleNamespace(preset=preset_name)) == JointPD(0.0, 0.0)
    assert cli._controller(_parse(), None, None) == JointPD(0.0, 0.0)


def test_verify_option_types() -> None:
    """Numbers are numbers, the impedance's gains one or two floats (docs/usage.md: KT[,KR], DT[,DR])."""
    args = _parse("--substeps", "8", "--baumgarte", "0", "--kp", "2", "--kd", "0.5", "--stiffness", "100,10",
                  "--damping", "20", "--force-kp", "3", "--force-ki", "50", "--force-noise", "0.1",
                  "--force-lag", "0.01", "--controller", "force", "--engine", "mujoco")
    assert args.substeps == 8 and type(args.substeps) is int
    values = (args.baumgarte, args.kp, args.kd, args.force_kp, args.force_ki, args.force_noise, args.force_lag)
    assert values == (0.0, 2.0, 0.5, 3.0, 50.0, 0.1, 0.01) and all(type(v) is float for v in values)
    assert args.stiffness == (100.0, 10.0) and args.damping == (20.0,)
    assert (args.controller, args.engine) == ("force", "mujoco")


@pytest.mark.parametrize("option, value", [
    ("--substeps", "0"), ("--baumgarte", "-1"), ("--kp", "-1"), ("--kd", "-1"), ("--stiffness", "1,2,3"),
    ("--damping", "-1"), ("--force-kp", "-1"), ("--force-ki", "-1"), ("--force-noise", "-1"),
    ("--force-lag", "-1"), ("--engine", "ode"), ("--controller", "lqr"),
])
def test_verify_refuses_values_outside_the_documented_ranges(option: str, value: str) -> None:
    """Counts > 0, gains >= 0, engines rigid|mujoco and controllers pd|impedance|force (docs/usage.md): anything
    else is a usage error (``main`` turns it into exit 2)."""
    with pytest.raises(cli.UsageError):
        _parse(f"{option}={value}")


def test_verify_help_names_every_option() -> None:
    """``verify --help``: a description, the examples' epilog, a help line for every option, the synopsis's
    metavars; and ``toppra-contact --help`` lists verify with its one line."""
    verify = _verify_parser()
    assert verify.description.startswith("Plan the task, then simulate")
    assert verify.epilog == cli.VERIFY_EPILOG
    assert verify.formatter_class is argparse.RawDescriptionHelpFormatter
    for action in verify._actions:
        assert action.help, action.option_strings or action.dest
    metavars = {a.option_strings[0]: a.metavar for a in verify._actions if a.option_strings}
    assert {key: metavars[key] for key in DOCUMENTED_METAVARS} == DOCUMENTED_METAVARS
    commands = next(a for a in cli._parser()._actions if isinstance(a, argparse._SubParsersAction))
    line = next(c for c in commands._choices_actions if c.dest == "verify")
    assert line.help == "plan, then simulate the plan's torques on the constrained robot"
    groups = {g.title: g for g in verify._action_groups}
    assert any(title and "controller" in title for title in groups)


def test_verify_help_states_the_defaults() -> None:
    """The defaults --help prints are the ones used: 4 RK4 steps, Baumgarte 5 1/s (docs/usage.md), the force
    loop's FORCE_KP and FORCE_KI (analysis.force_control, docs/verification.md)."""
    from toppra_contact.analysis.force_control import FORCE_KI, FORCE_KP

    helps = {a.option_strings[0]: a.help for a in _verify_parser()._actions if a.option_strings}
    assert "(default 4)" in helps["--substeps"] and "(default 5)" in helps["--baumgarte"]
    assert f"(default {FORCE_KP:g})" in helps["--force-kp"] and f"(default {FORCE_KI:g})" in helps["--force-ki"]
