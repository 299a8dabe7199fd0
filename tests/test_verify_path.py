"""verify's own path in the CLI: which options go together, what reaches the simulation, the warning.

Written for the mutants of ``cli._verify``, ``cli._engine``, ``cli._controller`` and
``cli._check_controller_options`` that survived the mutation-testing subset (docs/development.md,
"Score"). The expected values are the options given and the rules of docs/usage.md and
docs/verification.md; the simulations themselves are stubbed where only what reaches them is checked.
"""

from __future__ import annotations

import json

import pytest

from toppra_contact import cli
from toppra_contact.cli import main

from .conftest import SIGMA

CASE2 = str(SIGMA / "case2.toml")


class _Stop(BaseException):
    """Raised by the stubs below to end a run once they have seen what they record."""


def _status(argv: list[str]) -> int:
    """``main``'s exit status, returned or raised (argparse's errors exit, verify's own return)."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code


@pytest.mark.parametrize("options, fragment", [
    (["--robustness", "--plot", "figures"], "--robustness prints a table only"),
    (["--robustness", "--animate", "run.html"], "--robustness prints a table only"),
    (["--jobs", "2"], "--jobs runs --robustness's grid"),
    (["--robustness", "--tilt", "0.01"], "--robustness runs its own grid"),
    (["--controller", "impedance", "--kp", "10"], "--kp/--kd are the joint PD's gains"),
    (["--controller", "force", "--kd", "1"], "--kp/--kd are the joint PD's gains"),
    (["--stiffness", "100"], "--stiffness/--damping are the impedance's"),
    (["--controller", "pd", "--damping", "10"], "--stiffness/--damping are the impedance's"),
    (["--controller", "impedance", "--force-lag", "0.01"], "--force-lag set the force loop"),
    (["--force-kp", "1", "--force-noise", "0"], "--force-kp, --force-noise set the force loop"),
])
def test_options_that_do_not_go_together_are_usage_errors(options: list[str], fragment: str, monkeypatch,
                                                           capsys) -> None:
    """docs/usage.md and docs/verification.md: each controller's options only with it, --robustness without model
    errors or figures, --jobs only with --robustness. Exit 2 with the reason, before any simulation (stubbed: a
    run that gets that far has missed the error)."""
    monkeypatch.setattr(cli, "_robustness", lambda args, plan: 0)
    monkeypatch.setattr(cli, "_engine", lambda args, task: lambda *run: 0)
    assert _status(["verify", CASE2, *options]) == 2 and fragment in capsys.readouterr().err


@pytest.mark.parametrize("options", [
    ["--kp", "10", "--kd", "1"], ["--controller", "impedance", "--stiffness", "100"],
    ["--controller", "force", "--force-kp", "2", "--force-lag", "0.01"], ["--payload", "0.1"],
])
def test_options_that_go_together_reach_the_simulation(options: list[str], monkeypatch) -> None:
    """The same rules the other way round: a controller's own options, a model error without --robustness, are
    accepted and reach the simulation (stubbed: it stops the run once called)."""
    reached = []

    def stop(args, task):
        reached.append(args)
        raise _Stop

    monkeypatch.setattr(cli, "_engine", stop)
    with pytest.raises(_Stop):
        cli._verify(cli._parser().parse_args(["verify", CASE2, "--gridpoints", "50", *options]))
    assert len(reached) == 1


def test_robustness_gets_the_options_and_the_plan(monkeypatch) -> None:
    """``verify --robustness [--jobs N]`` with no model error given hands its options and the task's plan to the
    robustness grid (stubbed here: its table is tests/test_verify_feedback.py's) and returns its status."""
    seen = []

    def grid(args, plan):
        seen.append((args, plan))
        return 3

    monkeypatch.setattr(cli, "_robustness", grid)
    assert main(["verify", CASE2, "--gridpoints", "50", "--robustness", "--jobs", "2"]) == 3
    (args, plan), = seen
    assert args.robustness and args.jobs == 2 and plan.tf > 0


def test_the_simulation_gets_the_perturbation_the_controller_and_the_integrator(monkeypatch, capsys) -> None:
    """What verify hands the rigid engine: --substeps, --baumgarte, the model errors given and the controller
    asked for, each as given on the command line (docs/usage.md); and the report names them back."""
    from toppra_contact.analysis import simulate

    calls = []
    real = simulate.simulate_plan

    def spy(plan, substeps, baumgarte, perturbation, controller, refine=1):
        calls.append((substeps, baumgarte, perturbation, controller, refine))
        return real(plan, substeps, baumgarte, perturbation, controller, refine=refine)

    monkeypatch.setattr(simulate, "simulate_plan", spy)
    status = main(["verify", CASE2, "--gridpoints", "100", "--substeps", "6", "--baumgarte", "7", "--kp", "3",
                   "--kd", "0.5", "--payload", "0.01", "--json"])
    report = json.loads(capsys.readouterr().out)
    (substeps, baumgarte, perturbation, controller, refine), *again = calls
    assert (substeps, baumgarte, perturbation.payload, refine) == (6, 7.0, 0.01, 1)
    assert (controller.kp, controller.kd) == (3.0, 0.5)
    # a failed run is re-run with twice the steps, all else as given (docs/verification.md, "its own steps")
    assert [call[4] for call in again] == [2**k for k in range(1, len(again) + 1)]
    assert all(call[:4] == (substeps, baumgarte, perturbation, controller) for call in again)
    chosen = report["step_check"]["chosen"]["refine"]
    assert report["integrator"]["steps_per_interval"] == 6 and report["integrator"]["baumgarte_omega"] == 7.0
    assert report["integrator"]["refine"] == chosen
    assert chosen == 1 or report["step_check"]["verdict"] == "integration_error"
    assert status in (0, 3) and report["perturbation"]["payload"] == 0.01
    assert "animation" not in report and "figures" not in report  # docs/usage.md: only with --animate, --plot


@pytest.mark.parametrize("name", ["impedance", "force"])
def test_the_cartesian_controllers_get_their_gains(name: str, monkeypatch) -> None:
    """--stiffness/--damping override the robot's impedance (docs/verification.md); the force loop takes
    --force-kp/--force-ki (defaults FORCE_KP, FORCE_KI) and a sensor of --force-noise/--force-lag (default 0, 0)."""
    from toppra_contact.analysis.force_control import FORCE_KI, FORCE_KP, ForceControl
    from toppra_contact.analysis.impedance import CartesianImpedance

    made = []
    monkeypatch.setattr(cli, "_engine", lambda args, task: lambda plan, perturbation, controller: made.append(
        controller) or (_ for _ in ()).throw(_Stop))
    options = ["--controller", name, "--stiffness", "300,30", "--damping", "40,4"]
    with pytest.raises(_Stop):
        main(["verify", CASE2, "--gridpoints", "50", *options])
    extra = ["--force-kp", "2", "--force-ki", "30", "--force-noise", "0.2", "--force-lag", "0.02"]
    if name == "force":
        with pytest.raises(_Stop):
            main(["verify", CASE2, "--gridpoints", "50", *options, *extra])
    controller = made[0]
    assert type(controller) is {"impedance": CartesianImpedance, "force": ForceControl}[name]
    gains = controller.gains
    assert (gains.translation, gains.rotation, gains.translation_damping, gains.rotation_damping) == (
        300.0, 30.0, 40.0, 4.0)
    if name == "force":
        assert (controller.kp, controller.ki) == (FORCE_KP, FORCE_KI)
        assert (controller.sensor.noise, controller.sensor.lag) == (0.0, 0.0)
        given = made[1]
        assert (given.kp, given.ki, given.sensor.noise, given.sensor.lag) == (2.0, 30.0, 0.2, 0.02)
        assert given.gains.translation == 300.0


def test_a_run_beyond_a_tolerance_warns_and_exits_3(capsys) -> None:
    """docs/verification.md: a figure beyond its --max-* tolerance fails the run: exit 3, the report's "failed"
    names it, stderr warns about the task; the text report names the task. 1e-15 m of path deviation is below
    what an RK4 run of case 2 reaches (tests/test_verify_feedback.py: it reports more than 1e-18 m)."""
    status = main(["verify", CASE2, "--gridpoints", "100", "--max-deviation", "1e-15", "--max-force-error", "0.5"])
    out, err = capsys.readouterr()
    assert status == 3 and CASE2 in out.splitlines()[0]
    assert f"{CASE2}: the simulated run leaves verify's tolerances (path deviation" in err
    assert "> 1e-15 m" in err
    status = main(["verify", CASE2, "--gridpoints", "100", "--max-deviation", "1e-15", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert status == 3 and report["tolerances"]["path_deviation"] == 1e-15
    assert report["failed"][0].startswith("path deviation")


def test_the_task_is_read_once(monkeypatch) -> None:
    """``_read_checked``'s rule: verify reads the task once, checks its outputs against it, and plans that same
    task (a second ``load_task`` would read a file that may have changed since)."""
    from toppra_contact import task as task_module

    def second_read(*args, **kwargs):
        raise _Stop("the task was read a second time")

    monkeypatch.setattr(task_module, "load_task", second_read)
    planned = []
    monkeypatch.setattr(cli, "_engine", lambda args, task: lambda plan, *run: planned.append(plan) or 0)
    with pytest.raises(AttributeError):  # the stub's simulation has no report: the run ends there
        cli._verify(cli._parser().parse_args(["verify", CASE2, "--gridpoints", "50"]))
    assert len(planned) == 1 and planned[0].tf > 0


def test_animate_draws_the_simulated_robot_and_json_names_only_what_was_written(tmp_path, monkeypatch,
                                                                                  capsys) -> None:
    """docs/usage.md: ``--animate FILE.html`` shows, with verify, the simulated robot over the planned one;
    ``--json`` has ``animation`` with --animate and ``figures`` only with --plot. The page's writer is stubbed:
    what it is handed is checked (the page itself: tests/test_animation.py)."""
    from toppra_contact.analysis.simulate import Simulation
    from toppra_contact.planning import animation

    handed = []

    def page(plan, path, simulation, title):
        handed.append((plan, path, simulation, title))
        return path

    monkeypatch.setattr(animation, "animate_plan", page)
    out = tmp_path / "run.html"
    assert main(["verify", CASE2, "--gridpoints", "100", "--animate", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (plan, path, simulation, title), = handed
    assert path == out and isinstance(simulation, Simulation) and title.startswith(f"{CASE2}: tf = ")
    assert plan.tf == report["plan"]["tf"]
    assert report["animation"] == str(out) and "figures" not in report
    assert main(["verify", CASE2, "--gridpoints", "100", "--animate", str(out)]) == 0
    assert f"  animation {out}" in capsys.readouterr().out.splitlines()


def test_plot_prints_each_figure_written(tmp_path, monkeypatch, capsys) -> None:
    """docs/usage.md: ``verify --plot DIR`` writes the plan's figures (their content: tests/test_figures.py); the
    text report lists each one as ``  figure PATH``. The drawing is stubbed: the paths it returns are listed."""
    from types import SimpleNamespace

    from toppra_contact.analysis import figures

    from toppra_contact.analysis.simulate import Simulation

    drawn = []

    def draw(plan, directory, simulation):
        drawn.append((plan, simulation))
        return {name: SimpleNamespace(path=directory / f"{name}.png") for name in figures.FIGURES}

    monkeypatch.setattr(figures, "plot_plan", draw)
    assert main(["verify", CASE2, "--gridpoints", "100", "--plot", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    written = [f"{tmp_path / name}.png" for name in figures.FIGURES]
    assert [line for line in lines if line.startswith("  figure ")] == [f"  figure {path}" for path in written]
    assert main(["verify", CASE2, "--gridpoints", "100", "--plot", str(tmp_path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["figures"] == written
    for plan, simulation in drawn:  # docs/usage.md: the figures of the plan, with the simulated run in them
        assert plan.tf == report["plan"]["tf"] and isinstance(simulation, Simulation)


def test_the_mujoco_engine_gets_the_task_the_plan_the_model_error_and_the_controller(monkeypatch) -> None:
    """``--engine mujoco`` (docs/verification.md): MuJoCo's model is built from the task as read, and runs the
    plan under the model errors and controller given. MuJoCo itself is stubbed (its runs:
    tests/test_verify_mujoco.py), so this runs without it."""
    from toppra_contact import load_task
    from toppra_contact.analysis import mujoco_engine

    handed = []

    def engine(task, plan, perturbation, controller=None):
        handed.append((task, plan, perturbation, controller))
        raise _Stop

    monkeypatch.setattr(mujoco_engine, "simulate_mujoco", engine)
    with pytest.raises(_Stop):
        main(["verify", CASE2, "--gridpoints", "50", "--engine", "mujoco", "--payload", "0.02", "--kp", "4"])
    (task, plan, perturbation, controller), = handed
    assert task.source == load_task(CASE2).source and task.urdf == load_task(CASE2).urdf and plan.tf > 0
    assert perturbation.payload == 0.02 and controller.kp == 4.0


def test_mujocos_run_is_not_drawn_in_the_figures_or_the_page(tmp_path, monkeypatch, capsys) -> None:
    """docs/usage.md: ``--plot`` and ``--animate`` draw the rigid engine's run only; with ``--engine mujoco``
    they are handed no simulation (the plan alone), while the report is MuJoCo's. MuJoCo is stubbed with a
    real simulation of the plan, so that only the engine's name can keep it out of the drawings."""
    from toppra_contact.analysis import figures, mujoco_engine
    from toppra_contact.analysis.simulate import simulate_plan
    from toppra_contact.planning import animation

    handed = []
    monkeypatch.setattr(mujoco_engine, "simulate_mujoco",
                        lambda task, plan, perturbation, controller=None: simulate_plan(plan, 2, 5.0, perturbation, controller))
    monkeypatch.setattr(figures, "plot_plan", lambda plan, directory, simulation: handed.append(("plot", simulation)) or {})
    monkeypatch.setattr(animation, "animate_plan",
                        lambda plan, path, simulation, title: handed.append(("page", simulation)) or path)
    page = tmp_path / "run.html"
    argv = ["verify", CASE2, "--gridpoints", "50", "--plot", str(tmp_path), "--animate", str(page), "--json"]
    assert main([*argv, "--engine", "mujoco"]) == 0
    assert json.loads(capsys.readouterr().out)["animation"] == str(page)
    assert handed == [("plot", None), ("page", None)]
    handed.clear()
    assert main(argv) == 0  # the rigid engine's run is drawn
    capsys.readouterr()
    assert [kind for kind, _ in handed] == ["plot", "page"] and all(sim is not None for _, sim in handed)


def test_without_controller_options_the_presets_joint_impedance_runs_and_is_named(monkeypatch, capsys) -> None:
    """docs/usage.md, verify: with no controller option a task whose preset gives a joint impedance is simulated
    under it (the arm's own gains, as `run` streams the plan), and the text report says so in a line of its own;
    with --kp/--kd given, that PD runs and the line is not printed. Case 2's robot has no preset: its impedance is
    stood in here by a joint PD of 40 N/m and 6 N s/m per joint (the real presets' gains: test_verify_options.py),
    given for the task verify read and None without a task, as ``_preset_impedance`` gives them."""
    from toppra_contact.analysis import simulate
    from toppra_contact.analysis.controller import JointPD

    arm = JointPD((40.0, 40.0), (6.0, 6.0))
    read = []
    real_read = cli._read_checked

    def read_checked(args, outputs):
        read.append(real_read(args, outputs))
        return read[-1]

    monkeypatch.setattr(cli, "_read_checked", read_checked)
    monkeypatch.setattr(cli, "_preset_impedance", lambda task: arm if task is not None and task is read[-1] else None)
    calls = []
    real = simulate.simulate_plan

    def spy(plan, substeps, baumgarte, perturbation, controller):
        calls.append(controller)
        return real(plan, substeps, baumgarte, perturbation, controller)

    monkeypatch.setattr(simulate, "simulate_plan", spy)
    assert main(["verify", CASE2, "--gridpoints", "50"]) in (0, 3)
    out = capsys.readouterr().out
    assert calls == [arm]
    named = [line for line in out.splitlines() if line.startswith("  controller: ")]
    assert named == ['  controller: the joint impedance of [limits] preset = "None", as `run` streams the plan on '
                     "the arm (docs/robot.md); --kp 0 --kd 0 for the plan's torques alone"]
    assert main(["verify", CASE2, "--gridpoints", "50", "--kp", "3", "--kd", "0.5"]) in (0, 3)
    out = capsys.readouterr().out
    assert calls[1] == JointPD(3.0, 0.5) and "  controller: " not in out
