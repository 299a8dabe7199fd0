"""Several contacts in sequence: robots/sigma/two_circles.toml (approach, circle A, transfer, circle B, retract).

Circle A is the paper's (centre (0, 1.5), r = 0.5, 1 N, the points of Case 1);
circle B has centre (0.9, 1.3), r = 0.25, and a force table 0.3 -> 0.8 -> 0.3 N.
All free pieces are lines, so the tool stops at each of the four transitions and
the plan is five independent rest-to-rest sub-problems (Theorem 4.1).
"""

import json
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import GeometryError, TaskError, parse_task, plan_contour

from .cli_runner import run_cli
from .conftest import SIGMA
from .sigma_arc import rest_to_rest_arc_time

START = np.array([0.4, 0.8, 0.0])
CIRCLES = [  # centre, radius, entry, exit
    (np.array([0.0, 1.5, 0.0]), 0.5, np.array([0.1303, 1.0173, 0.0]), np.array([0.3716, 1.1654, 0.0])),
    (np.array([0.9, 1.3, 0.0]), 0.25, np.array([0.65, 1.3, 0.0]), np.array([0.9, 1.05, 0.0])),
]
TABLE = ([0.0, 0.5, 1.0], [0.3, 0.8, 0.3])


def _on_circle(centre, radius, p):
    return centre + radius * (p - centre) / np.linalg.norm(p - centre)


def _expected_breakpoints():
    """0, s1, s2, s3, s4, sf from the points: chord lengths of the lines, r * angle of the arcs."""
    s, out, point = 0.0, [0.0], START
    for centre, radius, entry, exit in CIRCLES:
        p1, p2 = _on_circle(centre, radius, entry), _on_circle(centre, radius, exit)
        s += np.linalg.norm(p1 - point)
        out.append(s)
        a1, a2 = (np.arctan2(p[1] - centre[1], p[0] - centre[0]) for p in (p1, p2))
        s += radius * ((a2 - a1) % (2 * np.pi))
        out.append(s)
        point = p2
    out.append(s + np.linalg.norm(START - point))
    return np.array(out)


def test_breakpoints_surfaces_and_rests(two_circles_plan):
    path = two_circles_plan.joint_path.cartesian
    np.testing.assert_allclose(path.breakpoints, _expected_breakpoints(), atol=1e-12)
    kinds = [None if surf is None else surf.radius for surf in path.surfaces]
    assert kinds == [None, 0.5, None, 0.25, None]
    transitions = two_circles_plan.transitions
    assert [tr.s for tr in transitions] == pytest.approx(path.breakpoints[1:-1].tolist(), abs=0)
    assert all(tr.rest and not tr.tangent and tr.impulse == 0.0 for tr in transitions)
    assert len(two_circles_plan.subproblems) == 5
    for tr in transitions:
        i = int(np.flatnonzero(two_circles_plan.gridpoints == tr.s)[0])
        assert two_circles_plan.sd[i] == 0.0


def test_free_pieces_are_bang_bang_closed_form(two_circles_plan):
    """Rest to rest on a unit-speed line with |T_i| <= 1, M = I: tau = 2 sqrt(L / sdd_max), to 1e-3 s."""
    plan = two_circles_plan
    b = plan.joint_path.cartesian.breakpoints
    times = [plan.time_at(s) for s in b]
    for k in (0, 2, 4):
        direction = plan.joint_path.cartesian.segments[k].coeffs[1, :2]
        sdd_max = 1.0 / np.abs(direction).max()
        assert times[k + 1] - times[k] == pytest.approx(2.0 * np.sqrt((b[k + 1] - b[k]) / sdd_max), abs=1e-3)


def test_contact_pieces_match_independent_solutions(two_circles_task):
    """Each contact piece against scipy's phase-plane integration (its circle, its force).

    4000 gridpoints; TOPP-RA's first-order error stays below 1e-3 relative there
    (see test_force_profile), and it lies above the continuous optimum.
    """
    plan = plan_contour(two_circles_task, 4000)
    path = plan.joint_path.cartesian
    forces = [lambda s: 1.0, None]
    for k, ((centre, radius, _, _), (s1, s2)) in enumerate(zip(CIRCLES, path.contact_intervals)):
        p1 = path.evaluate([s1])[0]
        force = forces[k] or (lambda s, s1=s1, s2=s2: np.interp((s - s1) / (s2 - s1), *TABLE))
        tau = rest_to_rest_arc_time(s1, s2, np.arctan2(p1[1] - centre[1], p1[0] - centre[0]), radius, force)
        duration = plan.time_at(s2) - plan.time_at(s1)
        assert duration == pytest.approx(tau, rel=1e-3)
        assert duration >= tau * (1 - 1e-6)


def test_dense_samples_forces_where_they_belong_and_every_limit(two_circles_plan):
    """Samples: the tool on the circle of its contact piece, the force asked there, 0 in free space.

    Torque tolerance 1e-5: the rows hold at both ends of each interval, and inside
    one the torque departs from its chord by at most delta^2/8 max|T''|; on circle B
    (r = 0.25) T turns at 4 rad per unit s, |T''| ~ 16 |T|, and delta = 1.9e-3, so
    about 7e-6 (on the paper's circle, r = 0.5, it is 4x smaller).
    """
    out = two_circles_plan.sample(3)
    s, f, p = out["s"], out["normal_force"], out["q"]
    b = two_circles_plan.joint_path.cartesian.breakpoints
    free = (s < b[1]) | ((s > b[2]) & (s < b[3])) | (s > b[4])
    assert np.all(f[free] == 0.0)
    for k, (centre, radius, _, _) in enumerate(CIRCLES):
        s1, s2 = b[1 + 2 * k], b[2 + 2 * k]
        inside = (s > s1) & (s < s2)
        phi = np.sum((p[inside] - centre[:2]) ** 2, axis=1) - radius**2
        np.testing.assert_allclose(phi, 0.0, atol=1e-12)
        asked = 1.0 if k == 0 else np.interp((s[inside] - s1) / (s2 - s1), *TABLE)
        np.testing.assert_allclose(f[inside], asked, atol=1e-12)
        # and in free space the tool stays off both circles
        phi_free = np.sum((p[free] - centre[:2]) ** 2, axis=1) - radius**2
        assert np.all(phi_free > -1e-12)
    assert np.abs(out["tau"]).max() <= 1.0 + 1e-5
    assert np.abs(two_circles_plan.sample(0)["tau"]).max() <= 1.0 + 1e-9  # at the gridpoints themselves
    assert np.all(np.diff(out["t"]) > 0)


def test_cli_json_and_out_arrays(tmp_path):
    """The summary keeps its keys (entry = first entry, exit = last exit) and lists both contacts;
    the --out torques are RNEA minus J^T n f with each circle's own normal."""
    out = tmp_path / "two.npz"
    res = run_cli("plan", SIGMA / "two_circles.toml", "--json", "--gridpoints", "800", "--out", out)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    b = _expected_breakpoints()
    assert summary["breakpoints"]["s1"] == pytest.approx(b[1]) and summary["breakpoints"]["s2"] == pytest.approx(b[4])
    assert set(summary["durations"]) == {"approach", "contact", "retract"}
    assert sum(summary["durations"].values()) == pytest.approx(summary["tf"], rel=1e-12)
    first, second = summary["contacts"]
    assert first["t_entry"] == summary["t_entry"] and second["t_exit"] == summary["t_exit"]
    assert first["t_exit"] < second["t_entry"]
    assert first["normal_force"] == {"min": 1.0, "max": 1.0}
    assert 0.3 <= second["normal_force"]["min"] < second["normal_force"]["max"] <= 0.8
    d = np.load(out)
    model = pin.buildModelFromUrdf(str(SIGMA / "sigma.urdf"))
    data = model.createData()
    fid = model.getFrameId("tool")
    for i in range(0, d["t"].size, 5):
        q, f = d["q"][i], d["normal_force"][i]
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[fid].translation
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        normal = np.zeros(3)
        if f > 0:
            centre, radius = min(CIRCLES, key=lambda c: abs(np.linalg.norm(p - c[0]) - c[1]))[:2]
            normal = (p - centre) / radius
        expected = pin.rnea(model, data, q, d["qd"][i], d["qdd"][i]) - J.T @ normal * f
        np.testing.assert_allclose(d["tau"][i], expected, atol=1e-12)


def _document():
    doc = tomllib.loads((SIGMA / "two_circles.toml").read_text())
    doc["robot"]["urdf"] = str(SIGMA / "sigma.urdf")
    return doc


def test_tangent_blends_need_no_stop(two_circles_plan):
    """approach = "quadratic": quadratic approach and retract, a cubic transfer tangent to both circles.

    Every transition is then tangent (4.23, 4.24) with P' continuous, the tool does
    not stop, the plan is one TOPP-RA instance, and it is faster than with lines.
    """
    doc = _document()
    doc["path"]["approach"] = "quadratic"
    plan = plan_contour(parse_task(doc))
    path = plan.joint_path.cartesian
    for tr in plan.transitions:
        assert tr.tangent and not tr.rest and abs(tr.impulse) < 1e-12
        np.testing.assert_allclose(path.evaluate([tr.s], 1, "left"), path.evaluate([tr.s], 1, "right"), atol=1e-12)
        i = int(np.flatnonzero(plan.gridpoints == tr.s)[0])
        assert plan.sd[i] > 0.1
    assert len(plan.subproblems) == 1
    assert plan.tf < two_circles_plan.tf - 0.5
    # at the gridpoints, where TOPP-RA imposes them, the limits hold to the solver's precision
    assert np.abs(plan.sample(0)["tau"]).max() <= 1.0 + 1e-9
    # inside an interval the torque leaves its chord by at most delta^2/8 max|T''|: the cubic
    # transfer turns sharply (|P'''| = 71), |T''| ~ 2 |P'''| |sdd| ~ 140, delta = 1.9e-3: 6e-5
    # (measured 2.9e-5, and 6.9e-6 at twice the gridpoints: second order)
    assert np.abs(plan.sample(3)["tau"]).max() <= 1.0 + 1e-4


@pytest.mark.parametrize(
    "change, error, message",
    [
        (lambda d: d.update(surface={"kind": "cylinder"}), TaskError, "cannot be combined with [[contact_segment]]"),
        (lambda d: d["path"].update(entry=[0.1, 1.0, 0.0]), TaskError, "[path] entry cannot be combined"),
        (lambda d: d["contact_segment"][1].pop("exit"), TaskError, "[[contact_segment]] 2: missing key 'exit'"),
        (
            lambda d: d["contact_segment"][1]["surface"].pop("radius"),
            TaskError,
            "[[contact_segment]] 2 surface: missing key 'radius'",
        ),
        (
            lambda d: d["contact_segment"][0].update(normal_force=-1.0),
            TaskError,
            "[[contact_segment]] 1 normal_force = -1.0 is negative",
        ),
        (lambda d: d["contact_segment"][0].update(colour=1), TaskError, "unknown key(s) ['colour']"),
        (lambda d: d.update(contact_segment=[]), TaskError, "array of tables"),
        # a transfer from circle A to the far side of circle B cuts through B
        (
            lambda d: d["contact_segment"][1].update(entry=[1.15, 1.3, 0.0], exit=[0.9, 1.55, 0.0]),
            GeometryError,
            "transfer 1 segment cuts through the surface of contact segment 2",
        ),
    ],
)
def test_bad_multi_contact_tasks(change, error, message):
    doc = _document()
    change(doc)
    with pytest.raises(error) as err:
        plan_contour(parse_task(doc))
    assert message in str(err.value)
