"""The planner against a reference that shares no code with it (tests/independent.py).

The reference rebuilds the discretized time-optimal problem from Pinocchio (crba, rnea, the tool
point's frame Jacobian), the task file (read with tomllib) and the paper's closed forms for the
path, and solves it as one linear program with HiGHS (tests/lp.py). On the SIGMA cases (Case 1
and Case 2 of the paper), the UR5 wipe, the Panda ball and a held-out UR5 wipe held by tool0's x-axis
(``[robot] tool_rotation``, written by ur5_rotated_tool_text: the reference turns its contact frame with
SciPy, the planner with Pinocchio):

- the planner's grid is its documented even grid (every breakpoint on it, even spacing within
  each piece, intervals shared by length);
- every row the planner hands to toppra equals the reference's, block by block: at the
  gridpoints to rounding (1e-12 of the row's scale), at the midpoints (evaluated here, interpolated
  there) within the error of the quintic that the planner interpolates them with
  (0.0206 delta^6 max|v^(6)|, estimated from the reference's own sixth differences);
- the linear program over the planner's rows has the reference's optimum to 1e-9 relative
  (HiGHS's tolerances: the two problems differ only by the midpoint interpolation);
- the plan's own profile keeps every reference row to 1e-9, and its tf is at least the
  reference optimum and at most 2 N TINY relative above it. That is toppra's fixed margin: its
  forward pass lowers each x_i+1 by up to TINY = 1e-8 (scaled units, x of order 1), and the
  planner narrows each box by what that can move a row (constraints/scaling.py); each effect is of
  relative order N TINY on tf. Seen: 9.3e-6 (Case 1, 1000 gridpoints), 5.0e-6 (Case 2),
  1.5e-6 and 1.8e-6 (UR5, Panda, 400), 1.45e-6 (the UR5 held by tool0's x-axis, 400), printed
  with ``-s``.

The arms plan without their velocity limits here: the reference models the torque rows, the
contact and the path; the joint speed caps are tested in test_joint_speed.py.

A dropped contact-force term, a flipped sign in an interpolation row, a shifted midpoint stencil or
an uneven grid each fail these tests (tried on scratch copies of the planner; docs/development.md). A
tool_rotation dropped by either side fails the tool-axis check of test_the_arms_joint_path_is_the_tasks on
the rotated UR5 (tool0's z-axis where its x-axis should be: the axis at 90 degrees to -n); the rows cannot
see it, the contact point and its Jacobian's linear rows being the same in either frame. The order of the
three turns is checked against a URDF's fixed joint (test_the_references_contact_frame_is_the_urdf_fixed_joints_origin).
"""

from __future__ import annotations

import ast
import dataclasses
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import null_space
from toppra.constants import TINY

from toppra_contact import load_task, plan_contour

from . import independent as ref
from .conftest import PANDA_TASK, SIGMA, SIGMA_GRIDPOINTS, UR5_TASK
from .lp import duration, solve_lp

HERE = Path(__file__).resolve().parent
#: Gridpoints of the arms' plans here (the SIGMA ones use the session's SIGMA_GRIDPOINTS).
ARM_GRIDPOINTS = 400
#: Rows at gridpoints: both sides evaluate the same closed forms and Pinocchio algorithms, so
#: they differ by rounding only (seen: 4e-15 of the rows' scale).
ROW_RTOL = 1e-12
#: The planner's LP and the reference's: HiGHS solves both to its default tolerances (1e-7 on
#: feasibility, of rows of size 1), the rows differ only at the midpoints, by < 1e-8.
LP_RTOL = 1e-9
#: The interpolation error of a quintic at an interval's midpoint: |prod (m - s_j)| / 6! over the
#: planner's stencil (up to 4.5 intervals away at a piece's end: 14.77 delta^6 / 720).
QUINTIC_ERROR = 14.77 / 720.0


def ur5_rotated_tool_text() -> str:
    """UR5_TASK held by tool0's x-axis (docs/arms.md "Tool frame"): the pad 5 cm along x, the contact frame
    pitched 90 degrees (its z-axis, the tool axis of orientation = "normal", is tool0's x-axis), and a q0 with
    tool0's x-axis down, wrist 2 at -1.57 rad (away from the UR5's wrist singularity at 0)."""
    text = UR5_TASK.read_text(encoding="utf-8")
    robot = ('tool_offset = [0.0, 0.0, 0.05]\n'
             'q0 = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]   # elbow up, flange pointing down\n')
    assert robot in text and 'orientation = "normal"' in text
    return text.replace(robot, 'tool_offset = [0.05, 0.0, 0.0]\ntool_rotation = [0.0, 90.0, 0.0]\n'
                               'q0 = [0.0, -1.57, 1.57, 0.0, -1.57, -1.57]   # tool0\'s x-axis down\n')


#: Each case's task file, or a function that writes its text (into the module's tmp folder: case_files).
CASES = {
    "sigma case 1": SIGMA / "case1.toml",
    "sigma case 2": SIGMA / "case2.toml",
    "ur5 wipe": UR5_TASK,
    "panda ball": PANDA_TASK,
    "ur5 wipe rotated tool": ur5_rotated_tool_text,
}


@pytest.fixture(scope="module")
def case_files(tmp_path_factory) -> dict[str, Path]:
    """Each case's task file, the written ones in a tmp folder (no relative paths in them: UR5_TASK has none)."""
    folder = tmp_path_factory.mktemp("independent_cases")
    files = {}
    for name, case in CASES.items():
        if callable(case):
            files[name] = folder / f"{name.replace(' ', '_')}.toml"
            files[name].write_text(case(), encoding="utf-8")
        else:
            files[name] = case
    return files


def test_the_reference_imports_nothing_of_the_planner():
    for name in ("independent.py", "lp.py"):
        tree = ast.parse((HERE / name).read_text())
        imported = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        imported += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not [m for m in imported if m.startswith("toppra_contact") or m.startswith(".")], (name, imported)


def test_the_reference_refuses_a_robot_key_it_does_not_model(tmp_path):
    """A [robot] key the planner reads and the reference ignored would compare both against another task."""
    file = tmp_path / "task.toml"
    text = UR5_TASK.read_text(encoding="utf-8")
    file.write_text(text.replace("[robot]\n", "[robot]\nnew_key = 1\n"), encoding="utf-8")
    with pytest.raises(ValueError, match="new_key not modelled"):
        ref.read_task(file)
    for case in CASES.values():  # every case's keys are modelled
        text = case() if callable(case) else case.read_text(encoding="utf-8")
        assert set(tomllib.loads(text)["robot"]) <= ref.ROBOT_KEYS


@pytest.mark.parametrize("section, line", [
    ("contact", "friction = 0.3"), ("limits", "margin = 0.1"), ("path", "tilt = [5.0, 0.0]"), ("surface", "inside = true"),
])
def test_the_reference_refuses_any_key_it_does_not_model(tmp_path, section, line):
    """Beyond [robot]: a friction, a margin, a tilt the reference ignored would make it solve another problem."""
    file = tmp_path / "task.toml"
    text = UR5_TASK.read_text(encoding="utf-8")
    header = re.compile(rf"^\[{section}\][^\n]*\n", re.MULTILINE)  # the header line, its comment too
    assert header.search(text)
    file.write_text(header.sub(lambda m: m.group(0) + line + "\n", text, count=1), encoding="utf-8")
    with pytest.raises(ValueError, match=f"\\[{section}\\] {line.split()[0]} not modelled"):
        ref.read_task(file)
    file.write_text(text + "\n[process]\nspeed = 0.1\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"the section \[process\] not modelled"):
        ref.read_task(file)


#: A one-joint arm whose link ``tool`` is ``arm`` moved and turned by a fixed joint's <origin xyz rpy> (radians).
ROTATED_TOOL_URDF = """<robot name="rotated_tool">
  <link name="base"/>
  <link name="arm">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0.6 0 0.8"/>
    <limit effort="1" velocity="1" lower="-3" upper="3"/></joint>
  <joint name="mount" type="fixed"><parent link="arm"/><child link="tool"/><origin xyz="{xyz}" rpy="{rpy}"/></joint>
</robot>
"""


@pytest.mark.parametrize("rpy", [[0.0, 90.0, 0.0], [30.0, -50.0, 70.0], [-120.0, 10.0, 200.0]])
def test_the_references_contact_frame_is_the_urdf_fixed_joints_origin(tmp_path, rpy):
    """The reference's own convention (SciPy) against urdfdom's <origin rpy>, the planner out of it: the order
    of the three turns matters for these angles (the UR5 case's single pitch cannot tell it)."""
    xyz = [0.05, 0.01, -0.02]
    urdf = tmp_path / "rotated_tool.urdf"
    numbers = lambda values: " ".join(repr(float(v)) for v in values)  # noqa: E731
    urdf.write_text(ROTATED_TOOL_URDF.format(xyz=numbers(xyz), rpy=numbers(np.radians(rpy))), encoding="utf-8")
    robot = {"urdf": urdf.name, "frame": "arm", "tool_offset": xyz, "tool_rotation": rpy}
    task = ref.Task(None, None, 0.0, [1.0], robot, tmp_path, "line", None)
    m = ref.load_model(task)
    urdf_model = pin.buildModelFromUrdf(str(urdf))
    urdf_data, urdf_tool = urdf_model.createData(), urdf_model.getFrameId("tool")
    for q in np.linspace(-3.0, 3.0, 5)[:, None]:
        pin.framesForwardKinematics(urdf_model, urdf_data, q)
        expected, got = urdf_data.oMf[urdf_tool], ref.tool_pose(m, q)
        np.testing.assert_allclose(got.rotation, expected.rotation, atol=1e-12)
        np.testing.assert_allclose(got.translation, expected.translation, atol=1e-12)


def test_the_paths_are_the_papers_closed_forms():
    """(5.8) and (5.12) as printed: our closed forms from the rounded points (5.4) agree to their digits.

    The points of (5.4) are given to 4 decimals (the entry 2.3e-5 m off the circle), so the
    coefficients derived from them differ from the printed ones by up to 1e-3 (e_5 = 6.7570 against
    6.758, e_6 = -1.2098 against -1.2104, an extrapolation to s = 0), and s_2 by 1.3e-4 (0.63337 against 0.6335: the exit point's rounding
    moves its angle by up to 2e-4 rad); s_f is 0.99991 against the paper's 1.
    """
    case1 = ref.read_task(SIGMA / "case1.toml").path
    s = case1.breakpoints
    np.testing.assert_allclose(s[1:], [0.3464, 0.6335, 1.0], atol=2e-4)
    a = case1.pieces[0].velocity(np.array([0.1]))[0]
    c = case1.pieces[2].velocity(np.array([0.8]))[0]
    np.testing.assert_allclose([a[0], a[1], c[0], c[1]], [-0.7788, 0.6273, 0.0776, -0.997], atol=2e-4)
    theta = 2.0 * s[1:3] - 2.0  # (5.6): x = 0.5 cos(2s - 2), y = 1.5 + 0.5 sin(2s - 2)
    p = case1.evaluate(s[1:3], np.array([False, True]))[0]
    np.testing.assert_allclose(p[:, :2], np.c_[0.5 * np.cos(theta), 1.5 + 0.5 * np.sin(theta)], atol=2e-4)
    case2 = ref.read_task(SIGMA / "case2.toml").path
    for piece, printed, s_mid in ((case2.pieces[0], [5.036, -2.5231, 0.4, -1.0589, 0.994, 0.8], 0.1),
                                  (case2.pieces[2], [-1.614, 2.7139, -0.7, -4.7475, 6.758, -1.2104], 0.8)):
        dd = piece.acceleration(np.array([s_mid]))[0] / 2.0  # d_1, d_4 (e_1, e_4)
        d1 = piece.velocity(np.array([0.0]))[0]  # d_2, d_5
        d0 = piece.position(np.array([0.0]))[0]  # d_3, d_6
        ours = [dd[0], d1[0], d0[0], dd[1], d1[1], d0[1]]
        np.testing.assert_allclose(ours, printed, atol=1e-3)


@dataclass
class Reference:
    """One case: the reference's task and model, the planner's plan, the rows of both per piece, the LPs."""

    task: ref.Task
    model: ref.Model
    plan: object
    rows: list[ref.GridRows]
    planner_rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    x_reference: np.ndarray
    x_planner: np.ndarray
    joint: object


def _planner_joint(plan, task: ref.Task):
    """Q, Q', Q'' from the planner's inverse kinematics (checked in test_the_arms_joint_path_is_the_tasks)."""
    joint_path = plan.joint_path

    def samples(s: np.ndarray, left: np.ndarray) -> ref.JointSamples:
        nq = joint_path.dof
        q, B, Bbar = (np.empty((s.size, nq)) for _ in range(3))
        for side, mask in (("left", left), ("right", ~left)):
            if mask.any():
                js = joint_path.evaluate(s[mask], side)
                q[mask], B[mask], Bbar[mask] = js.q, js.B, js.Bbar
        p, _, _, contact = task.path.evaluate(s, left)
        return ref.JointSamples(q, B, Bbar, p, contact)

    return samples


def _build(name: str, file: Path, plan) -> Reference:
    task = ref.read_task(file)
    model = ref.load_model(task)
    if name.startswith("sigma"):
        def joint(s, left):
            return ref.sigma_joint_samples(task.path, s, left)
    else:
        joint = _planner_joint(plan, task)
    grids = ref.pieces_between(plan.gridpoints, ref.rest_points(task.path))
    assert len(grids) == len(plan.subproblems)
    rows, planner_rows = [], []
    for grid, sub in zip(grids, plan.subproblems):
        np.testing.assert_array_equal(sub.gridpoints, grid)
        rows.append(ref.reference_rows(model, task, grid, joint))
        (torque,) = [c for c in sub.constraints if type(c).__name__ == "ContactTorqueConstraint"]
        a, b, c, F, h, _, _ = torque.compute_constraint_params(sub.instance.path, sub.gridpoints)
        np.testing.assert_array_equal(h, 1.0)
        planner_rows.append((a, b, c, F, h))
    x_reference = solve_lp([ref.lp_block(r) for r in rows])
    x_planner = solve_lp([(g, p) for g, p in zip(grids, planner_rows)])
    assert x_reference is not None and x_planner is not None
    return Reference(task, model, plan, rows, [p[:3] for p in planner_rows], x_reference, x_planner, joint)


@pytest.fixture(scope="module")
def references(request) -> dict:
    return {}


@pytest.fixture(params=list(CASES))
def reference(request, references, case_files) -> Reference:
    name = request.param
    if name not in references:
        if name == "sigma case 1":
            plan = request.getfixturevalue("case1_plan")
        elif name == "sigma case 2":
            plan = request.getfixturevalue("case2_plan")
        else:  # the torque rows and the contact alone: no velocity limits (module docstring)
            task = dataclasses.replace(load_task(case_files[name]), velocity_limit=None)
            plan = plan_contour(task, ARM_GRIDPOINTS)
        references[name] = _build(name, case_files[name], plan)
    return references[name]


def test_the_grid_is_even_on_each_piece(reference):
    """make_gridpoints' documented even grid: breakpoints on it, even steps per piece, intervals by length."""
    grid = reference.plan.gridpoints
    breaks = reference.task.path.breakpoints
    n = grid.size
    assert n == (SIGMA_GRIDPOINTS if reference.task.robot.get("urdf") else ARM_GRIDPOINTS)
    lengths = np.diff(breaks)
    counts = []
    for a, b in zip(breaks[:-1], breaks[1:]):
        inside = grid[(grid >= a - ref.SAME_POINT) & (grid <= b + ref.SAME_POINT)]
        assert abs(inside[0] - a) <= ref.SAME_POINT and abs(inside[-1] - b) <= ref.SAME_POINT
        steps = np.diff(inside)
        np.testing.assert_allclose(steps, (b - a) / steps.size, rtol=1e-9)
        counts.append(steps.size)
    assert sum(counts) == n - 1
    # the largest-remainder share of the n - 1 - 2k intervals beyond two per piece
    share = (n - 1 - 2 * len(lengths)) * lengths / lengths.sum()
    assert np.all(np.abs(np.array(counts) - 2 - share) < 1.0)


def test_the_arms_joint_path_is_the_tasks(reference):
    """Q, Q', Q'' of the planner's IK against Pinocchio's forward kinematics of the reference path P(s).

    FK(Q) = P to 1e-9 m; J Q' = P' and the classical acceleration at (Q, Q', Q'') = P'' to 1e-9;
    Q', Q'' against central differences (h = 1e-4: error 1e-8 relative); in contact the tool's z axis
    is -n (orientation = "normal": the reference's contact frame, turned by its own tool_rotation, so
    tool0's x-axis on the rotated UR5); the Panda's redundancy is the posture law of docs/arms.md
    (N^T (Q - Q(0)) = 0, N the null space of the task Jacobian at Q(0), and Q(0) - q0 in its complement).
    """
    if reference.task.robot.get("urdf"):
        # SIGMA: Q = (x, y) exactly; Pinocchio's forward kinematics says the tool is there
        task, m = reference.task, reference.model
        s = reference.plan.gridpoints[::50]
        js = reference.joint(s, np.zeros(s.size, bool))
        for q, B, p in zip(js.q, js.B, js.p):
            np.testing.assert_allclose(ref.tool_pose(m, q).translation, p, atol=1e-15)
            np.testing.assert_allclose(ref.tool_jacobian(m, q)[:3, :] @ B, np.r_[B, 0.0], atol=1e-15)
        return
    task, m, joint = reference.task, reference.model, reference.joint
    grid = reference.plan.gridpoints
    s = np.concatenate([grid, 0.5 * (grid[:-1] + grid[1:]), task.path.breakpoints[1:-1]])
    left = np.zeros(s.size, bool)
    left[-(task.path.breakpoints.size - 2):] = True
    left[grid.size - 1] = True
    js = joint(s, left)
    p, dp, ddp, contact = task.path.evaluate(s, left)
    for i in range(s.size):
        np.testing.assert_allclose(ref.tool_pose(m, js.q[i]).translation, p[i], atol=1e-9)
        np.testing.assert_allclose(ref.tool_jacobian(m, js.q[i])[:3] @ js.B[i], dp[i], atol=1e-9)
        np.testing.assert_allclose(ref.tool_acceleration(m, js.q[i], js.B[i], js.Bbar[i])[:3], ddp[i], atol=1e-9)
    normals = task.surface.normal(p[contact])
    axes = np.array([ref.tool_pose(m, q).rotation[:, 2] for q in js.q[contact]])
    np.testing.assert_allclose(np.sum(axes * normals, axis=1), -1.0, atol=1e-12,
                               err_msg="the contact frame's z-axis is not -n")
    # central differences away from the breakpoints
    h = 1e-4
    breaks = task.path.breakpoints
    centre = grid[1:-1:7]
    centre = centre[np.min(np.abs(centre[:, None] - breaks[None, :]), axis=1) > 2 * h]
    right = np.zeros(centre.size, bool)
    at, before, after = joint(centre, right), joint(centre - h, right), joint(centre + h, right)
    scale_B = np.abs(at.B).max()
    np.testing.assert_allclose(at.B, (after.q - before.q) / (2 * h), atol=1e-6 * scale_B)
    np.testing.assert_allclose(at.Bbar, (after.B - before.B) / (2 * h), atol=1e-5 * np.abs(at.Bbar).max())
    if m.model.nq > 6:  # redundant: the posture law
        q_start = joint(np.array([0.0]), np.array([False])).q[0]
        pin.computeJointJacobians(m.model, m.data, q_start)
        N = null_space(ref.tool_jacobian(m, q_start))
        assert N.shape[1] == m.model.nq - 6
        q0 = np.asarray(task.robot["q0"], float)
        np.testing.assert_allclose(N.T @ (q_start - q0), 0.0, atol=1e-9)
        np.testing.assert_allclose((js.q - q_start) @ N, 0.0, atol=1e-9)


def _blocks(rows_a: np.ndarray, nq: int) -> list[slice]:
    return [slice(k * nq, (k + 1) * nq) for k in range(3)]


def test_every_row_is_the_references(reference):
    """Each block [T_0 | T_1 | P] of each gridpoint's row, in (u, x, 1), against the reference's."""
    nq = reference.model.model.nq
    for rows, (a, b, c) in zip(reference.rows, reference.planner_rows):
        assert a.shape == rows.a.shape
        for name, mine, theirs in (("a", rows.a, a), ("b", rows.b, b), ("c", rows.c, c)):
            t0, t1, P = _blocks(mine, nq)
            # of the quantity, at least the box's half-width 1: its joints share the box
            scale = np.full(mine.shape[1], max(1.0, np.abs(mine).max()))
            for block in (t0, t1):
                err = np.abs(theirs[:, block] - mine[:, block]) / scale[block]
                assert err.max() <= ROW_RTOL, (name, block, err.max(), np.unravel_index(err.argmax(), err.shape))
            # P = 2 T_m - ...: twice the quintic's error at the midpoint, |v^(6)| delta^6 QUINTIC_ERROR,
            # with |v^(6)| delta^6 from the sixth differences of the reference's values at the gridpoints
            # of each piece of the path (its own one-sided values at its ends). Those average v^(6) over
            # six steps and fall short of its peak where it varies fast near a piece's end (by up to 1.9
            # times on the Panda's approach, where the tool turns onto the ball): the bound takes four times
            # the largest.
            bound = np.empty((a.shape[0] - 1, nq))
            for i, j in _path_pieces(rows.gridpoints, reference.task.path.breakpoints):
                values = _piece_values(rows, name, i, j, nq)
                sixth = np.abs(np.diff(values, 6, axis=0)).max(axis=0) if j - i >= 6 else np.abs(values).max(axis=0)
                bound[i:j] = 2.0 * 4.0 * QUINTIC_ERROR * sixth + ROW_RTOL * scale[P]
            err = np.abs(theirs[:-1, P] - mine[:-1, P])
            assert np.all(err <= bound), (name, (err / bound).max())
            print(f"{name}: midpoint rows off by {err.max():.2e} at most, {(err / bound).max():.2g} of the bound")


def _piece_values(rows: ref.GridRows, name: str, i: int, j: int, nq: int) -> np.ndarray:
    """a, b or c of T at the gridpoints i..j, one piece of the path: starts, then the end's left-hand value."""
    mine = getattr(rows, name)
    end = mine[j - 1, nq : 2 * nq]  # T_1 of the piece's last interval: (a + 2 delta b, b, c) at s_j^-
    if name == "a":
        end = end - 2.0 * (rows.gridpoints[j] - rows.gridpoints[j - 1]) * rows.b[j - 1, nq : 2 * nq]
    return np.vstack([mine[i:j, :nq], end])


def _path_pieces(grid: np.ndarray, breakpoints: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) gridpoint index of each piece of the path within ``grid``."""
    at = [int(np.flatnonzero(np.abs(grid - b) <= ref.SAME_POINT)[0]) for b in breakpoints
          if grid[0] - ref.SAME_POINT <= b <= grid[-1] + ref.SAME_POINT]
    return list(zip(at[:-1], at[1:]))


def test_the_planners_lp_has_the_references_optimum(reference):
    tf_ref = duration(reference.plan.gridpoints, reference.x_reference)
    tf_planner = duration(reference.plan.gridpoints, reference.x_planner)
    print(f"LP over the reference's rows tf = {tf_ref:.12f} s, over the planner's {tf_planner:.12f} s")
    assert tf_planner == pytest.approx(tf_ref, rel=LP_RTOL)


def test_the_plan_keeps_every_reference_row_and_is_optimal(reference):
    plan = reference.plan
    x_plan = plan.sd**2
    tf_ref = duration(plan.gridpoints, reference.x_reference)
    gap = (plan.tf - tf_ref) / tf_ref
    n = plan.gridpoints.size
    print(f"TOPP-RA tf = {plan.tf:.12f} s, reference LP {tf_ref:.12f} s, relative gap {gap:.2e} (bound {2 * n * TINY:.1e})")
    assert -LP_RTOL <= gap <= 2.0 * n * TINY
    start = 0
    for rows in reference.rows:
        g = rows.gridpoints
        x = x_plan[start : start + g.size]
        start += g.size - 1
        u = np.diff(x) / (2.0 * np.diff(g))
        values = rows.a[:-1] * u[:, None] + rows.b[:-1] * x[:-1, None] + rows.c[:-1]  # the last row's u is free
        assert np.abs(values).max() <= 1.0 + LP_RTOL
