"""The animation's force arrow and framing in the cases tests/test_animation.py's plans do not have.

Written for ``scene_commands`` mutants left "not killed" in docs/development.md (the ``anim`` run): a
frame in contact at t = 0 and exactly at a contact's end, a contact whose largest force is not 1 N, one
at no force at all. The plans are a shipped plan's grid cut at a contact's ends (a ContourPlan of its
own gridpoints and speeds: s(t) and every state evaluated from them as for any plan, t = 0 at the cut),
so that the first frame (t = 0) is at the entry, in contact, and the last (t = tf) exactly at the exit;
no browser, the scene's meshcat commands decoded.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from toppra_contact import plan_contour
from toppra_contact.planning.animation import ARROW_FRACTION, _frame_times, scene_commands

from .conftest import replace_task
from .test_animation import animation_tracks, scene_extent


def _cut(plan, k0: int, k1: int):
    """The plan on its gridpoints k0 to k1 alone (t = 0 at gridpoint k0)."""
    return dataclasses.replace(plan, gridpoints=plan.gridpoints[k0 : k1 + 1], sd=plan.sd[k0 : k1 + 1])


def _contact(plan, k: int) -> tuple[int, int]:
    """The gridpoint indices of contact k's entry and exit."""
    s_in, s_out = plan.joint_path.cartesian.contact_intervals[k]
    return int(np.searchsorted(plan.gridpoints, s_in)), int(np.searchsorted(plan.gridpoints, s_out))


def _arrow_keys(plan):
    """The arrow's keyframes: (times, y scale, y axis, position), and the states at the frames."""
    commands, f_max = scene_commands(plan)
    tracks = animation_tracks(commands)["/meshcat/scene/force"]
    times, scale = tracks[".scale"]
    x, y, z, w = tracks[".quaternion"][1].T
    y_axis = np.column_stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)])
    return times, scale, y_axis, tracks[".position"][1], f_max


#: The two circles' second circle (robots/sigma/two_circles.toml): centre and radius.
SECOND_CENTER, SECOND_RADIUS = np.array([0.9, 1.3, 0.0]), 0.25


@pytest.mark.parametrize("last_seconds", [None, 0.5], ids=["entry to exit", "the last 0.5 s to the exit"])
def test_the_arrow_is_drawn_at_a_frame_at_the_entry_and_at_the_exit(two_circles_plan, last_seconds):
    """The two circles' second contact (0.3 to 0.8 N and back) cut from its entry (a rest) to its exit, or from
    the gridpoint 0.5 s before its exit: every frame is in contact, the first at t = 0 (at the entry: its
    right-hand side, the circle's), the last at t = tf exactly at the exit (its left-hand side). At each the
    arrow points along the circle's outward normal at the tool's point, from that point, its length
    ARROW_FRACTION x the scene's size x f / f_max, f_max the frames' largest force (below 1 N)."""
    plan = two_circles_plan
    k_in, k_out = _contact(plan, 1)
    if last_seconds is not None:
        t = plan.t_grid
        k_in = int(np.searchsorted(t, t[k_out] - last_seconds))
    piece = _cut(plan, k_in, k_out)
    frames = piece.at(_frame_times(piece.tf))
    assert frames["in_contact"].all()
    assert piece.tf <= 1.0 or last_seconds is None
    f = frames["normal_force"]
    assert f.max() < 0.81 and np.ptp(f) > 0.01
    times, scale, y_axis, position, f_max = _arrow_keys(piece)
    np.testing.assert_allclose(times, _frame_times(piece.tf), atol=1e-12)
    assert f_max == pytest.approx(f.max(), rel=1e-12)
    _, size = scene_extent(piece)
    np.testing.assert_allclose(scale[:, 1], ARROW_FRACTION * size * f / f.max(), rtol=1e-9)
    p = np.array([piece.joint_path.robot.frame_position(q) for q in frames["q"]])  # SIGMA: p = q on the circle
    np.testing.assert_allclose(position, p, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(p - SECOND_CENTER, axis=1), SECOND_RADIUS, atol=1e-9)
    np.testing.assert_allclose(y_axis, (p - SECOND_CENTER) / SECOND_RADIUS, atol=1e-9)  # the outward normal
    if last_seconds is None:
        s_in, s_out = piece.joint_path.cartesian.contact_intervals[1]
        assert frames["s"][[0, -1]] == pytest.approx([s_in, s_out], abs=1e-12)


def test_a_contact_at_no_force_draws_no_arrow(case1_task):
    """Case 1 at 0 N (a path in contact that the surface does not push on; 40 gridpoints): f_max = 0, and
    the arrow is 1e-6 long at every frame, in contact as outside (not 0 / 0)."""
    plan = plan_contour(replace_task(case1_task, normal_force=0.0), 40)
    frames = plan.at(_frame_times(plan.tf))
    assert frames["in_contact"].any() and np.all(frames["normal_force"] == 0.0)
    _, scale, _, _, f_max = _arrow_keys(plan)
    assert f_max == 0.0
    np.testing.assert_array_equal(scale[:, 1], 1e-6)


def test_a_plan_of_under_20_frames_is_framed_by_every_frames_joints(ur5_plan):
    """The UR5 wipe cut to 17 frames' time (tf in (16/60, 17/60] s, 18 frames) from t = 0.55 s: the joints'
    origins enter the camera's framing at every frame (the tenth part of 18 frames is under one), the last
    one's included, which here moves the scene's centre by more than 1 mm (tests/test_animation.py's
    ``scene_extent`` and ``check_camera``)."""
    from .test_animation import check_camera, decoded

    t = ur5_plan.t_grid
    k0 = int(np.searchsorted(t, 0.55))
    piece = _cut(ur5_plan, k0, int(np.searchsorted(t, t[k0] + 16.5 / 60.0)))
    times = _frame_times(piece.tf)
    assert 16 / 60 < piece.tf <= 17 / 60 and times.size == 18
    center, size = scene_extent(piece)
    assert np.abs(center - _extent_without(piece, times.size - 1)).max() > 1e-3
    commands, _ = scene_commands(piece)
    check_camera(decoded(commands), center, size)


def _extent_without(plan, frame: int) -> np.ndarray:
    """``scene_extent``'s centre with the joints of one frame left out (the path and the trace kept)."""
    import pinocchio as pin

    robot, cartesian = plan.joint_path.robot, plan.joint_path.cartesian
    times = _frame_times(plan.tf)
    pieces = [seg(np.linspace(seg.s_start, seg.s_end, 200), 0) for seg in cartesian.segments]
    tool = [robot.frame_position(q) for q in plan.at(np.linspace(0.0, plan.tf, 20 * times.size))["q"]]
    origins = []
    for q in plan.at(np.delete(times, frame))["q"]:
        pin.forwardKinematics(robot.model, robot.data, q)
        origins += [m.translation.copy() for m in robot.data.oMi]
    everything = np.vstack(pieces + [np.array(tool), np.array(origins), np.zeros((1, 3))])
    return (everything.min(axis=0) + everything.max(axis=0)) / 2


def test_meshcat_is_imported_hiding_only_its_deprecation_warnings(tmp_path, monkeypatch):
    """``_meshcat`` silences the DeprecationWarning of meshcat's import (its server's zmq event loop) and no
    other warning: a stand-in meshcat, first on the path, warns both ways as it is imported."""
    import sys
    import warnings

    from toppra_contact.planning.animation import _meshcat

    (tmp_path / "meshcat").mkdir()
    (tmp_path / "meshcat" / "__init__.py").write_text(
        "import warnings\nwarnings.warn('an old event loop', DeprecationWarning)\n"
        "warnings.warn('something else', UserWarning)\n")
    _meshcat()  # the real one imported first, so that monkeypatch puts it back after the stand-in
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "meshcat")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        module = _meshcat()
    assert module.__file__ == str(tmp_path / "meshcat" / "__init__.py")
    assert [(w.category, str(w.message)) for w in seen] == [(UserWarning, "something else")]
