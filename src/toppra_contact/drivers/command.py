"""``toppra-contact run (TASK.toml | TRAJ.csv|.json|.yaml) --franka HOST``: a plan on a Franka arm (docs/robot.md).

It plans the task (or reads the trajectory file), checks the reference against the arm's preset at
its rate as the arm's controller would (exit 3 if it fails, before anything connects), then
:func:`~.franka.run_on_franka`. ``--franka sim`` starts franky-sim with the task's table
(:mod:`.franky_sim`) and runs there. ``--speed K`` re-plans the task with every kinematic limit
scaled as a slower clock would scale it (velocity K, acceleration K², jerk K³, torque rate K, a tool
speed K; the torque limit and the force kept): a plan that is exact at its speed, not a stretched one.

``--log FILE.csv`` is checked before the plan (:func:`_read_checked`): not a file the run reads, not a
folder, a ``.csv``, and writable where it is; it is written whole or not at all after the motion.

Exit status: 0 done (or a dry run); 1 not confirmed; 2 bad input (a file, an option, a ``--log`` that
cannot be written, no arm at the address, another arm, a start too far with ``--no-move``): one line,
no motion; 3 the reference fails the arm's limits: one line naming the first violation, no motion; 4
the arm stopped during a motion (a franky or libfranka exception, a lost connection): one line, the
log kept; or the log could not be written after the motion (one line, no part of it left); 130 Ctrl-C
(the arm stopped, the log kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from .. import options as convert  # the command line's converters, shared with plan's and batch's
from ..exceptions import ToppraContactError

PROG = "toppra-contact"
EXIT_INPUT = 2
EXIT_CHECKS = 3
EXIT_INTERRUPTED = 130
SIM_HOST = "sim"
#: The arm franky-sim 1.0.4 simulates.
SIM_PRESET = "franka_fr3"
#: Shown by --help without importing the driver (tests/test_run_command.py checks they agree).
START_SPEED = 0.1
#: What ``--log`` writes: CSV (:class:`~.franka.LogTable`: a header row, then one row per tick).
LOG_SUFFIXES = (".csv",)
RUN_EXAMPLES = """\
  toppra-contact run robots/fr3/polish_table.toml --franka 172.16.0.2 --dry-run
  toppra-contact run robots/fr3/polish_table.toml --franka 172.16.0.2 --speed 0.25 --log run.csv
  toppra-contact plan robots/fr3/polish_table.toml --export polish.csv
  toppra-contact run polish.csv --franka 172.16.0.2 --log run.csv
  toppra-contact run robots/fr3/polish_table.toml --franka sim --yes --no-realtime --log run.csv"""
RUN_EPILOG = f"""\
examples (from the repository's root):
{RUN_EXAMPLES}

before any motion: the reference is checked against the arm's published
limits at its rate (as `check` does); the arm's model must be the one the
plan is for (FR3 or Panda, its joints); the arm must be at the first row
within 5e-3 rad, else it is moved there (franky's JointMotion, slowly) after
a confirmation on stdin (--yes skips it).

exit status:
  0  done (a dry run: checked and connected, nothing moved)
  1  not confirmed: nothing moved
  2  bad input (file, option, a --log that is an input, a folder, not .csv or
     not writable there, no arm at HOST, another arm, the start too far with
     --no-move): one line on stderr, nothing moved
  3  the reference breaks the arm's limits: one line names the first
     violation, nothing moved
  4  the arm stopped during the motion (franky/libfranka error, connection
     lost): one line, the log so far kept; or the log could not be written
     after the motion: one line, no part of it left
  130  Ctrl-C: the arm stopped, the log so far kept"""


def add_command(commands: Any, formatter: type) -> None:
    """Register ``run`` on the command line's subparsers (no NumPy, no franky: --help answers at once)."""
    run = commands.add_parser(
        "run", help="run a plan on a Franka arm (FR3, Panda) through franky, or on franky-sim", formatter_class=formatter,
        description=(
            "Plan the task (or read a trajectory file of the export's layout), check it against the\n"
            "arm's published limits, move the arm to the start and stream the plan at 1 kHz under\n"
            "franky's JointImpedanceTrackingMotion: q, qdot and tau - g(q) as feed-forward."
        ),
        epilog=RUN_EPILOG,
    )
    run.add_argument("input", type=Path, metavar="TASK_OR_TRAJECTORY", help="task file (.toml) or trajectory (.csv, .json, .yaml)")
    run.add_argument("--franka", required=True, metavar="HOST",
                     help=f"the arm's FCI address, or '{SIM_HOST}': franky-sim with the task's table (pip install -e \".[franka]\")")
    run.add_argument("--yes", action="store_true", help="do not ask for confirmation before moving")
    run.add_argument("--dry-run", action="store_true", help="plan, check, connect and report; move nothing")
    run.add_argument("--log", type=Path, metavar="FILE.csv",
                     help="write the measured state and the reference at every tick (CSV; checked before the plan: "
                          "never a file the run reads)")
    run.add_argument("--speed", type=_fraction, metavar="K",
                     help="re-plan with velocity, acceleration, jerk and torque-rate limits scaled by K, K^2, K^3, K (0 < K <= 1)")
    run.add_argument("--gridpoints", type=convert.gridpoints, metavar="N", help="plan on N even gridpoints (a task only)")
    run.add_argument("--stiffness", type=_seven, metavar="K1,...,K7", help="joint stiffness, N m/rad (default: libfranka's example's)")
    run.add_argument("--damping", type=_seven, metavar="D1,...,D7", help="joint damping, N m s/rad (default: libfranka's example's)")
    run.add_argument("--start-speed", type=_fraction, default=START_SPEED, metavar="F",
                     help=f"the move to the start at F of franky's joint velocity, acceleration and jerk limits (default {START_SPEED:g})")
    run.add_argument("--no-move", action="store_true", help="never move to the start: refuse if the arm is not there")
    run.add_argument("--drive", choices=("arm", "franky-sim"),
                     help="whose joint drives: 'arm' (the arm's torque control compensates its rotors and "
                          "friction: nothing added) or 'franky-sim' (its MuJoCo joints' armature, damping and "
                          "friction fed forward); default franky-sim with --franka sim, else arm")
    run.add_argument("--no-realtime", action="store_true",
                     help="do not require a real-time kernel (franky's RealtimeConfig.Ignore): for franky-sim, never for an arm")


def _number(text: str) -> float | str:
    """``text`` as a float, or as it is where it is none (the rule then says what it must be)."""
    try:
        return float(text)
    except ValueError:
        return text


def _fraction(text: str) -> float:
    """A number in (0, 1] (``--speed``, ``--start-speed``): :func:`.arguments.fraction`, ``run_on_franka``'s rule."""
    from .arguments import ArmError, fraction

    try:
        return fraction(_number(text), shown=text)
    except ArmError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seven(text: str) -> tuple[float, ...]:
    """One gain per joint, comma-separated (``--stiffness``, ``--damping``): :func:`.arguments.joint_gains`, ``Gains``' rule."""
    from .arguments import ArmError, joint_gains

    try:
        return joint_gains([_number(x) for x in text.split(",")], shown=text)
    except ArmError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def scaled_task(task, speed: float):
    """The task with its kinematic limits scaled as a clock slowed by ``speed`` scales them (t' = t / speed).

    Velocity x speed, acceleration x speed², jerk x speed³, torque rate x speed (the force's and
    gravity's torques do not scale with the clock: the rate of the inertial part would, by speed³,
    the bound keeps the slower one), a tool speed (feed rate) x speed. The torque limit and the
    contact force are kept: the plan is the time-optimal one under the scaled limits, exact at its speed.
    """
    from ..constraints.limits import resolve_limit

    if speed == 1.0:
        return task
    robot = task.load_robot()
    changes = {}
    for key, power in (("velocity_limit", 1), ("acceleration_limit", 2), ("jerk_limit", 3), ("torque_rate_limit", 1)):
        value = getattr(task, key)
        if value is None:
            continue
        changes[key] = resolve_limit(value, robot, key.removesuffix("_limit")) * speed**power
    if task.tool_speed is not None:
        changes["tool_speed"] = _scaled_speed(task.tool_speed, speed)
    return dataclasses.replace(task, **changes)


def _scaled_speed(tool_speed, speed: float):
    fields = {f.name: getattr(tool_speed, f.name) for f in dataclasses.fields(tool_speed)}
    scaled = {name: (value * speed if isinstance(value, float) else value) for name, value in fields.items()}
    return dataclasses.replace(tool_speed, **scaled)


def _read_checked(args: argparse.Namespace) -> dict[str, Any] | None:
    """The task's document (None for a trajectory file), read once, after ``--log`` is checked (before any work).

    ``--log`` must not be a file the run reads (the task file, its URDF and meshes, its surface
    meshes and curves, or the trajectory file; also through a link), nor a folder; it must end in
    one of :data:`LOG_SUFFIXES` and be writable where it is named: it is written after the motion,
    which cannot be run again for a log lost then.
    """
    from ..files import Input, check_outputs, check_writable, output_suffix
    from ..inputs import task_inputs
    from ..task import read_document

    document = read_document(args.input) if args.input.suffix.lower() == ".toml" else None
    if args.log is None:
        return document
    if document is None:
        inputs = [Input(args.input, f"the trajectory file {args.input}")]
    else:
        inputs = task_inputs(document, args.input)
    check_outputs({"--log": args.log}, inputs)
    output_suffix(args.log, LOG_SUFFIXES, "--log")
    check_writable(args.log, "--log")
    return document


def _reference(args: argparse.Namespace, document: dict[str, Any] | None):
    """The task (its ``document``) planned, ``--speed`` applied, or the file read: (reference, task or None)."""
    from .reference import franka_task_preset, reference_from_file, reference_from_plan

    if document is not None:
        import logging
        import warnings

        from ..planning.planner import plan_contour
        from ..task import parse_task

        logging.getLogger("toppra").setLevel(logging.ERROR)
        task = parse_task(document, args.input)
        franka_task_preset(task)  # before the plan: a task for another arm is refused at once
        task = scaled_task(task, args.speed or 1.0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            plan = plan_contour(task, args.gridpoints)
        for warning in caught:
            print(f"{PROG}: warning: {warning.message}", file=sys.stderr)
        speed = "" if args.speed is None else f" (--speed {args.speed:g}: limits scaled and re-planned)"
        print(f"{args.input}: planned, tf = {plan.tf:.4f} s{speed}")
        return reference_from_plan(plan, task), task
    if args.speed is not None or args.gridpoints is not None:
        raise ToppraContactError(
            f"{args.input}: --speed and --gridpoints re-plan a task: give the task file, not a trajectory")
    return reference_from_file(args.input), None


def check_reference(reference):
    """The reference checked as the arm's controller checks its commands (``check``), against its preset."""
    from ..analysis.command_check import check_trajectory

    arrays = {"t": reference.t, "q": reference.q, "tau_cmd": reference.tau_cmd, "joint_names": list(reference.joints),
              "rate": reference.rate}
    return check_trajectory(arrays, reference.preset)


def run(args: argparse.Namespace) -> int:
    """``run``: one line and status 2 for bad input, 3 for a failed check, the run's status otherwise."""
    try:
        return _run(args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted (Ctrl-C) before any motion", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ToppraContactError as exc:
        message = " ".join(str(exc).split())
        if not message.startswith(str(args.input)) and not message.startswith("--"):
            message = f"{args.input}: {message}"
        print(f"{PROG}: error: {message}", file=sys.stderr)
        return EXIT_INPUT


def _run(args: argparse.Namespace) -> int:
    from .franka import Gains, run_on_franka

    if args.franka == SIM_HOST and args.input.suffix.lower() != ".toml":
        raise ToppraContactError(f"--franka {SIM_HOST} builds franky-sim's scene from a task: give the task file")
    reference, task = _reference(args, _read_checked(args))  # --log checked before the plan, which takes seconds
    if args.franka == SIM_HOST and reference.preset.name != SIM_PRESET:
        from ..constraints.presets import preset
        from .franka import ArmError

        raise ArmError(
            f"{reference.source}: the task is for the {reference.preset.robot} ([limits] preset = \"{reference.preset.name}\"), "
            f"but franky-sim simulates the {preset(SIM_PRESET).robot}: give an FR3 task (robots/fr3/polish_table.toml); "
            "nothing moved"
        )
    check = check_reference(reference)
    if not check.passed:
        print(f"{PROG}: error: {reference.source}: breaks the {reference.preset.robot}'s limits ({reference.preset.name}) "
              f"first at {check.first_violation.describe()}: not run, nothing moved", file=sys.stderr)
        return EXIT_CHECKS
    peaks = ", ".join(f"{key.replace('_', ' ')} {value.ratio:.3f}" for key, value in check.peaks.items())
    print(f"  checked against {reference.preset.name} at {reference.rate:g} Hz: largest share of each limit: {peaks}")
    gains = None
    if args.stiffness is not None or args.damping is not None:
        from .franka import DEFAULT_GAINS

        default = DEFAULT_GAINS[reference.preset.name]
        gains = Gains(args.stiffness or default.stiffness, args.damping or default.damping)
    options = {"gains": gains, "log": args.log, "yes": args.yes, "dry_run": args.dry_run,
               "move_to_start": not args.no_move, "start_speed": args.start_speed, "realtime": not args.no_realtime}
    drive_kind = args.drive or ("franky-sim" if args.franka == SIM_HOST else "arm")
    if drive_kind == "franky-sim":
        from .drive import franky_sim_drive

        drive = franky_sim_drive(reference.joints)
        print(f"  franky-sim's joint drives fed forward (an arm's torque control does this itself): {drive.describe()}")
        reference = drive.applied(reference)
    if args.franka != SIM_HOST:
        result = run_on_franka(reference, args.franka, **options)
    else:
        from .franky_sim import SimulatedArm, task_scene

        options["realtime"] = False
        with SimulatedArm(task_scene(task, task.load_robot())) as arm:
            print(f"  franky-sim with the task's table at {arm.host}")
            result = run_on_franka(reference, arm.host, **options)
    if result.status not in (0,):
        print(f"{PROG}: error: {reference.source}: {result.message}", file=sys.stderr)
    return result.status
