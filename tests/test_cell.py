"""The shipped real cell, robots/ur5/wipe_table_cell.toml, under the force loop (docs/verification.md, "A real cell").

Two rows of its robustness grid in the rigid engine: a mass error, which the margin and the force loop
absorb (every process criterion met, the torques well inside the real limits), and the table 1 mm
further, which cannot be met: at under 1 cm/s the tool needs at least 0.1 s for the millimetre, the
force is asked for from 50 ms after the planned entry; the search finds the table 1 mm / 5 mm/s
= 0.2 s late, and from 50 ms after that measured touch-down the force is held.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact import ForceControl, Perturbation, check_plan, simulate_plan
from toppra_contact.analysis.robustness import process_verdict

CELL = "ur5/wipe_table_cell.toml"
SUBSTEPS = 4  # as the controllers' tests: the force loop's stiff terms take their own steps where they need them


@pytest.fixture(scope="module")
def cell(shipped_plan):
    return shipped_plan(CELL)


def test_the_cell_plan_keeps_its_margin(cell):
    """Margin 0.8: the accelerations bind at 0.8 x 10 rad/s^2, the torques at most 0.8 of UR's published ones."""
    assert cell.margin.acceleration == cell.margin.torque == 0.8
    checks = check_plan(cell)
    assert checks["max_torque_ratio"] <= 1.0 + 1e-6
    binding = {x["limit"] for found in cell.summary()["binding"].values() for x in found}
    assert binding == {"acceleration"}
    np.testing.assert_allclose(cell.real_torque_limit[:, 1], [150.0, 150.0, 150.0, 28.0, 28.0, 28.0], rtol=1e-15)


@pytest.mark.slow
def test_cell_force_loop_meets_every_criterion_under_a_mass_error(cell):
    report = simulate_plan(cell, SUBSTEPS, perturbation=Perturbation(mass_scale=1.1), controller=ForceControl(),
                           until=cell.t_exit + 0.01).report()
    assert process_verdict(report) == [], report
    assert report["process_force_error"] < 0.05 and report["touchdown_speed"] < 0.01
    assert report["max_tangential_deviation"] < 1e-3 and report["max_torque_ratio"] < 0.8  # of the real limits


@pytest.mark.slow
def test_cell_table_1_mm_further_is_found_late_and_then_held(cell):
    control = ForceControl()
    sim = simulate_plan(cell, SUBSTEPS, perturbation=Perturbation(approach_error=-1e-3), controller=control,
                        until=cell.t_exit + 0.01)
    report = sim.report()
    assert [phrase.split(" ")[0] for phrase in process_verdict(report)] == ["force", "contact"]
    (event,) = report["controller"]["events"]
    late = event["engaged"] - cell.t_entry
    assert late == pytest.approx(1e-3 / control.search, rel=0.05) and report["touchdown_speed"] < 0.01
    # from 50 ms after the measured touch-down to the exit the force is the plan's within the 5 %
    window = (sim.t >= event["engaged"] + 0.05) & (sim.t <= cell.t_exit) & sim.planned_contact
    asked = sim.requested_force[window]
    error = np.abs(sim.normal_force[window] * sim.in_contact[window] - asked) / np.maximum(asked, 2.0)
    assert window.sum() > 100 and error.max() < 0.05
