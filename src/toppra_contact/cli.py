"""The ``toppra-contact`` command line: plan a task file, or plan it and simulate the plan.

``toppra-contact plan TASK.toml [--gridpoints N] [--json] [--out FILE.npz|.csv] [--export FILE.csv|.json|.yaml [--rate HZ]] [--plot DIR] [--animate FILE.html] [--no-rest]``

``toppra-contact verify TASK.toml [--gridpoints N] [--json] [--plot DIR] [--animate FILE.html] [--no-rest] [--engine rigid|mujoco] [--substeps M] [--refine K] [--baumgarte OMEGA] [--controller pd|impedance|force] [--kp KP --kd KD] [--stiffness KT[,KR]] [--damping DT[,DR]] [--force-kp KP] [--force-ki KI] [--force-noise N] [--force-lag S] [--payload KG] [--mass-scale K] [--approach-error M] [--tilt RAD] [--friction MU] [--robustness [--jobs N]] [--max-deviation M] [--max-force-error R] [--max-penetration M] [--max-touchdown-speed V]``

Bad input prints one line on stderr and exits with status 2 (with ``--json``,
also an object ``{"error", "type", "status"}`` on stdout); only a bug gives a
traceback. A plan that is made but fails its dense checks
(:mod:`~toppra_contact.analysis.checks`) is printed, with a warning on stderr,
and the status is 3; so is a simulated run (``verify``) that leaves verify's
tolerances (:mod:`~toppra_contact.analysis.verdict`).

NumPy, toppra, Pinocchio, matplotlib and the package's stages are imported
inside the command functions only, so that ``--help`` and ``--version`` answer
at once.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, Sequence

from .exceptions import ToppraContactError
from .options import finite as _finite, gains as _gains, gridpoints as _gridpoints, non_negative as _non_negative
from .options import number, positive as _positive, positive_int as _positive_int, rate as _rate

if TYPE_CHECKING:
    from .analysis.simulate import Simulation
    from .planning.trajectory import ContourPlan

PROG = "toppra-contact"
EXIT_OK = 0
EXIT_INPUT = 2
EXIT_CHECKS = 3
#: stdout closed before the output was written (piped into ``head``): as a shell reports SIGPIPE.
EXIT_PIPE = 141
# The simulator's defaults (DEFAULT_SUBSTEPS, DEFAULT_BAUMGARTE of analysis.simulate), repeated
# here so that --help needs no NumPy; tests/test_cli_startup.py checks that they agree.
SUBSTEPS = 4
BAUMGARTE = 5.0
RATE = 1000.0  # planning.export.DEFAULT_RATE, Hz
#: A plan's progress bar shows once the plan has taken this long (s): shorter ones print nothing.
PROGRESS_DELAY = 2.0
# analysis.verdict.VERIFY_TOLERANCES, for --help (checked in tests/test_cli_startup.py too)
TOLERANCES = {"path_deviation": 1e-3, "force_error": 0.01, "penetration": 1e-4, "touchdown_speed": 0.01}
# analysis.robustness.PROCESS_CRITERIA, for --help (checked in tests/test_cli_startup.py too)
CRITERIA = {"force_error": 0.05, "touchdown_speed": 0.01, "tangential_deviation": 1e-3, "torque_ratio": 1.0 + 1e-6}
#: The PD of --robustness's second column when --kp/--kd are not given (N m/rad, N m s/rad).
ROBUSTNESS_PD = (100.0, 5.0)
#: verify --controller: the joint PD (--kp/--kd), the Cartesian impedance, the hybrid force/impedance control.
CONTROLLERS = ("pd", "impedance", "force")
# analysis.force_control's FORCE_KP, FORCE_KI, for --help (checked in tests/test_cli_startup.py too)
FORCE_GAINS = (1.0, 400.0)
# constraints.forces.MAX_FRICTION, the largest Coulomb coefficient, a task's and --friction's (checked there too)
MAX_FRICTION = 10.0
GRIDPOINTS_HELP = (
    "plan on N gridpoints spread evenly (default: the task's [solver] gridpoints, else 2000 placed by a first "
    "plan); with jerk or torque-rate limits N in all (default 1000), placed by a first solve on 200"
)

DESCRIPTION = """\
Plan time-optimal contour-following motions with a prescribed contact force:
free approach, contact along a curve on a surface, free retract, with
impact-free entry and the joint-torque limits met (after "Time-Optimal Control
for a Robotic Contour Following Problem")."""

PLAN_EXAMPLES = """\
  toppra-contact plan robots/sigma/case2.toml
  toppra-contact plan robots/ur5/wipe_table.toml --json --export wipe.json --rate 500
  toppra-contact plan robots/sigma/case1.toml --out plan.npz --plot figures/ --animate plan.html"""

VERIFY_EXAMPLES = """\
  toppra-contact verify robots/sigma/case1.toml
  toppra-contact verify robots/ur5/wipe_table.toml --controller force --payload 0.5 --json
  toppra-contact verify robots/ur5/wipe_table.toml --robustness --controller impedance --jobs 2
  toppra-contact verify docs/examples/panda_polish_sphere_second_order.toml --engine mujoco --kp 100 --kd 5"""

BAD_INPUT = """\
  2  bad input (task file, option, output path): one line on stderr, and with
     --json an object {"error", "type", "status"} on stdout"""

TOP_EPILOG = f"""\
examples (from the repository's root):
{PLAN_EXAMPLES}
{VERIFY_EXAMPLES.splitlines()[0]}

exit status:
  0  done (plan: the plan also passes its dense checks)
{BAD_INPUT}
  3  plan: the plan is made but fails its dense checks; it is printed
     (with --json, "failed_checks" names them) and a warning goes to stderr;
     verify: the simulated run leaves verify's tolerances ("failed" in the JSON)
     (batch, sweep: the largest status of their tasks); run: the plan
     fails the arm's limits, nothing moved
  1, 4  run: not confirmed (nothing moved); the arm stopped during a motion
     (the log so far kept), or its log could not be written after it: see
     run --help
  130  interrupted (Ctrl-C): one line; no file is left half-written

Run '{PROG} COMMAND --help' (plan, verify, check, batch, sweep, run) for its options."""

PLAN_EPILOG = f"""\
examples (from the repository's root):
{PLAN_EXAMPLES}

exit status:
  0  the plan is made and passes its dense checks
{BAD_INPUT}
  3  the plan is made but fails its dense checks: it is printed (with
     --json, "failed_checks" names them) and a warning goes to stderr;
     --export is then not written (unless --export-failed)
  130  interrupted (Ctrl-C): one line; no file is left half-written"""

VERIFY_EPILOG = f"""\
examples (from the repository's root):
{VERIFY_EXAMPLES}

exit status:
  0  the plan is made, simulated, and the run stays within the tolerances
{BAD_INPUT}
  3  the simulated run leaves a tolerance (path deviation, force error,
     penetration, touch-down speed, contact lost or never made): one warning
     line on stderr names what failed (with --json, "failed" does); with
     --robustness, a run of the grid that breaks the process criteria, or
     whose figures still change with the steps (not converged); a run that
     passes only with more steps counts as passed (a note on stderr)
  130  interrupted (Ctrl-C): one line; no file is left half-written"""


CHECK_EXAMPLES = """\
  toppra-contact plan robots/panda/polish_sphere_franka.toml --export polish.csv
  toppra-contact check polish.csv --limits franka_panda
  toppra-contact check polish.csv --task robots/panda/polish_sphere_franka.toml --json"""

CHECK_EPILOG = f"""\
examples (from the repository's root):
{CHECK_EXAMPLES}

what is checked, at the file's rate, as a controller checks its commands:
  velocity, acceleration and jerk by backward differences of q, from rest
  before the first row to rest after the last; torque and torque rate of
  the command (tau, or tau - g(q) where the robot adds gravity itself, the
  tau_cmd columns if the file has them), the command before the first row
  the robot holding itself; positions within the joint limits; a uniform
  rate. A value fails beyond its limit by more than a ratio 1 + 1e-6 (and,
  for a difference, beyond what rounding of the values gives it).

exit status:
  0  every row is within the limits
  2  a bad file (unreadable, no q columns, not at a uniform rate, other
     joints than the robot's) or a bad task or preset: one line on stderr
  3  a limit is broken: one warning line on stderr names the first (time,
     joint, quantity, value, limit)"""


class UsageError(ToppraContactError):
    """The command line itself is wrong: an unknown option, a bad or missing argument."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # raised, not printed, so that main() answers it as any bad input (one line, --json, status 2)
        raise UsageError(f"{message} (see {self.prog} --help)")


class _Version(argparse.Action):
    """``--version``: the installed distribution's version, read only when asked (the metadata costs 30 ms)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> NoReturn:
        print(f"{PROG} {version()}")
        parser.exit()


def version() -> str:
    """This package's version from its installed metadata, or a note saying it is not installed."""
    from importlib import metadata

    try:
        return metadata.version(PROG)
    except metadata.PackageNotFoundError:  # run from a source tree without `pip install -e .`
        return "unknown (not installed: run pip install -e . in the repository)"


def _parser() -> argparse.ArgumentParser:
    """The command line: ``plan``, ``verify`` and ``check`` here, ``batch``, ``sweep`` and ``run`` from their stages."""
    raw = argparse.RawDescriptionHelpFormatter  # the epilogs' line breaks are kept
    parser = _Parser(
        prog=PROG, description=DESCRIPTION, formatter_class=raw,
        epilog=TOP_EPILOG,
    )
    parser.add_argument("--version", action=_Version, help="print the version and exit")
    commands = parser.add_subparsers(
        title="commands", dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    plan = _plan_parser(commands, raw)
    verify = _verify_parser(commands, raw)
    _check_parser(commands, raw)
    from .batch.command import add_commands  # no NumPy: the batch's commands import it when run

    add_commands(commands, raw)
    from .drivers.command import add_command  # no NumPy, no franky: run imports them when it runs

    add_command(commands, raw)
    for sub in (plan, verify):
        _output_options(sub)
    return parser


def _plan_parser(commands: argparse._SubParsersAction, raw: type) -> argparse.ArgumentParser:
    """``plan``: its task and its files (the options it shares with verify: :func:`_output_options`)."""
    plan = commands.add_parser(
        "plan", help="plan a contour-following task", formatter_class=raw,
        description="Plan the task's motion with TOPP-RA, check it densely, and print a summary.",
        epilog=PLAN_EPILOG,
    )
    plan.add_argument("task", type=Path, help="task file (TOML)")
    plan.add_argument("--gridpoints", type=_gridpoints, metavar="N", help=GRIDPOINTS_HELP)
    plan.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    plan.add_argument(
        "--out", type=Path, metavar="FILE",
        help="write the dense samples, both sides of every jump, to FILE: .npz (arrays) or .csv",
    )
    plan.add_argument(
        "--export", type=Path, metavar="FILE",
        help="write the motion at the controller's rate to FILE: .csv, or .json/.yaml as a ROS 2 JointTrajectory",
    )
    plan.add_argument(
        "--rate", type=_rate, metavar="HZ",
        help=f"the --export rate in Hz: samples at t = k / HZ, and tf (default {RATE:g})",
    )
    plan.add_argument(
        "--export-failed", action="store_true",
        help="write --export even when the plan fails its dense checks (exit 3; by default nothing a robot would run is written then)",
    )
    return plan


def _verify_parser(commands: argparse._SubParsersAction, raw: type) -> argparse.ArgumentParser:
    """``verify``: its task and engine, then its controller, model errors and tolerances."""
    verify = commands.add_parser(
        "verify", help="plan, then simulate the plan's torques on the constrained robot", formatter_class=raw,
        description=(
            "Plan the task, then simulate the robot under the plan's feed-forward torques\n"
            "(and a joint PD with --kp/--kd), on the rigid constrained model or in MuJoCo's\n"
            "compliant contact, with the model errors asked for, and report how far the\n"
            "motion and the contact force stray from the plan."
        ),
        epilog=VERIFY_EPILOG,
    )
    verify.add_argument("task", type=Path, help="task file (TOML)")
    verify.add_argument("--gridpoints", type=_gridpoints, metavar="N", help=GRIDPOINTS_HELP)
    verify.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    verify.add_argument(
        "--substeps", type=_positive_int, default=SUBSTEPS, metavar="M",
        help=f"RK4 steps per interval of the plan's time grid (default {SUBSTEPS})",
    )
    verify.add_argument(
        "--baumgarte", type=_non_negative, default=BAUMGARTE, metavar="OMEGA",
        help=f"Baumgarte omega (1/s) on the contact constraint, 0 = off (default {BAUMGARTE:g})",
    )
    verify.add_argument(
        "--refine", type=_positive_int, default=1, metavar="K",
        help="every interval's RK4 steps times K, after --substeps and the stiff terms' rule, either engine "
        "(default 1; a failed run is re-run with it doubled, docs/verification.md; --robustness: every case "
        "starts at K)",
    )
    verify.add_argument(
        "--engine", choices=("rigid", "mujoco"), default="rigid",
        help="rigid: the constrained model (2.1)-(2.7) from the plan's Pinocchio model (default); mujoco: "
        "MuJoCo's compliant contact from the same URDF (pip install -e \".[mujoco]\")",
    )
    _controller_options(verify)
    _model_error_options(verify)
    _tolerance_options(verify)
    return verify


def _controller_options(verify: argparse.ArgumentParser) -> None:
    """verify's controller: joint PD, Cartesian impedance or force loop, and the force sensor."""
    control = verify.add_argument_group(
        "controller (default: the joint impedance of the task's [limits] preset where it gives one, as the arm "
        "runs the plan; else the plan's torques fed forward; a joint PD where --kp/--kd are given)")
    control.add_argument("--controller", choices=CONTROLLERS, metavar="{pd,impedance,force}",
                         help="pd: the joint PD of --kp/--kd; impedance: a Cartesian impedance on the tool around "
                         "the planned pose; force: that impedance in the tangent plane and a PI force loop along the "
                         "surface normal (docs/verification.md)")
    control.add_argument("--kp", type=_non_negative, metavar="KP",
                         help="joint PD stiffness on the planned q, N m/rad (N/m on prismatic joints); "
                         "--kp 0 --kd 0: the plan's torques alone")
    control.add_argument("--kd", type=_non_negative, metavar="KD",
                         help="joint PD damping on the planned qdot, N m s/rad (N s/m)")
    control.add_argument("--stiffness", type=_gains, metavar="KT[,KR]",
                         help="impedance stiffness: translation N/m[, rotation N m/rad] (default: the robot's, "
                         "docs/verification.md)")
    control.add_argument("--damping", type=_gains, metavar="DT[,DR]",
                         help="impedance damping: translation N s/m[, rotation N m s/rad]")
    control.add_argument("--force-kp", type=_non_negative, metavar="KP",
                         help=f"force loop's proportional gain, N/N (default {FORCE_GAINS[0]:g})")
    control.add_argument("--force-ki", type=_non_negative, metavar="KI",
                         help=f"force loop's integral gain, 1/s (default {FORCE_GAINS[1]:g})")
    control.add_argument("--force-noise", type=_non_negative, metavar="N",
                         help="force sensor noise, standard deviation in N, drawn at 1 kHz (default 0)")
    control.add_argument("--force-lag", type=_non_negative, metavar="S",
                         help="force sensor low-pass filter time constant, s (default 0: read at once)")


def _model_error_options(verify: argparse.ArgumentParser) -> None:
    """verify's model errors (payload, masses, the parts moved, friction) and the robustness grid."""
    feedback = verify.add_argument_group("model error (none by default: the planned model)")
    feedback.add_argument("--payload", type=_non_negative, default=0.0, metavar="KG",
                          help="an unmodelled point mass at the tool point, kg")
    feedback.add_argument("--mass-scale", type=_positive, default=1.0, metavar="K",
                          help="every link's mass and inertia multiplied by K")
    feedback.add_argument("--approach-error", type=_finite, default=0.0, metavar="M",
                          help="each contact surface moved by M metres along its normal at the entry "
                          "(> 0 towards the tool: it touches early; < 0 away: it flies on until it touches)")
    feedback.add_argument("--tilt", type=_finite, default=0.0, metavar="RAD",
                          help="each contact surface turned by RAD about the line through the entry across the path "
                          "(> 0: it rises towards the tool ahead of the entry)")
    feedback.add_argument("--friction", type=_friction, metavar="MU",
                          help="the real Coulomb coefficient of every contact, where the plan assumed its own "
                          f"(0 to {MAX_FRICTION:g}, as a task's)")
    feedback.add_argument("--robustness", action="store_true",
                          help="run a stated grid (payload 0.5 kg, masses x1.1 and x0.9, surface +-1 mm and tilted "
                          "1 degree, friction 0.1 and 0.3) under --controller (default: feed-forward and the PD of "
                          "--kp/--kd, else 100/5) and print a table, a failing run re-run with more steps; exit 3 "
                          "if a run breaks the process criteria or has not converged")
    feedback.add_argument("--jobs", type=_positive_int, metavar="N",
                          help="--robustness: worker processes (default: one per core)")


def _tolerance_options(verify: argparse.ArgumentParser) -> None:
    """verify's tolerances: beyond any, exit status 3."""
    limits = verify.add_argument_group("tolerances (beyond any: exit status 3)")
    limits.add_argument("--max-deviation", type=_positive, metavar="M",
                        help=f"largest distance of the tool from the planned path, m (default {TOLERANCES['path_deviation']:g}; "
                        f"--robustness: sideways, in the surface's tangent plane, {CRITERIA['tangential_deviation']:g})")
    limits.add_argument("--max-force-error", type=_positive, metavar="R",
                        help=f"largest relative normal-force error in contact (default {TOLERANCES['force_error']:g}; "
                        f"--robustness: from 50 ms after each planned entry, {CRITERIA['force_error']:g})")
    limits.add_argument("--max-penetration", type=_positive, metavar="M",
                        help=f"deepest penetration of a surface, m (default {TOLERANCES['penetration']:g})")
    limits.add_argument("--max-touchdown-speed", type=_positive, metavar="V",
                        help=f"largest normal speed at a touch-down, m/s (default {TOLERANCES['touchdown_speed']:g})")


def _check_parser(commands: argparse._SubParsersAction, raw: type) -> None:
    """``check``: a trajectory file against a task's or a real arm's limits."""
    check = commands.add_parser(
        "check", help="check a trajectory file against a robot's limits, as its controller would", formatter_class=raw,
        description=(
            "Check a joint trajectory (CSV, or a ROS 2 JointTrajectory as JSON or YAML, of the\n"
            "export's layout, from this planner or another) against a task's limits or a real\n"
            "arm's published ones, the way the robot's controller checks its command stream."
        ),
        epilog=CHECK_EPILOG,
    )
    check.add_argument("trajectory", type=Path, help="trajectory file: .csv, .json, .yaml or .yml")
    against = check.add_mutually_exclusive_group(required=True)
    against.add_argument("--task", type=Path, metavar="TASK", help="the limits of this task file's [limits] (and its robot)")
    against.add_argument("--limits", metavar="PRESET", help="a real arm's published limits, e.g. franka_panda (docs/limits.md)")
    check.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _output_options(sub: argparse.ArgumentParser) -> None:
    """The figures, the page and ``--no-rest``, alike for plan and verify."""
    sub.add_argument(
        "--plot", type=Path, metavar="DIR",
        help="write the plan's figures (PNG) into DIR (verify: the rigid engine's simulated force in them)",
    )
    sub.add_argument(
        "--animate", type=Path, metavar="FILE",
        help="write a self-contained HTML page playing the motion in 3-D (verify: the rigid engine's run over it)",
    )
    sub.add_argument(
        "--no-rest", action="store_true",
        help="do not stop where the path has a kink (impact analysis: the plan violates Theorem 3.1)",
    )


def _friction(text: str) -> float:
    """A Coulomb coefficient in [0, MAX_FRICTION], as a task's (``--friction``)."""
    expected = f"a Coulomb coefficient in [0, {MAX_FRICTION:g}]"
    value = number(text, expected)
    if not 0.0 <= value <= MAX_FRICTION:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text}")
    return value


def _wants_json(argv: Sequence[str]) -> bool:
    """Whether ``--json`` (or an abbreviation argparse would take) is among the options.

    Read before parsing, so that a command line argparse rejects is answered in JSON too.
    """
    options = argv[: list(argv).index("--")] if "--" in argv else argv
    return any(len(a) >= 3 and "--json".startswith(a) for a in options)


def _seconds(t: float) -> str:
    """A time to 0.1 ms, or to 4 significant digits where that would hide it (slow or very fast plans)."""
    return f"{t:.4f}" if t == 0.0 or 1e-2 <= abs(t) < 1e5 else f"{t:.4g}"


def format_summary(plan: ContourPlan, name: str) -> str:
    """A short human-readable summary of a plan."""
    d = plan.durations
    entry, exit = plan.transitions[0], plan.transitions[-1]

    def how(tr) -> str:
        return ("tangent" if tr.tangent else "not tangent") + (", at rest" if tr.rest else ", moving")

    lines = [
        f"{name}: tf = {_seconds(plan.tf)} s",
        f"  approach {_seconds(d['approach'])} s | contact {_seconds(d['contact'])} s | retract {_seconds(d['retract'])} s",
        f"  entry  s = {entry.s:.4f}, t = {_seconds(plan.t_entry)} s: {how(entry)}, impulse {entry.impulse:.3g}",
        f"  exit   s = {exit.s:.4f}, t = {_seconds(plan.t_exit)} s: {how(exit)}",
    ]
    if len(plan.laws) > 1 or plan.laws[0].chosen or plan.laws[0].friction:
        for k, c in enumerate(plan.summary()["contacts"], 1):
            force = c["normal_force"]
            lines.append(
                f"  contact {k}: t = {c['t_entry']:.4f} to {c['t_exit']:.4f} s, normal force "
                f"{force['min']:.4g} to {force['max']:.4g} N{' (chosen)' if c['force_chosen'] else ''}"
                f", friction {c['friction']:g}"
            )
    if plan.gravity_compensated:
        lines.append("  torque limits on the command T - g(q): the robot adds gravity itself")
    if plan.margin is not None:
        lines.append(
            f"  planned with margin {plan.margin.describe()}: torque, acceleration, jerk and torque rate within that "
            "fraction of their limits (the ratios below are of the margined limits)"
        )
    dense = any(getattr(seg, "resampling", None) for seg in plan.joint_path.cartesian.segments)
    for k, c in enumerate(plan.summary()["contacts"] if dense else [], 1):
        if "curve" in c:  # a dense CAM stroke: say how far the fit strays from its points
            curve = c["curve"]
            lines.append(
                f"  contact {k} curve: {curve['points']} points fitted by least squares on {curve['intervals']} "
                f"knot intervals, each point within {curve['max_deviation']:.2g} m (tolerance {curve['tolerance']:g} m)"
            )
    lines += format_binding(plan)
    solver = getattr(plan, "solver", None)
    if solver is not None:  # a third-order plan: its program's work
        iterations = sum(p.iterations for p in solver)
        lines.append(
            f"  {plan.gridpoints.size} gridpoints, third-order program in {plan.solve_seconds:.3f} s "
            f"({iterations} iterations, {len(solver)} piece{'s' if len(solver) > 1 else ''}; TOPP-RA's plan first: "
            f"tf = {_seconds(plan.second_order.tf)} s)"
        )
    else:
        lines.append(f"  {plan.gridpoints.size} gridpoints, TOPP-RA in {plan.solve_seconds:.3f} s")
    return "\n".join(lines)


def format_binding(plan: ContourPlan) -> list[str]:
    """One line per segment: the limits that bind there, with their peak ratio on the dense samples."""
    from .planning.summary import binding

    def name(item: dict) -> str:
        kind = item["limit"].replace("_", " ")
        return f"{kind} {item['joint']}" if item["joint"] is not None else kind

    return [
        f"  binds in {segment:<8} " + (", ".join(f"{name(x)} {x['ratio']:.4f}" for x in found) or "nothing")
        for segment, found in binding(plan).items()
    ]


def format_checks(checks: dict, gravity_compensated: bool = False) -> str:
    """One line on the dense checks of a plan (the torque that of the command tau - g(q) where the robot adds gravity)."""
    torque = "|T - g(q)|" if gravity_compensated else "|T|"
    return (
        f"  dense checks on {checks['dense_samples']} samples: max {torque}/limit {checks['max_torque_ratio']:.6f}, "
        f"max |phi| in contact {checks['max_contact_error']:.2g}, "
        f"normal force error {checks['contact_force_error']:.2g}"
        + (" (relative)" if checks["contact_force_error_measure"] == "relative" else " N")
        + "".join(f", max {label}/limit {checks[key]:.6f}" for key, label in
                  (("max_jerk_ratio", "|jerk|"), ("max_torque_rate_ratio", "|torque rate|")) if key in checks)
    )


def format_simulation(report: dict, name: str) -> str:
    """A short human-readable account of a simulation against its plan (either engine)."""
    if report.get("diverged"):  # no figures: its state overflowed (the engine's account in the JSON)
        from .analysis.verdict import diverged_phrase

        return f"{name}: the simulated run {diverged_phrase(report)[0]}: no figures (its state overflowed)"
    perturbation = report.get("perturbation", {})
    feedback = _describe_controller(report.get("controller", {}))
    errors = [text.format(perturbation[key]) for key, text in
              (("payload", "payload {:g} kg"), ("approach_error", "surface moved {:g} m along its normal"),
               ("tilt", "surface tilted {:g} rad"), ("friction", "friction {:g}"))
              if perturbation.get(key)]
    if perturbation.get("mass_scale", 1.0) != 1.0:
        errors.append(f"masses x {perturbation['mass_scale']:g}")
    integ = report.get("integrator")
    if integ is not None:
        how = f"RK4, {integ['steps_per_interval']} steps per plan interval (largest step {integ['max_step']:.3g} s)"
    else:
        how = report.get("engine", {}).get("description", "MuJoCo")
    lines = [f"{name}: simulated with {how}, {feedback}"]
    if errors:
        lines.append("  model error: " + ", ".join(errors))
    if integ is not None:
        omega = integ["baumgarte_omega"]
        lines.append("  constraint drift: " + (f"Baumgarte, omega = {omega:g} 1/s" if omega > 0 else "not stabilised")
                     + " (the force below is the exact multiplier, without that term)")
    lost = f"yes, from t = {report['contact_lost_at']:.4f} s" if report["contact_lost"] else "no"
    if report.get("contact_missed_at") is not None:
        lost += f"; no touch-down on the contact planned from t = {report['contact_missed_at']:.4f} s"
    lines += [
        f"  max deviation from the planned path  {report['max_path_deviation']:.3g} m "
        f"(joints {report['max_joint_deviation']:.3g})",
    ]
    if "max_contact_error" in report:
        lines.append(f"  max |phi| in contact                 {report['max_contact_error']:.3g}")
    lines += [
        f"  normal force in contact              {report['min_normal_force']:.6f} .. {report['max_normal_force']:.6f} N, "
        f"largest relative error {report['contact_force_error']:.3g}",
        f"  contact lost (lambda < 0)            {lost}",
        f"  touch-down speed (normal)            {report['touchdown_speed']:.3g} m/s",
        f"  deepest penetration                  {report['max_penetration']:.3g} m",
        f"  sideways from the path in contact    {report['max_tangential_deviation']:.3g} m",
        f"  force error from 50 ms after entry   {report['process_force_error']:.3g}",
        f"  largest |T|/limit applied            {report['max_torque_ratio']:.4g}"
        + (f" (of the real limits; planned within margin {_margin_text(report['margin'])})" if report.get("margin") else ""),
    ]
    for event in report.get("controller", {}).get("events", []):
        engaged = "never" if event["engaged"] is None else f"t = {event['engaged']:.4f} s"
        released = "" if event.get("released") is None else f", released at t = {event['released']:.4f} s"
        lines.append(f"  force loop on contact {event['window'] + 1}    engaged {engaged} (planned entry "
                     f"{event['t_entry']:.4f} s){released}")
    if "entries" in report:
        entries = "; ".join(
            f"t = {e['t']:.4f} s: xi = {e['impulse']:.4g} ((3.2) gives {e['impulse_formula']:.4g})"
            for e in report["entries"]
        ) or "none"
        lines.append(f"  impacts at entry                     {entries}")
    return "\n".join(lines)


class _ProgressBar:
    """A tqdm bar on stderr for a plan, its dense samples and checks, shown once they have taken
    PROGRESS_DELAY seconds; none with --json or when stderr is not a terminal (tqdm not even imported).

    In percent: the planner's reports (:data:`~toppra_contact.planning.planner.Progress`) fill
    PLANNING_SHARE of it, the dense samples and the checks half the rest each.
    """

    PLANNING_SHARE = 60.0
    #: tqdm's least time (s) between two refreshes of the bar.
    REFRESH = 0.1

    def __init__(self, args: argparse.Namespace) -> None:
        self.bar = None
        if not getattr(args, "json", False) and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=100, desc="planning", unit="%", file=sys.stderr, delay=PROGRESS_DELAY, leave=False,
                            mininterval=self.REFRESH, dynamic_ncols=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")

    def _to(self, percent: float, description: str | None = None) -> None:
        if self.bar is not None:
            if description is not None:
                self.bar.set_description_str(description)
            self.bar.update(max(0.0, percent - self.bar.n))

    def planning(self, done: float, total: float) -> None:
        """The planner's report (the ``progress`` of plan_contour)."""
        self._to(self.PLANNING_SHARE * done / total)

    def sampled(self) -> None:
        self._to(self.PLANNING_SHARE + 0.5 * (100.0 - self.PLANNING_SHARE), "checks")

    def close(self) -> None:
        if self.bar is not None:
            self._to(100.0)
            self.bar.close()


def _describe_controller(controller: dict) -> str:
    """The controller of a simulation report, in words."""
    name = controller.get("name", "pd")
    if name == "pd":
        from .analysis.controller import gain_text

        kp, kd = controller.get("kp", 0.0), controller.get("kd", 0.0)
        if not any(kp if isinstance(kp, list) else [kp]) and not any(kd if isinstance(kd, list) else [kd]):
            return "feed-forward torques only"
        return f"feed-forward torques and a joint PD ({gain_text(kp)} / {gain_text(kd)})"
    g = controller.get("gains") or {}
    impedance = (f"a Cartesian impedance ({g.get('translation', 0):g} N/m, {g.get('rotation', 0):g} N m/rad; "
                 f"{g.get('translation_damping', 0):g} N s/m, {g.get('rotation_damping', 0):g} N m s/rad)")
    if name == "impedance":
        return f"feed-forward torques and {impedance}"
    sensor = controller.get("sensor", {})
    return (f"feed-forward torques, {impedance} in the tangent plane and a force loop along the normal (PI "
            f"{controller['kp']:g} / {controller['ki']:g} 1/s; sensor noise {sensor.get('noise', 0):g} N, "
            f"lag {sensor.get('lag', 0):g} s)")


def _plan_task(args: argparse.Namespace, task=None, bar: _ProgressBar | None = None) -> ContourPlan:
    """Load (unless ``task`` is given) and plan, printing the planner's warnings (e.g. --no-rest) on stderr."""
    import logging
    import warnings

    from .planning.planner import plan_contour
    from .task import load_task

    logging.getLogger("toppra").setLevel(logging.ERROR)  # its retries are not the user's business
    task = load_task(args.task) if task is None else task
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = plan_contour(
            task, args.gridpoints, rest_at_kinks=not args.no_rest, progress=None if bar is None else bar.planning
        )
    for warning in caught:
        print(f"{PROG}: warning: {warning.message}", file=sys.stderr)
    return plan


def _figures(plan: ContourPlan, directory: Path | None, simulation: Simulation | None = None) -> list[str]:
    if directory is None:
        return []
    from .analysis.figures import plot_plan  # matplotlib: only when figures are asked for

    return [str(fig.path) for fig in plot_plan(plan, directory, simulation).values()]


def _animation(plan: ContourPlan, args: argparse.Namespace, simulation: Simulation | None = None) -> str | None:
    if args.animate is None:
        return None
    from .planning.animation import animate_plan  # meshcat: only when an animation is asked for

    return str(animate_plan(plan, args.animate, simulation, f"{args.task}: tf = {_seconds(plan.tf)} s"))


def _read_checked(args: argparse.Namespace, outputs: dict[str, Path]):
    """The task, read once, after every output path is checked against every file it reads (before any work)."""
    from .files import PAGE_SUFFIXES, check_folder, check_outputs, check_writable, output_suffix
    from .inputs import task_inputs
    from .task import parse_task, read_document

    if args.animate is not None:
        output_suffix(args.animate, PAGE_SUFFIXES, "--animate")
        outputs["--animate"] = args.animate
    if args.plot is not None:
        check_folder(args.plot, "--plot")
        from .analysis.figures import FIGURES  # matplotlib: only when figures are asked for

        outputs.update({f"--plot {args.plot} ({name}.png)": args.plot / f"{name}.png" for name in FIGURES})
    document = read_document(args.task)
    check_outputs(outputs, task_inputs(document, args.task))
    for option, path in outputs.items():
        if not option.startswith("--plot"):  # --plot's folder is made when missing
            check_writable(path, option)  # a missing folder found now, not after the plan
    return parse_task(document, args.task)


def _plan(args: argparse.Namespace) -> int:
    from .analysis.checks import check_plan, failed_checks
    from .exceptions import ExportError
    from .planning import export

    # the output options are checked before the planning, which takes seconds
    outputs: dict[str, Path] = {}
    if args.out is not None:
        export.output_format(args.out, export.SAMPLE_FORMATS, "--out")
        outputs["--out"] = args.out
    if args.export is not None:
        export.output_format(args.export, export.EXPORT_FORMATS, "--export")
        export.check_rate(RATE if args.rate is None else args.rate, 0.0)
        outputs["--export"] = args.export
    elif args.rate is not None:
        raise ExportError(f"--rate {args.rate:g} is given without --export: add --export FILE, or drop --rate")
    elif args.export_failed:
        raise UsageError("--export-failed is given without --export: add --export FILE, or drop --export-failed")
    task = _read_checked(args, outputs)
    bar = _ProgressBar(args)
    try:
        plan = _plan_task(args, task, bar=bar)
        bar._to(bar.PLANNING_SHARE, "dense samples")
        samples = plan.sample()
        bar.sampled()
        checks = check_plan(plan, samples)
        failed = failed_checks(checks)
        # a plan that fails its checks gets no file a robot would run, unless asked for (and then said so)
        exports = args.export is not None and (not failed or args.export_failed)
        if exports:  # a rate that leaves a stretch of the plan less than two steps: refused before any file
            export.check_resolution(plan, export.check_rate(RATE if args.rate is None else args.rate, plan.tf))
        if args.out is not None:
            export.write_samples(plan, args.out)
        exported = plan.export(args.export, RATE if args.rate is None else args.rate) if exports else None
    finally:
        bar.close()
    export_check = None
    if exported is not None:
        # the file as the robot's controller reads it: backward differences at its rate, from rest
        from .analysis.command_check import check_trajectory

        export_check = check_trajectory(args.export, task, plan.joint_path.robot)
        if not export_check.passed:
            failed.append(f"the export at {exported['rate']:g} Hz: {export_check.first_violation.describe()}")
            if not args.export_failed:  # the file a controller would refuse is not left behind
                Path(args.export).unlink()
                exported = None
    figures = _figures(plan, args.plot)
    animation = _animation(plan, args)
    if args.json:
        summary = {**plan.summary(), **checks, "failed_checks": failed}
        if exported is not None:
            summary["export"] = {key: exported[key] for key in ("path", "format", "rate", "rows")}
            summary["export"]["checks"] = {"passed": export_check.passed, **{
                f"max_{key}_ratio": value.ratio for key, value in export_check.peaks.items()}}
        extra = {**({"figures": figures} if figures else {}), **({"animation": animation} if animation else {})}
        print(json.dumps({**summary, **extra}))
    else:
        print(format_summary(plan, str(args.task)))
        print(format_checks(checks, plan.gravity_compensated))
        if args.out is not None:
            print(f"  samples written to {args.out}")
        if exported is not None:
            q_start = ", ".join(f"{q:.6g}" for q in exported["q_start"])
            print(
                f"  trajectory exported to {args.export}: {exported['rows']} points at {exported['rate']:g} Hz; "
                f"move the robot to q_start = [{q_start}] first"
            )
            peaks = ", ".join(f"{key.replace('_', ' ')} {value.ratio:.6f}" for key, value in export_check.peaks.items())
            print(f"  export checked as its controller would (differences at {exported['rate']:g} Hz from rest): "
                  f"largest share of each limit: {peaks}")
        for path in figures:
            print(f"  figure {path}")
        if animation:
            print(f"  animation {animation}")
    if failed:
        if args.export is None:
            export_note = ""
        elif exported is None:
            export_note = f"; --export {args.export} was not written (--export-failed writes it anyway)"
        else:
            export_note = f"; --export {args.export} was written anyway (--export-failed): do not send it to a robot"
        print(
            f"{PROG}: warning: {args.task}: the plan fails its dense checks ({'; '.join(failed)}): "
            f"do not run it; try more gridpoints, or limits and forces of less extreme scale{export_note}",
            file=sys.stderr,
        )
        return EXIT_CHECKS
    return EXIT_OK


def _verify(args: argparse.Namespace) -> int:
    from .analysis.perturbation import Perturbation
    from .analysis.verdict import diverging, failed_verification, refined, step_check

    model_error = {"payload": args.payload, "mass_scale": args.mass_scale, "approach_error": args.approach_error,
                   "tilt": args.tilt, "friction": args.friction}
    if args.robustness and model_error != {"payload": 0.0, "mass_scale": 1.0, "approach_error": 0.0, "tilt": 0.0,
                                           "friction": None}:
        raise UsageError(
            "--robustness runs its own grid of model errors: drop --payload, --mass-scale, --approach-error, --tilt "
            "and --friction (--controller and its gains set the controller it runs)"
        )
    if args.robustness and (args.plot is not None or args.animate is not None):
        raise UsageError("--robustness prints a table only: drop --plot and --animate, or run without --robustness")
    if args.jobs is not None and not args.robustness:
        raise UsageError("--jobs runs --robustness's grid in worker processes: add --robustness, or drop --jobs")
    _check_controller_options(args)
    task = _read_checked(args, {})
    simulate = _engine(args, task)
    plan = _plan_task(args, task)
    if args.robustness:
        return _robustness(args, plan)
    tolerances = {key: TOLERANCES[key] if value is None else value for key, value in (
        ("path_deviation", args.max_deviation), ("force_error", args.max_force_error),
        ("penetration", args.max_penetration), ("touchdown_speed", args.max_touchdown_speed))}
    perturbation = Perturbation(**model_error)
    controller = _controller(args, plan, task)
    margin = plan.summary()["margin"]
    reports = []

    def simulated(setting: dict[str, int] | None):
        simulation = simulate(plan, perturbation, controller) if setting is None else simulate(
            plan, perturbation, controller, refine=setting["refine"])
        return simulation, simulation.report()

    guarded = diverging(simulated)  # a divergence: a run that failed (no simulation), judged as the others

    def run(setting: dict[str, int] | None = None):
        simulation, report = guarded(setting)
        reports.append({**report, "margin": margin})  # max_torque_ratio: of the real limits
        return simulation, reports[-1]

    # a failed run again with twice the steps: the simulator's own error falls, a plan's failure stays
    check = step_check((*run(), {"refine": args.refine}), run, refined, tolerances)
    simulation, report = check.simulations[check.chosen], reports[check.chosen]
    failed = failed_verification(report, tolerances)
    rigid = args.engine == "rigid"
    figures = _figures(plan, args.plot, simulation if rigid else None)
    animation = _animation(plan, args, simulation if rigid else None)
    if args.json:
        extra = {**({"figures": figures} if figures else {}), **({"animation": animation} if animation else {})}
        print(json.dumps({**report, "tolerances": tolerances, "failed": failed, "step_check": check.as_dict(),
                          "plan": plan.summary(), **extra}))
    else:
        print(format_simulation(report, str(args.task)))
        if controller == _preset_impedance(task):  # the default, not a PD the options gave
            print(f"  controller: the joint impedance of [limits] preset = \"{task.preset}\", as `run` streams the "
                  "plan on the arm (docs/robot.md); --kp 0 --kd 0 for the plan's torques alone")
        for path in figures:
            print(f"  figure {path}")
        if animation:
            print(f"  animation {animation}")
        if len(check.runs) > 1:
            print(f"  steps checked ({check.verdict.replace('_', ' ')}): {_figure_changes(args, check, reports)}")
    if check.verdict == "integration_error":
        _note_integration_error(args, check, reports)
    elif check.verdict == "not_converged":
        _warn_not_converged(args, check, reports)
        return EXIT_CHECKS
    if failed:
        _warn_failed(args, failed, check, reports)
        return EXIT_CHECKS
    return EXIT_OK


def _check_controller_options(args: argparse.Namespace) -> None:
    """Each controller's options only with it: --kp/--kd with pd, the impedance's with impedance or force."""
    name = args.controller or "pd"
    if name != "pd" and (args.kp is not None or args.kd is not None):
        raise UsageError(f"--kp/--kd are the joint PD's gains: drop them, or use --controller pd (not {name})")
    if name == "pd" and (args.stiffness or args.damping):
        raise UsageError("--stiffness/--damping are the impedance's: add --controller impedance or force")
    force_options = {"--force-kp": args.force_kp, "--force-ki": args.force_ki, "--force-noise": args.force_noise,
                     "--force-lag": args.force_lag}
    given = [option for option, value in force_options.items() if value is not None]
    if given and name != "force":
        raise UsageError(f"{', '.join(given)} set the force loop: add --controller force")


def _controller(args: argparse.Namespace, plan: ContourPlan, task=None):
    """The controller the options ask for; without any, the arm's own (the task's preset's joint impedance)."""
    from .analysis.controller import JointPD

    name = args.controller or "pd"
    if name == "pd":
        arm = _preset_impedance(task) if args.controller is None and args.kp is None and args.kd is None else None
        if arm is not None:
            return arm
        return JointPD(args.kp or 0.0, args.kd or 0.0)
    from .analysis.gains import impedance_gains

    gains = impedance_gains(plan.joint_path.robot).overridden(args.stiffness, args.damping)
    if name == "impedance":
        from .analysis.impedance import CartesianImpedance

        return CartesianImpedance(gains)
    from .analysis.force_control import FORCE_KI, FORCE_KP, ForceControl
    from .analysis.force_sensor import ForceSensor

    sensor = ForceSensor(args.force_noise or 0.0, args.force_lag or 0.0)
    return ForceControl(gains, FORCE_KP if args.force_kp is None else args.force_kp,
                        FORCE_KI if args.force_ki is None else args.force_ki, sensor=sensor)


def _preset_impedance(task):
    """The joint PD of the task's preset's joint impedance (``run``'s gains on a Franka), or None without one."""
    if task is None or task.preset is None:
        return None
    from .analysis.controller import JointPD
    from .constraints.presets import preset

    arm = preset(task.preset)
    if arm.stiffness is None:
        return None
    return JointPD(tuple(arm.stiffness.tolist()), tuple(arm.damping.tolist()))


def _warn_failed(args: argparse.Namespace, failed: list[str], check=None, reports=()) -> None:
    same = ""
    if check is not None and len(check.runs) > 1:  # re-run with more steps: the failure stayed
        # a run that diverged first and failed once finite: the finite runs' failure is what settled it
        stayed = "; ".join(check.runs[-1]["failed"]) if check.runs[0].get("diverged_at") is not None else "the same"
        same = f" ({stayed} with {_option(args, reports[-1])}: not the simulator's integration error)"
    print(
        f"{PROG}: warning: {args.task}: the simulated run leaves verify's tolerances ({'; '.join(failed)}){same}: "
        "do not run this plan as it is on a real arm; see docs/verification.md",
        file=sys.stderr,
    )


def _note_integration_error(args: argparse.Namespace, check, reports: list[dict]) -> None:
    """The run as asked failed by its own integration error: said, with the steps that pass."""
    asked, passing = _option(args, reports[0]), _option(args, reports[check.chosen])
    print(
        f"{PROG}: note: {args.task}: with {asked} the simulated run left verify's tolerances "
        f"({'; '.join(check.runs[0]['failed'])}) by the simulator's own integration error, not the plan's: with "
        f"{passing} it passes ({_figure_changes(args, check, reports)}); the figures above are of that run "
        f"(give {passing} to verify this plan at once); see docs/verification.md",
        file=sys.stderr,
    )


def _warn_not_converged(args: argparse.Namespace, check, reports: list[dict]) -> None:
    """The runs still change with the steps: they judge the simulator as much as the plan, so neither is blamed;
    what to try is said."""
    more = _steps_option(reports[-1].get("integrator"), 2 * check.runs[-1]["setting"]["refine"])
    print(
        f"{PROG}: warning: {args.task}: the simulated run leaves verify's tolerances "
        f"({'; '.join(check.runs[0]['failed'])}), but its figures still change with the steps "
        f"({_figure_changes(args, check, reports)}): the simulation has not converged, so it judges neither this "
        f"plan nor its own steps; verify again with {more}, or a finer grid (--gridpoints), before running it; "
        "see docs/verification.md",
        file=sys.stderr,
    )


def _engine(args: argparse.Namespace, task):
    """The simulation the --engine option names, as a function (plan, perturbation, controller) -> simulation;
    ``refine``: every interval's steps that many times (the options' --refine by default)."""

    def steps(refine: int | None) -> dict[str, int]:
        k = refine or args.refine
        return {} if k == 1 else {"refine": k}  # 1 is each engine's default: passed only where it is not

    if args.engine == "mujoco":
        from .analysis.mujoco_engine import simulate_mujoco

        return lambda plan, perturbation, controller=None, refine=None: simulate_mujoco(
            task, plan, perturbation, controller=controller, **steps(refine))
    from .analysis.simulate import simulate_plan

    return lambda plan, perturbation, controller=None, refine=None: simulate_plan(
        plan, args.substeps, args.baumgarte, perturbation, controller, **steps(refine))


def _digits(values: list[float]) -> int:
    """Significant digits, 3 to 9, that tell the different ``values`` apart (a torque ratio of 1.00078 and one of
    1.0000426: 5)."""
    distinct = len(set(values))
    return next((d for d in range(3, 10) if len({f"{v:.{d}g}" for v in values}) == distinct), 9)


def _steps_option(integrator: dict | None, refine: int) -> str:
    """The option that gives a run ``refine`` times the steps of the rigid ``integrator`` report given (any of
    its runs): ``--substeps M`` where substeps set every interval's count (no stiff term took more), else
    ``--refine K`` (MuJoCo: no such report)."""
    if integrator and integrator["most_steps_per_interval"] == integrator["steps_per_interval"] * integrator["refine"]:
        return f"--substeps {integrator['steps_per_interval'] * refine}"
    return f"--refine {refine}"  # with the options given: it multiplies what they give


def _option(args: argparse.Namespace, report: dict) -> str:
    """The option that gives a run's steps (:func:`_steps_option`)."""
    integrator = report.get("integrator")
    return _steps_option(integrator, integrator["refine"] if integrator else report["engine"]["refine"])


def _figure_changes(args: argparse.Namespace, check, reports: list[dict]) -> str:
    """What the failing figures of each run were, as asked and with more steps: ``path deviation 0.0143 m at
    --substeps 4, 9.25e-05 m at --substeps 8``."""
    from .analysis.verdict import BOUNDED, EVENTS

    return _changes(check.runs, [_option(args, report) for report in reports], BOUNDED, tuple(EVENTS))


def _changes(runs: list[dict], options: list[str], bounded: dict, events: tuple[str, ...]) -> str:
    """Each figure the first of step_check's ``runs`` fails, at each run's steps (``options``), and the runs
    that show an event (``bounded``, ``events``: the criteria's)."""
    from .analysis.verdict import DIVERGED, shows

    first, parts = runs[0], []
    for key, label, unit in bounded.values():
        if first[key] is None or not any(f.startswith(label + " ") for f in first["failed"]):
            continue
        unit = f" {unit}" if unit else ""
        digits = _digits([run[key] for run in runs if run[key] is not None])
        parts.append(f"{label} " + ", ".join(
            (f"{run[key]:.{digits}g}{unit}" if run[key] is not None else "diverged") + f" at {option}"
            for run, option in zip(runs, options)))
    shown = [option for run, option in zip(runs, options)
             if any(shows(run, event) for event in events if event != DIVERGED)]
    if shown:
        parts.append("contact lost or missed at " + ", ".join(shown))
    diverged = [f"t = {run[DIVERGED]:.4f} s at {option}" for run, option in zip(runs, options) if shows(run, DIVERGED)]
    if diverged:
        parts.append("diverged at " + ", ".join(diverged))
    return "; ".join(parts) or ", ".join(options)


def _robustness(args: argparse.Namespace, plan: ContourPlan) -> int:
    """verify --robustness: the grid of ROBUSTNESS_CASES under the controller(s) asked for, each run checked with
    more steps where it fails (step_check); a run that fails as the plan's, or has not converged, fails."""
    from .analysis.controller import JointPD
    from .batch.robustness import RobustnessJob, run_grid

    criteria = {key: CRITERIA[key] if value is None else value for key, value in (
        ("force_error", args.max_force_error), ("touchdown_speed", args.max_touchdown_speed),
        ("tangential_deviation", args.max_deviation), ("torque_ratio", None))}
    if args.controller is None:  # the plan's torques alone, and with a joint PD
        pd = (args.kp or 0.0, args.kd or 0.0) if args.kp or args.kd else ROBUSTNESS_PD
        controllers = [JointPD(), JointPD(*pd)]
    else:
        controllers = [_controller(args, plan)]
    options = {"gridpoints": args.gridpoints, "rest_at_kinks": not args.no_rest, "engine": args.engine,
               "substeps": args.substeps, "baumgarte": args.baumgarte, "refine": args.refine}
    jobs = RobustnessJob.grid(str(args.task), options, controllers, criteria)
    runs = run_grid(jobs, args.jobs, plan)
    unsettled = [run for run in runs if _verdict(run) == "not_converged"]
    failed = [f"{run['case']}, {run['controller']}: {'; '.join(run['failed'])}" for run in runs
              if run["failed"] and _verdict(run) != "not_converged"]
    if args.json:
        print(json.dumps({"engine": args.engine, "robustness": runs, "criteria": criteria, "failed": failed,
                          "not_converged": [f"{run['case']}, {run['controller']}" for run in unsettled],
                          "plan": plan.summary()}))
    else:
        print(format_robustness(runs, str(args.task), args.engine, criteria, plan.summary()["margin"]))
    _grid_steps_notes(args, runs)
    if failed:
        print(
            f"{PROG}: warning: {args.task}: {len(failed)} of {len(runs)} runs of the robustness grid break the process "
            f"criteria (first: {failed[0]}); see docs/verification.md",
            file=sys.stderr,
        )
    return EXIT_CHECKS if failed or unsettled else EXIT_OK


def _verdict(run: dict) -> str:
    """A row's step_check verdict (``"passed"`` where the row has no account)."""
    return run.get("step_check", {}).get("verdict", "passed")


def _row_changes(run: dict) -> str:
    """A row's failing figures at each of its runs' steps (:func:`_changes` under the process criteria)."""
    from .analysis.robustness import CRITERIA_FIGURES, PROCESS_EVENTS

    runs = run["step_check"]["runs"]
    options = [_steps_option(run["integrator"], r["setting"]["refine"]) for r in runs]
    return _changes(runs, options, CRITERIA_FIGURES, PROCESS_EVENTS)


def _grid_steps_notes(args: argparse.Namespace, runs: list[dict]) -> None:
    """The grid's runs that failed by the simulator's own integration error (a note: their rows are of the runs
    that pass) and those that have not converged (a warning, the plan not blamed), each with its first run."""
    refined = [run for run in runs if _verdict(run) == "integration_error"]
    unsettled = [run for run in runs if _verdict(run) == "not_converged"]
    if refined:
        first, most = refined[0], max(run["step_check"]["chosen"]["refine"] for run in refined)
        print(
            f"{PROG}: note: {args.task}: {len(refined)} of {len(runs)} runs of the robustness grid left the process "
            f"criteria by the simulator's own integration error, not the plan's, and pass with more steps (first: "
            f"{first['case']}, {first['controller']}: {_row_changes(first)}); their rows are of the runs that pass "
            f"(give --refine {most} to run every case with those steps at once); see docs/verification.md",
            file=sys.stderr,
        )
    if unsettled:
        first = unsettled[0]
        more = _steps_option(first["integrator"], 2 * first["step_check"]["runs"][-1]["setting"]["refine"])
        print(
            f"{PROG}: warning: {args.task}: {len(unsettled)} of {len(runs)} runs of the robustness grid leave the "
            f"process criteria, but their figures still change with the steps (first: {first['case']}, "
            f"{first['controller']}: {_row_changes(first)}): the simulation has not converged, so they judge neither "
            f"this plan nor their own steps; verify again with {more}, or a finer grid (--gridpoints), before "
            "running it; see docs/verification.md",
            file=sys.stderr,
        )


def _margin_text(margin: dict[str, float]) -> str:
    """A summary's ``margin`` as :meth:`~toppra_contact.constraints.margin.Margin.describe` writes it."""
    from .constraints.margin import Margin

    return Margin(**margin).describe()


def format_robustness(runs: list[dict], name: str, engine: str, criteria: dict,
                      margin: dict[str, float] | None = None) -> str:
    """The --robustness table: one row per run (``torque``: of the real limits, where the plan kept a margin),
    its verdict ``ok``, ``fails``, ``ok at --substeps M`` (passed with those steps) or ``not converged``."""
    within = f"the real limits (planned within margin {_margin_text(margin)})" if margin else "the limits"
    lines = [
        f"{name}: robustness ({engine} engine); criteria: force within {criteria['force_error']:g} from 50 ms after "
        f"entry, contact held, touch-down <= {criteria['touchdown_speed']:g} m/s, sideways <= "
        f"{criteria['tangential_deviation']:g} m, torques within {within}",
        f"  {'model':<16} {'controller':<18} {'deviation m':>11} {'sideways m':>10} {'force err':>10} "
        f"{'touch-down':>10} {'torque':>7} {'contact':<8} verdict",
    ]
    for run in runs:
        contact = "lost" if run["process_contact_lost"] else "missed" if run["contact_missed_at"] is not None else "held"
        contact = "-" if run.get("diverged_at") is not None else contact  # a diverged run: no figures
        cells = [_cell(run[key], width) for key, width in (("max_path_deviation", 11), ("max_tangential_deviation", 10),
                                                            ("process_force_error", 10), ("touchdown_speed", 10),
                                                            ("max_torque_ratio", 7))]
        lines.append(f"  {run['case']:<16} {run['controller']:<18} {' '.join(cells)} {contact:<8} {_row_verdict(run)}")
    return "\n".join(lines)


def _cell(value: float | None, width: int) -> str:
    """A figure of the table, ``-`` where the run has none (it diverged)."""
    return f"{value:>{width}.3g}" if value is not None else f"{'-':>{width}}"


def _row_verdict(run: dict) -> str:
    """A row's verdict: ``ok``, ``fails``, ``ok at --substeps 16`` (passed only with those steps: the rest of the
    row is of that run), ``fails at --substeps 32 (diverged at t = ...)`` (diverged as asked, failing alike once
    finite with those steps) or ``not converged`` (its figures still change with the steps, or it diverges)."""
    verdict = _verdict(run)
    if verdict == "integration_error":
        return f"ok at {_steps_option(run['integrator'], run['step_check']['chosen']['refine'])}"
    if verdict == "not_converged":
        return "not converged"
    if run.get("diverged_at") is not None:  # the plan's once finite: the steps of the runs that settled it
        last = run["step_check"]["runs"][-1]["setting"]["refine"]
        return f"fails at {_steps_option(run['integrator'], last)} (diverged at t = {run['diverged_at']:.4f} s)"
    return "fails" if run["failed"] else "ok"


def _check(args: argparse.Namespace) -> int:
    """``check``: the trajectory against the task's or the preset's limits; 3 with one line naming the first violation."""
    from .analysis.command_check import check_trajectory
    from .task import load_task

    limits = load_task(args.task) if args.task is not None else args.limits
    against = str(args.task) if args.task is not None else args.limits
    result = check_trajectory(args.trajectory, limits)
    if args.json:
        print(json.dumps({**result.to_dict(), "limits": against}))
    else:
        print(format_check(result, against))
    if not result.passed:
        print(
            f"{PROG}: warning: {args.trajectory}: breaks the limits of {against} first at "
            f"{result.first_violation.describe()}: the robot would abort this motion",
            file=sys.stderr,
        )
        return EXIT_CHECKS
    return EXIT_OK


def format_check(result, against: str) -> str:
    """The check's summary: one line per quantity, its peak against its limit."""
    command = " (torque: the command tau - g(q), the robot adds gravity)" if result.gravity_compensated else ""
    verdict = "within" if result.passed else "NOT within"
    lines = [f"{result.source}: {result.rows} rows at {result.rate:.6g} Hz, {verdict} the limits of {against}{command}"]
    for quantity, peak in result.peaks.items():
        lines.append(
            f"  {quantity.replace('_', ' '):<13} peak {peak.ratio:.4f} of the limit ({peak.joint} at t = {peak.t:.6g} s: "
            f"{peak.value:.6g} {peak.unit}, limit {peak.limit:.6g} {peak.unit})"
        )
    for quantity, why in result.unchecked.items():
        lines.append(f"  {quantity.replace('_', ' '):<13} not checked: {why}")
    return "\n".join(lines)


def _error(message: str, exc: Exception, as_json: bool) -> int:
    """Report bad input: one line on stderr and, with --json, one object on stdout; status 2."""
    message = " ".join(message.split())
    print(f"{PROG}: error: {message}", file=sys.stderr)
    if as_json:
        print(json.dumps({"error": message, "type": type(exc).__name__, "status": EXIT_INPUT}))
    return EXIT_INPUT


def _ended(status: int, at_once: bool) -> int:
    """``status``; after a Ctrl-C, with ``at_once``, the process ends now (what was to be written is).

    After a batch on a Dask cluster was stopped, the interpreter's own teardown (Dask's exit
    handlers, the modules' finalizers) took 3 to 5 s on a loaded machine, with nothing left for it
    to do. (Not after a worker pool: its exit handlers release the pool's semaphores.)
    """
    from .interrupts import EXIT_INTERRUPTED

    if status == EXIT_INTERRUPTED and at_once:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``) and return the exit status.

    A command line argparse rejects exits with status 2 (``SystemExit``), as ``--help`` exits with 0.
    """
    own_process = argv is None  # the console script (or python -m): the process ends with the command
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = _parser().parse_args(argv)
    except UsageError as exc:  # exits, as argparse does (and as --help does), not returns
        raise SystemExit(_error(str(exc), exc, _wants_json(argv))) from None
    if args.command in ("batch", "sweep"):
        from .batch.command import run

        return _ended(run(args), own_process and args.cluster is not None)
    if args.command == "run":
        from .drivers.command import run

        return run(args)
    try:
        if args.command == "check":
            return _check(args)
        return _verify(args) if args.command == "verify" else _plan(args)
    except KeyboardInterrupt:
        from .interrupts import interrupted

        return interrupted(f"{args.task}: stopped before it finished; no file is left half-written")
    except BrokenPipeError:
        # the reader went away (`... | head`): not an output file's fault, and nothing left to say.
        # Point stdout at devnull so that the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_PIPE
    except (ToppraContactError, OSError) as exc:
        # one line, and always where: errors found while planning name the task file too
        message = " ".join(str(exc).split())
        if isinstance(exc, OSError):  # reading is checked (TaskError, RobotError): this is writing the output
            message = f"cannot write {exc.filename}: {exc.strerror}; give a writable --out file, --plot directory, --animate file or --export file"
        where = args.trajectory if args.command == "check" else args.task  # the file the command is about
        if not message.startswith(str(where)) and not (args.command == "check" and message.startswith(str(args.task))):
            message = f"{where}: {message}"
        return _error(message, exc, args.json)


#: The commands that plan: :func:`console` imports their dependencies first, with Python's cyclic collector off.
PLANNING_COMMANDS = ("plan", "verify", "batch", "sweep", "run")


def console() -> int:
    """The ``toppra-contact`` command (and ``python -m toppra_contact.cli``): :func:`main` in a process of its own.

    A planning command imports NumPy, SciPy, Pinocchio and toppra (without the matplotlib toppra
    imports: :mod:`._toppra`): a few hundred thousand objects that live as long as the process. Python's cyclic
    collector, run as they are made, traverses them again and again: measured, 0.2 s of the UR5
    wipe's 0.88 s ``plan --json`` (docs/performance.md). So they are imported first with it off,
    then moved out of its sight (``gc.freeze``), and it runs as usual for the command itself.
    ``--help`` and the other commands import nothing more than before.
    """
    import gc

    argv = sys.argv[1:]
    if argv[:1] and argv[0] in PLANNING_COMMANDS and not {"-h", "--help"} & set(argv):
        gc.disable()
        try:
            from .analysis import checks  # noqa: F401  (the dense checks, and NumPy, Pinocchio, toppra)
            from .planning import planner  # noqa: F401  (the planner and its constraints)
        except ImportError:
            pass  # main reports a broken installation as it always has
        finally:
            gc.freeze()
            gc.enable()
    return main()


if __name__ == "__main__":
    sys.exit(console())
