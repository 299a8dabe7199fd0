"""What the rigid engine refuses, and that it says why: settings it cannot take, gains too stiff for any
number of RK4 steps, a run that diverges.

docs/errors.md's SolverError row: ``verify`` gains too stiff for the plan's intervals (more than
:data:`~toppra_contact.analysis.simulate.MAX_STEPS` RK4 steps in an interval) are refused, naming the
term. A gain so large that the step count is inf, NaN or beyond an int (kp = 1e100, omega = 1e300, a
sensor lag of 1e-300 s) once slipped past that test (a NaN compares false) and the garbage count ended
in "the path leaves the robot's workspace" at s = nan, after a RuntimeWarning. The runs here are on
SIGMA's Case 1 at 100 gridpoints, with warnings as errors: a refusal is one line, status 2, no warning.
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from toppra_contact import SolverError, load_task, plan_contour, simulate_plan
from toppra_contact.analysis import simulate
from toppra_contact.analysis.controller import JointPD
from toppra_contact.analysis.force_control import ForceControl
from toppra_contact.analysis.force_sensor import ForceSensor
from toppra_contact.analysis.gains import ImpedanceGains
from toppra_contact.analysis.impedance import CartesianImpedance
from toppra_contact.analysis.perturbation import Perturbation
from toppra_contact.cli import main

from .conftest import SIGMA

GRIDPOINTS = 100


@pytest.fixture(scope="module")
def base_toml(tmp_path_factory) -> str:
    """robots/sigma/case1.toml with ``[solver] gridpoints = 100``, its URDF by absolute path."""
    text = (SIGMA / "case1.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    path = tmp_path_factory.mktemp("refusals") / "base.toml"
    path.write_text(text + f"\n[solver]\ngridpoints = {GRIDPOINTS}\n")
    return str(path)


@pytest.fixture(scope="module")
def base_plan():
    return plan_contour(dataclasses.replace(load_task(SIGMA / "case1.toml"), gridpoints=GRIDPOINTS))


def _refusal(capsys, *argv: str) -> str:
    """verify's one-line error (status 2, argparse's or verify's own) for ``argv``."""
    try:
        status = main(["verify", *argv])
    except SystemExit as exit_:  # argparse's rejections exit
        status = exit_.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and "Warning" not in err and "nan" not in err, err
    return err


# gains too stiff for the RK4 steps, however large


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("options, cause, remedy", [
    (["--kp", "1e8", "--kd", "0"], "the joint PD (kp = 1e+08, kd = 0) is too stiff", "smaller gains (--kp, --kd)"),
    (["--kp", "1e100", "--kd", "0"], "the joint PD (kp = 1e+100, kd = 0) is too stiff", "smaller gains (--kp, --kd)"),
    (["--kp", "1e308", "--kd", "1e308"], "the joint PD (kp = 1e+308, kd = 1e+308) is too stiff",
     "smaller gains (--kp, --kd)"),
    (["--baumgarte", "1e300"], "the Baumgarte term (omega = 1e+300 1/s) is too stiff", "a smaller omega (--baumgarte)"),
    (["--controller", "impedance", "--stiffness", "1e300"], "the impedance controller (stiffness 1e+300 N/m",
     "smaller gains (--stiffness, --damping)"),
    (["--controller", "force", "--stiffness", "1e300"], "the force controller's impedance (stiffness 1e+300 N/m",
     "smaller gains (--stiffness, --damping)"),
    (["--controller", "force", "--force-lag", "1e-300"], "the force loop's sensor filter (lag = 1e-300 s",
     "a longer lag (--force-lag)"),
])
def test_any_gain_too_stiff_for_the_steps_is_refused_naming_it(base_toml, capsys, options, cause, remedy) -> None:
    """1e8 was refused before; 1e100 and beyond made a NaN or an int-overflowing step count, passed the
    MAX_STEPS test and ended in a workspace error at s = nan. Each now names its term and what to lower."""
    err = _refusal(capsys, base_toml, *options)
    assert cause in err and f"(at most {simulate.MAX_STEPS}); use {remedy}" in err
    assert "RK4 steps in an interval of" in err and err.rstrip().endswith("or a finer grid (--gridpoints)")


@pytest.mark.filterwarnings("error")
def test_a_mode_beyond_floating_point_is_refused_in_words(base_toml, capsys) -> None:
    """A lag of 1e-320 s puts the filter's pole at (1 + kp) / lag = inf: no count to print, and none is."""
    err = _refusal(capsys, base_toml, "--controller", "force", "--force-lag", "1e-320")
    assert "the force loop's sensor filter" in err and "its fastest mode, above 1.8e+308 1/s" in err
    assert "than floating point can count" in err and "inf" not in err


@pytest.mark.filterwarnings("error")
def test_too_many_substeps_name_the_substeps_not_the_baumgarte_term(base_toml, capsys) -> None:
    """--substeps beyond MAX_STEPS was blamed on the Baumgarte term ("its fastest mode, 0 1/s"): the cause
    is the substeps themselves, refused before the run."""
    err = _refusal(capsys, base_toml, "--substeps", "100000000", "--gridpoints", "10")
    assert "substeps = 100000000 is more RK4 steps per interval than the 2000 an interval may take" in err
    assert "give at most 2000 (--substeps)" in err and "Baumgarte" not in err and "too stiff" not in err


def test_the_most_substeps_are_taken(base_plan) -> None:
    """MAX_STEPS itself is allowed: the bound is on more."""
    sim = simulate_plan(base_plan, substeps=simulate.MAX_STEPS, until=0.01)
    assert sim.report()["integrator"]["steps_per_interval"] == simulate.MAX_STEPS


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("settings, cause", [
    ({"baumgarte": 1e300}, "the Baumgarte term (omega = 1e+300 1/s) is too stiff"),
    ({"controller": JointPD(1e100, 0.0)}, "the joint PD (kp = 1e+100, kd = 0) is too stiff"),
    ({"perturbation": Perturbation(kp=1e100)}, "the joint PD (kp = 1e+100, kd = 0) is too stiff"),
    ({"controller": ForceControl(sensor=ForceSensor(lag=1e-300))}, "the force loop's sensor filter (lag = 1e-300 s"),
    ({"controller": CartesianImpedance(ImpedanceGains(1e300, 0.0, 100.0, 0.0))},
     "the impedance controller (stiffness 1e+300 N/m, 0 N m/rad; damping 100 N s/m, 0 N m s/rad) is too stiff"),
])
def test_simulate_plan_refuses_the_same_gains(base_plan, settings, cause) -> None:
    with pytest.raises(SolverError, match="too stiff") as error:
        simulate_plan(base_plan, **settings)
    assert str(error.value).startswith(cause)


# NaN and infinite arguments, up front


@pytest.fixture
def no_run(monkeypatch):
    """simulate_plan's run, made to fail: an argument refused up front never reaches it."""
    def started(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(simulate, "_Run", started)


@pytest.mark.parametrize("settings, message", [
    ({"baumgarte": math.nan}, "baumgarte omega must be a finite rate in 1/s (0 switches it off), got nan"),
    ({"baumgarte": math.inf}, "baumgarte omega must be a finite rate in 1/s (0 switches it off), got inf"),
    ({"baumgarte": -1.0}, "baumgarte omega must be >= 0, got -1.0"),
    ({"substeps": math.nan}, "substeps must be a whole number of RK4 steps per interval, got nan"),
    ({"substeps": math.inf}, "substeps must be a whole number of RK4 steps per interval, got inf"),
    ({"substeps": 4.5}, "substeps must be a whole number of RK4 steps per interval, got 4.5"),
    ({"substeps": 0}, "substeps must be at least 1, got 0"),
    ({"substeps": 2001}, "substeps = 2001 is more RK4 steps per interval than the 2000 an interval may take"),
    ({"until": math.nan}, "until must be a time >= 0 in s (None: the whole plan), got nan"),
    ({"until": -1.0}, "until must be a time >= 0 in s (None: the whole plan), got -1.0"),
    ({"until": "1"}, "until must be a time >= 0 in s (None: the whole plan), got '1'"),
])
def test_settings_the_run_cannot_take_are_refused_before_it(base_plan, no_run, settings, message) -> None:
    with pytest.raises(SolverError) as error:
        simulate_plan(base_plan, **settings)
    assert str(error.value).startswith(message)


@pytest.mark.parametrize("make, message", [
    (lambda: JointPD(math.nan, 1.0), "kp must be finite numbers >= 0, got nan"),
    (lambda: JointPD(1.0, (1.0, math.inf)), "kd must be finite numbers >= 0, got (1.0, inf)"),
    (lambda: CartesianImpedance(ImpedanceGains(math.nan, 1.0, 1.0, 1.0)),
     "impedance translation must be a finite number >= 0, got nan"),
    (lambda: ForceControl(kp=math.inf), "force loop kp must be a finite number >= 0, got inf"),
    (lambda: ForceControl(sensor=ForceSensor(lag=math.nan)), "force sensor lag must be a finite number >= 0, got nan"),
    (lambda: Perturbation(kd=math.nan), "kd must be a finite number >= 0, got nan"),
    (lambda: Perturbation(payload=math.inf), "payload must be a finite number >= 0, got inf"),
    (lambda: Perturbation(mass_scale=math.nan), "mass_scale must be a finite number > 0, got nan"),
    (lambda: Perturbation(approach_error=math.inf), "approach_error must be a finite length in m, got inf"),
    (lambda: Perturbation(tilt=math.nan), "tilt must be an angle in rad below pi/2 in size, got nan"),
    (lambda: Perturbation(friction=math.nan), "friction must be a Coulomb coefficient in [0, 10], as a task's, got nan"),
    (lambda: Perturbation(friction=50.0), "friction must be a Coulomb coefficient in [0, 10], as a task's, got 50.0"),
])
def test_controllers_and_perturbations_refuse_nan_and_inf_when_made(make, message) -> None:
    """simulate_plan's controller and perturbation arguments cannot carry a NaN or an inf to the run: each
    refuses it when made, before simulate_plan is called."""
    with pytest.raises(SolverError) as error:
        make()
    assert str(error.value).startswith(message)


# friction: the range, and a run that diverges


@pytest.mark.filterwarnings("error")
def test_friction_beyond_a_tasks_range_is_refused_before_planning(base_toml, capsys) -> None:
    """--friction 50 ran, overflowed (RuntimeWarnings) and read "Painleve's paradox: ... would add nan >= 1";
    a task refuses a coefficient beyond 10 (docs/errors.md) and so does --friction, as a usage error."""
    err = _refusal(capsys, base_toml, "--friction", "50")
    assert "argument --friction: must be a Coulomb coefficient in [0, 10], got 50" in err


@pytest.mark.filterwarnings("error")
def test_a_run_that_diverges_says_where_and_with_what_steps(base_toml, capsys) -> None:
    """mu = 10 with 3 RK4 steps an interval: the coupled friction makes RK4 overflow in contact (with 4 steps
    it stays finite, with 40 it is accurate). Not bad input (it was exit 2): a run that failed, judged with
    more steps; at 6 and 12 it stays finite and fails alike (path deviation 0.47 m, 0.30 m), the plan's: exit 3.
    The divergence says where, with what steps, not a NaN."""
    status = main(["verify", base_toml, "--friction", "10", "--substeps", "3", "--json"])
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert status == 3 and report["step_check"]["verdict"] == "plan_fails"
    assert "diverged at t = " in out.err and ", in contact, friction mu = 10)" in out.err
    assert "with 3 RK4 steps of" in report["diverged_message"] and report["integrator"]["steps_per_interval"] == 3
    assert "do not run this plan" in out.err and "Painleve" not in out.err + out.out


def test_contact_dynamics_at_a_state_that_overflowed_say_so_not_painleve() -> None:
    """constrained_acceleration at a non-finite state: the friction's feedback is NaN, which ``not feedback < 1``
    took for Painleve's paradox ("would add nan >= 1"); it is a diverged state, and the error says that."""
    import numpy as np

    from toppra_contact import DynamicsError, Robot
    from toppra_contact.geometry.surfaces import Plane
    from toppra_contact.robot.constrained import constrained_acceleration

    robot = Robot.from_urdf(SIGMA / "sigma.urdf", "tool")
    q = np.array([0.0, 1.0])
    plane = Plane(robot.frame_position(q), np.array([0.0, 1.0, 0.0]))
    v = np.array([math.inf, 0.0])
    with np.errstate(all="ignore"), pytest.raises(DynamicsError) as error:
        constrained_acceleration(robot, plane, q, v, np.zeros(2), friction=0.5, at_rest=np.array([1.0, 0.0, 0.0]))
    assert str(error.value).startswith("the contact dynamics are not finite at this state (friction mu = 0.5)")
    assert "Painleve" not in str(error.value) and "nan" not in str(error.value)
