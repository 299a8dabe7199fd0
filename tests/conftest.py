"""Shared fixtures: the shipped tasks and their plans, computed once per session (per worker under xdist).

The fixture API, for any test (plans are shared: treat them as read-only):

- ``case1_task``, ``case2_task``, ``two_circles_task``: the SIGMA task files with
  SIGMA_GRIDPOINTS (1000) even gridpoints; ``case1_plan``, ``case2_plan``, ``two_circles_plan``
  their plans;
- ``ur5_plan``, ``panda_plan``: the UR5 wipe and the Panda ball on ARM_GRIDPOINTS (400) even
  gridpoints, both their second-order comparisons with the URDF's limits (docs/examples/: the tests of the
  planner on an arm; the shipped tasks carry the robots' published limits, the Panda's third order);
- ``shipped_plan(name, gridpoints=None)``: any shipped task (``"ur5/wipe_table.toml"``,
  relative to robots/, or an absolute path such as PANDA_TASK) planned as ``plan_contour(load_task(...), gridpoints)`` plans it, the
  default placement for None: the first test to ask plans it, the others share it;
- ``replace_contact``, ``replace_task``: a task with fields changed (plain functions).

Tests that take minutes rather than seconds carry the ``slow`` marker (SLOW below): ``make
test-fast`` (``pytest -m "not slow"``) leaves them out.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from toppra.constraint import ConstraintType, DiscretizationType, LinearConstraint

from toppra_contact import load_task, plan_contour
from toppra_contact.geometry.path import ContactCurve, multi_contour_path
from toppra_contact.robot.kinematics import JointPath

# A shell without job control starts a background command (``make test &``) with SIGINT ignored, and an
# ignored signal stays ignored in every process started from it: the Ctrl-C tests' subprocesses would then
# never see their SIGINT. A handler of Python's own is reset to the default at exec, so the tests' children
# start with SIGINT as a terminal gives it.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parents[1]
#: Test files that take much longer than the rest (subprocesses, simulations, browsers, big grids):
#: marked ``slow``, left out by ``make test-fast``.
SLOW = {
    "test_animation.py", "test_bench.py", "test_cli.py", "test_cluster.py", "test_docs_snippets.py",
    "test_franky_sim.py", "test_friction_simulate.py", "test_gridpoints.py", "test_lp_reference.py", "test_parts.py",
    "test_placement.py", "test_properties.py", "test_replay_mujoco.py", "test_shipped_results.py",
    "test_tilt.py", "test_verify_feedback.py", "test_verify_mujoco.py",
}


#: This process's scheduling policy and priority at its start (Linux).
_SCHEDULING = (os.sched_getscheduler(0), os.sched_getparam(0)) if hasattr(os, "sched_getscheduler") else None


@pytest.fixture(autouse=True)
def _scheduling_unchanged():
    """Each test leaves the process's scheduling as it found it: libfranka's Robot raises the thread that
    makes it to SCHED_FIFO 99 where it may (root), every process started after inherits that, and two
    batch workers computing at FIFO 99 on two cores once starved the whole machine."""
    yield
    if _SCHEDULING is not None and os.sched_getscheduler(0) != _SCHEDULING[0]:
        os.sched_setscheduler(0, *_SCHEDULING)
        pytest.fail("the test left this process at another scheduling policy (libfranka's SCHED_FIFO?), which "
                    "every process started after it inherits: give it back (drivers.franka.scheduling_kept)")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW:
            item.add_marker(pytest.mark.slow)


def pytest_collection_finish(session):
    # The modules imported by collection (NumPy, SciPy, Pinocchio, toppra, CasADi, MuJoCo, the tests) live
    # as long as the process: moved out of the cyclic collector's sight, as cli.console does for a
    # command, so that its full collections no longer traverse them again and again.
    gc.collect()
    gc.freeze()


SIGMA = ROOT / "robots" / "sigma"
#: The SIGMA fixtures plan on this many even gridpoints, the resolution their tolerances were
#: measured at; the shipped files use the default placement (tested in test_placement.py).
SIGMA_GRIDPOINTS = 1000


def load_sigma(name: str):
    """A SIGMA task file with SIGMA_GRIDPOINTS even gridpoints."""
    return dataclasses.replace(load_task(SIGMA / name), gridpoints=SIGMA_GRIDPOINTS)


@pytest.fixture(scope="session")
def case1_task():
    return load_sigma("case1.toml")


@pytest.fixture(scope="session")
def case2_task():
    return load_sigma("case2.toml")


@pytest.fixture(scope="session")
def case1_path() -> JointPath:
    """Case 1's joint path as the planner builds it, without planning: a line to the circle, the arc,
    a line back (no orientation on SIGMA)."""
    task = load_task(SIGMA / "case1.toml")
    robot = task.load_robot()
    curves = [ContactCurve(c.surface, c.entry, c.exit, c.direction) for c in task.contacts]
    return JointPath(robot, multi_contour_path(task.start, curves, task.end, task.approach), robot.q_reference)


class GivenRows(LinearConstraint):
    """A canonical linear constraint F (a u + b x + c) <= h with fixed coefficients (None: no rows), u and x
    bounds: toppra's constraint interface over rows written by hand."""

    def __init__(self, a, b, c, F, h, ubound=None, xbound=None, identical: bool = True) -> None:
        super().__init__()
        self.params = (a, b, c, F, h, ubound, xbound)
        self.constraint_type = ConstraintType.CanonicalLinear
        self.discretization_type = DiscretizationType.Collocation
        self.identical = identical
        self.n_extra_vars = 0
        self.dof = -1 if a is None else a.shape[1]
        self._format_string = "    Rows given\n"

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        return self.params


@pytest.fixture(scope="session")
def case1_plan(case1_task):
    return plan_contour(case1_task)


@pytest.fixture(scope="session")
def case2_plan(case2_task):
    return plan_contour(case2_task)


def named_point(text: str, marker: str = "p = [") -> np.ndarray:
    """The point a message names after ``marker``, checked printed as the messages print points: to the
    micrometre, with no "-0"."""
    cells = text.split(marker)[1].split("]")[0].split(",")
    for cell in cells:
        digits = cell.strip().split(".")[1] if "." in cell else ""
        assert len(digits) <= 6 and cell.strip() != "-0.0", cells
    return np.array([float(v) for v in cells])


def replace_contact(task, index=0, **changes):
    """The task with contact segment ``index`` changed (normal_force, friction, ...)."""
    contacts = list(task.contacts)
    contacts[index] = dataclasses.replace(contacts[index], **changes)
    return dataclasses.replace(task, contacts=contacts)


CONTACT_FIELDS = ("surface", "entry", "exit", "normal_force", "direction", "friction")


def replace_task(task, **changes):
    """A one-contact task with any field changed: the contact's (a number for normal_force) or the task's."""
    from toppra_contact.constraints.forces import ForceTable

    contact = {k: changes.pop(k) for k in CONTACT_FIELDS if k in changes}
    if isinstance(contact.get("normal_force"), (int, float)):
        contact["normal_force"] = ForceTable.constant(float(contact["normal_force"]))
    return replace_contact(dataclasses.replace(task, **changes), **contact)


@pytest.fixture(scope="session")
def two_circles_task():
    return load_sigma("two_circles.toml")


@pytest.fixture(scope="session")
def two_circles_plan(two_circles_task):
    return plan_contour(two_circles_task)


ROBOTS = ROOT / "robots"
#: The UR5 wipe with the URDF's torque and speed limits (the shipped wipe_table.toml has UR's published ones).
UR5_TASK = ROOT / "docs" / "examples" / "ur5_wipe_table_urdf.toml"
#: The Panda's ball polish with the URDF's limits only (second order): the shipped polish_sphere_franka.toml
#: is third order, 10-20 s a plan; tests of the second-order planner on a 7-joint arm take this one.
PANDA_TASK = ROOT / "docs" / "examples" / "panda_polish_sphere_second_order.toml"
#: The Panda's ring of CAM points with the URDF's limits only (second order), the shipped ring being third order;
#: its curve is robots/panda/polish_ring.csv.
PANDA_RING = ROOT / "docs" / "examples" / "panda_polish_ring_second_order.toml"


def panda_ring_text(curve: str = "polish_ring.csv") -> str:
    """PANDA_RING's text with its ``[path] curve`` set to ``curve``: for a copy beside its own curve file."""
    text = PANDA_RING.read_text()
    assert '"../../robots/panda/polish_ring.csv"' in text
    return text.replace('"../../robots/panda/polish_ring.csv"', f'"{curve}"')


#: Gridpoints for the arm plans of the tests: moderate, to keep the suite fast.
ARM_GRIDPOINTS = 400


@pytest.fixture(scope="session")
def shipped_plan():
    """``shipped_plan(name, gridpoints=None)``: the plan of robots/NAME, once per session and grid."""
    plans: dict[tuple[str, int | None], object] = {}

    def plan(name: str, gridpoints: int | None = None):
        key = (str(name), gridpoints)
        if key not in plans:
            plans[key] = plan_contour(load_task(ROBOTS / name), gridpoints)
        return plans[key]

    return plan


@pytest.fixture(scope="session")
def ur5_plan(shipped_plan):
    return shipped_plan(UR5_TASK, ARM_GRIDPOINTS)


@pytest.fixture(scope="session")
def panda_plan(shipped_plan):
    return shipped_plan(PANDA_TASK, ARM_GRIDPOINTS)
