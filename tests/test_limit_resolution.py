"""constraints/limits.py: a task's limits resolved against the robot, and the toppra constraints they become.

docs/tasks.md, [limits]: each limit a list (one positive finite number per joint) or, for torque and
velocity, "urdf" (the model's effort or velocity limits); a preset names its robot's joints, says
whether the robot adds gravity itself and where the joints stop. SIGMA (two prismatic joints x, y,
effort 1, velocity 10, positions in [-10, 10]) is the robot; a hand-made preset of its joints stands
for a published one.
"""

from __future__ import annotations

import numpy as np
import pytest
from toppra.constraint import DiscretizationType

from toppra_contact import Robot
from toppra_contact.constraints.limits import (
    LIST_ONLY,
    URDF,
    JointAccelerationConstraint,
    JointLimits,
    JointSpeedConstraint,
    joint_limits,
    limit_constraints,
    resolve_limit,
)
from toppra_contact.constraints.presets import Preset, VelocityBounds
from toppra_contact.exceptions import TaskError

from .conftest import SIGMA


@pytest.fixture()
def sigma() -> Robot:
    return Robot.from_urdf(SIGMA / "sigma.urdf", "tool")


def _preset(**changes) -> Preset:
    fields = dict(
        name="toy", robot="Toy Arm", example_robot_data=None, frame="tool", joints=("x", "y"),
        gravity_compensated=True, limits={}, position=np.array([[-1.0, 1.0], [-2.0, 3.0]]), sources={},
        velocity_bounds=VelocityBounds(np.array([1.0, 1.0]), np.zeros((2, 3)), np.zeros((2, 3))),
    )
    fields.update(changes)
    return Preset(**fields)


def test_the_names_of_the_limits() -> None:
    assert URDF == "urdf" and LIST_ONLY == ("acceleration", "jerk", "torque_rate")


def test_a_missing_limit_stays_missing_and_a_list_becomes_floats(sigma: Robot) -> None:
    assert resolve_limit(None, sigma, "velocity") is None
    limit = resolve_limit([1, 2], sigma, "torque")
    assert limit.dtype == float and limit.tolist() == [1.0, 2.0]
    assert resolve_limit("urdf", sigma, "torque").tolist() == [1.0, 1.0]
    assert resolve_limit("urdf", sigma, "velocity").tolist() == [10.0, 10.0]


def test_an_unknown_word_is_refused_and_urdf_only_for_torque_and_velocity(sigma: Robot) -> None:
    with pytest.raises(TaskError, match=r"^\[limits\] torque = 'URDF' is unknown: give a list or \"urdf\"$"):
        resolve_limit("URDF", sigma, "torque")
    with pytest.raises(TaskError, match=r"^\[limits\] velocity = 'model' is unknown: give a list or \"urdf\"$"):
        resolve_limit("model", sigma, "velocity")
    for what in LIST_ONLY:
        with pytest.raises(TaskError, match=rf"^\[limits\] {what} = 'urdf' is unknown: give a list$"):
            resolve_limit("urdf", sigma, what)


def test_a_list_needs_one_positive_finite_bound_per_joint(sigma: Robot) -> None:
    with pytest.raises(TaskError, match=r"^\[limits\] velocity has 3 values for a robot with 2 joints: give one per joint$"):
        resolve_limit([1.0, 1.0, 1.0], sigma, "velocity")
    with pytest.raises(TaskError, match=r"velocity has 2 values for a robot with 2 joints"):
        resolve_limit([[1.0, 1.0]], sigma, "velocity")  # two values, but not a list of one per joint
    sigma.locked_joints = ["z", "w"]  # as a robot whose joints that cannot move the tool were locked
    with pytest.raises(TaskError, match=r"^\[limits\] jerk has 1 values for a robot with 2 joints \(z, w locked\): give one"):
        resolve_limit([1.0], sigma, "jerk")
    for bad in ([1.0, 0.0], [-1.0, 1.0], [1.0, np.inf], [np.nan, 1.0]):
        with pytest.raises(TaskError, match=r"^\[limits\] torque must be a positive finite bound for every joint, got \["):
            resolve_limit(bad, sigma, "torque")


def test_a_urdf_limit_names_the_robot_and_the_joints_without_one(sigma: Robot) -> None:
    sigma.model.effortLimit[0] = np.inf
    with pytest.raises(TaskError, match=r"^\[limits\] torque = \"urdf\": the model of .* has no positive effort limit for "
                       r"joint\(s\) \['x'\]: give \[limits\] torque as a list$"):
        resolve_limit("urdf", sigma, "torque")
    sigma.model.velocityLimit[1] = -1.0
    with pytest.raises(TaskError, match=r"velocity = \"urdf\": .* no positive velocity limit for joint\(s\) \['y'\]: give "
                       r"\[limits\] velocity as a list"):
        resolve_limit("urdf", sigma, "velocity")


def test_without_a_preset_the_positions_are_the_models_and_nothing_is_compensated(sigma: Robot) -> None:
    limits = joint_limits(sigma, [1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0], [9.0, 10.0])
    assert isinstance(limits, JointLimits)
    for key, value in (("torque", [1, 2]), ("velocity", [3, 4]), ("acceleration", [5, 6]), ("jerk", [7, 8]),
                       ("torque_rate", [9, 10])):
        assert getattr(limits, key).tolist() == value
    assert limits.gravity_compensated is False and limits.velocity_bounds is None
    assert limits.position.dtype == float and limits.position.tolist() == [[-10.0, 10.0], [-10.0, 10.0]]
    assert joint_limits(sigma, "urdf").velocity is None
    urdf = joint_limits(sigma, "urdf", "urdf")  # each kind its own: effort 1, velocity 10
    assert urdf.torque.tolist() == [1.0, 1.0] and urdf.velocity.tolist() == [10.0, 10.0]


def test_the_torque_limit_is_required(sigma: Robot) -> None:
    with pytest.raises(TaskError, match=r"^\[limits\] torque is missing: give it \(a list, or \"urdf\"\), or a preset$"):
        joint_limits(sigma, velocity=[1.0, 1.0])
    with pytest.raises(TaskError, match=r"torque is missing"):
        joint_limits(sigma, velocity=[1.0, 1.0], preset=_preset())


def test_a_preset_gives_its_positions_its_gravity_rule_and_its_velocity_bounds(sigma: Robot) -> None:
    """The preset's positions, not the model's; gravity_compensated as it says; its velocity bounds only with a velocity."""
    toy = _preset()
    limits = joint_limits(sigma, [1.0, 1.0], [2.0, 2.0], preset=toy)
    assert limits.gravity_compensated is True
    assert limits.position.tolist() == [[-1.0, 1.0], [-2.0, 3.0]] and limits.position.dtype == float
    assert limits.velocity_bounds is toy.velocity_bounds
    assert joint_limits(sigma, [1.0, 1.0], preset=toy).velocity_bounds is None  # the velocity replaced by None
    plain = joint_limits(sigma, [1.0, 1.0], preset=_preset(gravity_compensated=False, position=None))
    assert plain.gravity_compensated is False
    assert plain.position.tolist() == [[-10.0, 10.0], [-10.0, 10.0]]  # the model's, where the preset has none
    # the preset's limits are not taken here (parse_task has put them into the task's already)
    assert joint_limits(sigma, [1.0, 1.0], preset=_preset(limits={"jerk": np.ones(2)})).jerk is None


def test_a_preset_of_other_joints_is_refused_by_name_too(sigma: Robot) -> None:
    with pytest.raises(TaskError, match=rf"preset = \"toy\" is for the Toy Arm \(joints a, b\), but the model {sigma.name} has joints x, y"):
        joint_limits(sigma, [1.0, 1.0], preset=_preset(joints=("a", "b")))
    with pytest.raises(TaskError, match=r"preset = \"franka_panda\" is for the Franka .* has joints x, y"):
        joint_limits(sigma, [1.0, 1.0], preset="franka_panda")


class Tangents:
    """A joint path of which only B = Q' is asked: -3, 4 from the right, 1, -2 from the left, at any s."""

    def tangents(self, s, side):
        row = [-3.0, 4.0] if side == "right" else [1.0, -2.0]
        return np.tile(row, (np.size(s), 1)) * np.asarray(s, dtype=float).reshape(-1, 1)


def test_joint_speed_caps_are_the_tangents_over_the_limits() -> None:
    """r_i = |B_i| / qd_i^max from the side asked; the ratio |qd_i| / qd_i^max; vlim the box [-v, v] per joint."""
    cap = JointSpeedConstraint([2, 8])
    assert cap.velocity_limit.dtype == float and cap.dof == 2 and cap.degree == 4
    assert cap.limit_key == "[limits] velocity"
    assert cap.vlim.tolist() == [[-2.0, 2.0], [-8.0, 8.0]]
    np.testing.assert_array_equal(cap.gains(Tangents(), np.array([1.0, 2.0]), "right"), [[1.5, 0.5], [3.0, 1.0]])
    np.testing.assert_array_equal(cap.gains(Tangents(), np.array([1.0]), "left"), [[0.5, 0.25]])
    np.testing.assert_array_equal(cap.ratio(np.array([[-4.0, 2.0], [1.0, -16.0]])), [[2.0, 0.25], [0.5, 2.0]])
    assert "Joint speed limit: [2.0, 8.0]" in repr(cap)


def test_the_velocity_and_acceleration_limits_become_a_speed_cap_then_an_acceleration_box() -> None:
    assert limit_constraints(None, None) == []
    both = limit_constraints([1, 2], np.array([3.0, 4.0]), DiscretizationType.Collocation)
    assert [type(c) for c in both] == [JointSpeedConstraint, JointAccelerationConstraint]
    assert both[0].velocity_limit.tolist() == [1.0, 2.0] and both[0].velocity_limit.dtype == float
    assert both[1].torque_limit.tolist() == [[-3.0, 3.0], [-4.0, 4.0]]
    assert both[1].discretization_type == DiscretizationType.Collocation
    assert limit_constraints(None, [3.0, 4.0])[0].discretization_type == DiscretizationType.Interpolation
    only = limit_constraints([1.0, 2.0], None)
    assert len(only) == 1 and isinstance(only[0], JointSpeedConstraint)


def test_the_acceleration_box_says_what_it_is() -> None:
    """toppra prints a constraint with its _format_string: the acceleration limit, not the torque's wording."""
    text = repr(JointAccelerationConstraint([2.0, 3.0]))
    assert text.endswith("    Joint acceleration limit: [[-2.0, 2.0], [-3.0, 3.0]]\n)")


def test_the_acceleration_box_has_no_contact_force() -> None:
    """(4.10) with M = I, F = 0 and no contact force: its force is 0 N, it has no laws and it chooses no force."""
    box = JointAccelerationConstraint([2.0, 3.0])
    np.testing.assert_array_equal(box.force(np.array([0.0, 0.5, 1.0])), 0.0)
    assert box.laws(None) == []
