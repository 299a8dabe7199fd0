"""constraints/presets.py: presets.toml read afresh, each table's rules, and the FR3's velocity bounds.

``presets()`` reads the file once and keeps it; these tests read it again through the uncached
reader (``presets.__wrapped__``), so that what the reading does is seen here (mutmut maps no test
to a function whose only call was made while the tests were collected). The values are
presets.toml's (docs/limits.md cites their sources); the rules are the module's: exactly one of
example_robot_data and urdf, per-joint vectors of finite numbers, limits > 0, velocity bounds only
beside a constant velocity limit, stiffness and damping both or neither and >= 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact.constraints.presets import LIMIT_KEYS, LIMIT_UNITS, Preset, VelocityBounds, _preset, preset, presets
from toppra_contact.exceptions import TaskError

PANDA_JOINTS = tuple(f"panda_joint{j}" for j in range(1, 8))


def _table(**changes) -> dict:
    """A two-joint table with every key a preset may have."""
    table = {
        "robot": "Toy Arm", "example_robot_data": "toy", "frame": "tool", "joints": ["a", "b"],
        "gravity_compensated": 1, "torque": [1.0, 2.0], "velocity": [3.0, 4.0], "acceleration": [5, 6],
        "jerk": [7.0, 8.0], "torque_rate": [9.0, 10.0], "position_lower": [-1.0, -2.0], "position_upper": [1.0, 2.0],
        "velocity_upper_bound": [[-0.3, 12.0, 2.0], [-0.2, 5.0, 1.0]],
        "velocity_lower_bound": [[0.3, 12.0, 2.0], [0.2, 5.0, 1.0]],
        "stiffness": [600.0, 0.0], "damping": [50.0, 0.0], "sources": {"limits": "a manual"},
    }
    table.update(changes)
    return {key: value for key, value in table.items() if value is not None}


def test_the_shipped_presets_read_afresh() -> None:
    fresh = presets.__wrapped__()
    assert list(fresh) == ["franka_panda", "universal_robots_ur5", "franka_fr3"]
    panda, ur5, fr3 = fresh.values()
    assert (panda.name, panda.robot, panda.example_robot_data, panda.urdf, panda.frame) == (
        "franka_panda", "Franka Emika Panda (FER)", "panda", None, "panda_link8")
    assert panda.joints == PANDA_JOINTS and panda.gravity_compensated is True
    assert list(panda.limits) == list(LIMIT_KEYS)
    assert panda.limits["torque"].tolist() == [87.0] * 4 + [12.0] * 3
    assert panda.limits["jerk"].tolist() == [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
    assert panda.position.shape == (7, 2) and panda.position[3].tolist() == [-3.0718, -0.0698]
    assert panda.stiffness.tolist() == [600.0] * 4 + [250.0, 150.0, 50.0]
    assert panda.damping.tolist() == [50.0] * 4 + [30.0, 25.0, 15.0]
    assert panda.velocity_bounds is None
    assert sorted(panda.sources) == ["gains", "gravity_compensated", "limits", "rate_limiting"]
    assert isinstance(panda.sources, dict)
    assert (ur5.robot, ur5.example_robot_data, ur5.frame, ur5.gravity_compensated) == (
        "Universal Robots UR5 (CB3)", "ur5", "tool0", False)
    assert list(ur5.limits) == ["torque", "velocity"] and ur5.stiffness is None and ur5.damping is None
    assert ur5.limits["torque"].tolist() == [150.0] * 3 + [28.0] * 3
    assert (fr3.robot, fr3.example_robot_data, fr3.urdf, fr3.frame) == ("Franka Research 3 (FR3)", None, "fr3.urdf",
                                                                        "fr3_hand_tcp")
    bounds = fr3.velocity_bounds
    assert isinstance(bounds, VelocityBounds)
    assert bounds.velocity is fr3.limits["velocity"]
    assert bounds.upper.shape == bounds.lower.shape == (7, 3)
    assert bounds.upper[3].tolist() == [-0.30, 8.00, -0.1458] and bounds.lower[5].tolist() == [0.35, 11.0, -0.54092]
    assert fr3.gravity_compensated is True


def test_a_presets_arrays_are_read_only() -> None:
    toy = _preset("toy", _table())
    for vec in (*toy.limits.values(), toy.position, toy.stiffness, toy.damping):
        assert vec.dtype == float and not vec.flags.writeable
        with pytest.raises(ValueError):
            vec[0] = 0.0


def test_a_table_becomes_a_preset_field_by_field() -> None:
    toy = _preset("toy", _table())
    assert isinstance(toy, Preset)
    assert (toy.name, toy.robot, toy.example_robot_data, toy.urdf, toy.frame, toy.joints) == (
        "toy", "Toy Arm", "toy", None, "tool", ("a", "b"))
    assert toy.gravity_compensated is True  # a TOML true; 1 here, made a bool
    assert {key: vec.tolist() for key, vec in toy.limits.items()} == {
        "torque": [1.0, 2.0], "velocity": [3.0, 4.0], "acceleration": [5.0, 6.0], "jerk": [7.0, 8.0],
        "torque_rate": [9.0, 10.0]}
    assert toy.position.tolist() == [[-1.0, 1.0], [-2.0, 2.0]]
    assert toy.velocity_bounds.velocity.tolist() == [3.0, 4.0]
    assert toy.velocity_bounds.upper.tolist() == [[-0.3, 12.0, 2.0], [-0.2, 5.0, 1.0]]
    assert toy.velocity_bounds.lower.tolist() == [[0.3, 12.0, 2.0], [0.2, 5.0, 1.0]]
    assert toy.stiffness.tolist() == [600.0, 0.0] and toy.damping.tolist() == [50.0, 0.0]
    assert toy.sources == {"limits": "a manual"}
    bare = _preset("bare", _table(example_robot_data=None, urdf="toy.urdf", gravity_compensated=0, acceleration=None,
                                  jerk=None, torque_rate=None, position_lower=None, position_upper=None,
                                  velocity_upper_bound=None, velocity_lower_bound=None, stiffness=None, damping=None))
    assert bare.example_robot_data is None and bare.urdf == "toy.urdf" and bare.gravity_compensated is False
    assert list(bare.limits) == ["torque", "velocity"]
    assert bare.position is None and bare.velocity_bounds is None and bare.stiffness is None and bare.damping is None


def test_exactly_one_model_is_named() -> None:
    for changes in ({"urdf": "toy.urdf"}, {"example_robot_data": None}):
        with pytest.raises(ValueError, match=r"^presets.toml \[toy\]: give exactly one of example_robot_data and urdf$"):
            _preset("toy", _table(**changes))


@pytest.mark.parametrize("key", ["torque", "jerk", "position_lower", "position_upper", "stiffness", "damping"])
def test_a_per_joint_vector_is_one_finite_number_per_joint(key: str) -> None:
    for value in ([1.0], [1.0, 2.0, 3.0], [[1.0, 2.0]], [1.0, float("nan")], [float("inf"), 1.0]):
        with pytest.raises(ValueError, match=rf"^presets.toml \[toy\] {key}: expected 2 finite numbers, got "):
            _preset("toy", _table(**{key: value}))
    with pytest.raises(ValueError, match=r"expected 2 finite numbers, got \[1.0\]$"):
        _preset("toy", _table(**{key: [1.0]}))


def test_every_limit_is_positive() -> None:
    for key in LIMIT_KEYS:
        for bad in ([1.0, 0.0], [-1.0, 1.0]):
            with pytest.raises(ValueError, match=rf"^presets.toml \[toy\] {key}: every limit is > 0, got \["):
                _preset("toy", _table(**{key: bad}))
    with pytest.raises(ValueError, match=r"torque: every limit is > 0, got \[1.0, 0.0\]$"):
        _preset("toy", _table(torque=[1.0, 0.0]))


def test_velocity_bounds_need_the_velocity_limit_and_three_numbers_per_joint() -> None:
    with pytest.raises(ValueError, match=r"^presets.toml \[toy\]: velocity bounds need the constant velocity limits beside them$"):
        _preset("toy", _table(velocity=None))
    for side in ("upper", "lower"):
        for bad in ([[0.3, 12.0], [0.2, 5.0]], [[0.3, 12.0, 2.0]], [[0.3, 12.0, 2.0], [0.2, float("nan"), 1.0]]):
            with pytest.raises(ValueError, match=r"^presets.toml \[toy\] velocity bounds: expected \[a, k, r\] for each of 2 joints$"):
                _preset("toy", _table(**{f"velocity_{side}_bound": bad}))


def test_stiffness_and_damping_come_together_and_are_not_negative() -> None:
    for changes in ({"stiffness": None}, {"damping": None}):
        with pytest.raises(ValueError, match=r"^presets.toml \[toy\]: give both stiffness and damping, or neither$"):
            _preset("toy", _table(**changes))
    for changes in ({"stiffness": [600.0, -1.0]}, {"damping": [-0.5, 1.0]}):
        with pytest.raises(ValueError, match=r"^presets.toml \[toy\]: stiffness and damping are >= 0$"):
            _preset("toy", _table(**changes))


def test_an_unknown_preset_names_where_and_the_known_ones() -> None:
    with pytest.raises(TaskError, match=r'^\[limits\] preset = "panda" is unknown; known presets: franka_fr3, franka_panda, '
                       r"universal_robots_ur5$"):
        preset("panda")
    with pytest.raises(TaskError, match=r'^--limits = "x" is unknown; known presets: franka_fr3, '):
        preset("x", "--limits")
    assert preset("franka_panda") is presets()["franka_panda"]


def test_a_preset_checks_the_models_joints_in_order() -> None:
    toy = _preset("toy", _table())
    toy.check_joints(["a", "b"], "m")
    toy.check_joints(("a", "b"), "m")
    for names in (["b", "a"], ["a"], ["a", "b", "c"]):
        with pytest.raises(TaskError, match=r'^\[limits\] preset = "toy" is for the Toy Arm \(joints a, b\), but the model m has '
                           rf"joints {', '.join(names)}: use this robot's own preset or give its limits as lists$"):
            toy.check_joints(names, "m")


def test_the_fr3s_velocity_bounds_slow_the_joint_near_either_end() -> None:
    r"""VelocityBounds.at: upper min(v, max(0, a+ + sqrt(max(0, k+ (r+ - q))))), lower max(-v, min(0, a- - sqrt(max(0, k- (r- + q))))).

    Joint 0: a+ = -0.3, k+ = 12, r+ = 2; a- = 0.3, k- = 12, r- = 2; v = 3. Joint 1: a+ = -0.2, k+ = 5, r+ = 1,
    a- = 0.2, k- = 5, r- = 1; v = 4. Each value below by hand, at four positions.
    """
    bounds = VelocityBounds(np.array([3.0, 4.0]), np.array([[-0.3, 12.0, 2.0], [-0.2, 5.0, 1.0]]),
                            np.array([[0.3, 12.0, 2.0], [0.2, 5.0, 1.0]]))
    q = np.array([[1.25, -0.8], [0.0, 0.0], [2.5, -1.5], [-1.9, 0.95]])
    lower, upper = bounds.at(q)
    want_upper = [
        [-0.3 + 3.0, -0.2 + 3.0],  # sqrt(12 * 0.75) = 3, sqrt(5 * 1.8) = 3
        [3.0, -0.2 + np.sqrt(5.0)],  # -0.3 + sqrt(24) = 4.6 is above v = 3
        [0.0, -0.2 + np.sqrt(12.5)],  # beyond r+ = 2: sqrt(max(0, -6)) = 0, max(0, -0.3) = 0
        [3.0, -0.2 + 0.5],  # sqrt(12 * 3.9) = 6.8 -> v; sqrt(5 * 0.05) = 0.5
    ]
    want_lower = [
        [-3.0, 0.2 - 1.0],  # 0.3 - sqrt(39) = -5.9 -> -v; sqrt(5 * 0.2) = 1
        [-3.0, 0.2 - np.sqrt(5.0)],
        [-3.0, 0.0],  # beyond -r- = -1: sqrt(0), min(0, 0.2) = 0
        [0.3 - np.sqrt(1.2), 0.2 - np.sqrt(9.75)],
    ]
    np.testing.assert_allclose(upper, want_upper, atol=1e-12)
    np.testing.assert_allclose(lower, want_lower, atol=1e-12)
    one_lower, one_upper = bounds.at([0.0, 0.0])
    assert one_upper.shape == (2,) and one_lower.tolist() == lower[1].tolist()


def test_the_units_of_the_limits() -> None:
    assert LIMIT_KEYS == ("torque", "velocity", "acceleration", "jerk", "torque_rate")
    assert LIMIT_UNITS == {"position": "rad", "torque": "N m", "velocity": "rad/s", "acceleration": "rad/s^2",
                           "jerk": "rad/s^3", "torque_rate": "N m/s"}


def test_a_presets_model_is_example_robot_datas_or_the_urdf_beside_the_table() -> None:
    """load_robot: the UR5 from example-robot-data, the FR3 from constraints/fr3.urdf, each with the preset's frame
    and the preset's joints (the ones check_joints compares)."""
    for name, nq in (("universal_robots_ur5", 6), ("franka_fr3", 7)):
        p = preset(name)
        robot = p.load_robot()
        assert robot.nq == nq and robot.frame == p.frame
        assert tuple(robot.model.names)[1:] == p.joints
    # Robot.name: the file's or example-robot-data's name
    assert preset("franka_fr3").load_robot().name == "fr3.urdf"
    assert preset("universal_robots_ur5").load_robot().name == "ur5"
