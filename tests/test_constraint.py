"""The contact torque constraint against the paper's closed forms (5.14)-(5.16), (5.19)-(5.21)."""

import numpy as np
import pytest
from toppra.constraint import DiscretizationType

from toppra_contact import ContactTorqueConstraint, JointPath, Robot, constant_force, contour_path

from .conftest import SIGMA
from .test_path import CIRCLE, P0, P1, P2


@pytest.fixture(scope="module")
def robot():
    return Robot.from_urdf(SIGMA / "sigma.urdf", "tool")


def paper_torque(path, s, side, sdd, x):
    """T from (5.14)-(5.16) and (5.19)-(5.21): T = P' sdd + P'' sd^2 - D^T lambda u (M = I, F = 0)."""
    k = int(path.segment_index(np.array([s]), side)[0])
    dp, ddp = path.segments[k](s, 1)[0][:2], path.segments[k](s, 2)[0][:2]
    T = dp * sdd + ddp * x
    if path.surfaces[k] is not None:
        p = path.segments[k](s)[0]
        T -= np.array([2 * p[0], 2 * (p[1] - 1.5)])  # lambda = 1, |D| = 1 on the circle
    return T


@pytest.mark.parametrize("approach", ["line", "quadratic"])
def test_coefficients_match_closed_form_on_both_sides_of_breakpoints(robot, approach):
    cart = contour_path(CIRCLE, P0, P1, P2, None, approach, "ccw")
    joint = JointPath(robot, cart)
    con = ContactTorqueConstraint([1.0, 1.0], constant_force(1.0), DiscretizationType.Collocation)
    _, s1, s2, sf = cart.breakpoints
    for s in (0.1, s1, 0.5, s2, 0.8):
        for side in ("left", "right"):
            a, b, c = (x[0] for x in con.coefficients(joint, joint.evaluate([s], side), side))
            for sdd, x in ((0.3, 0.0), (-0.2, 0.5)):
                np.testing.assert_allclose(a * sdd + b * x + c, paper_torque(cart, s, side, sdd, x), atol=1e-12)


def test_interpolation_rows_use_left_limits_at_breakpoints(robot):
    cart = contour_path(CIRCLE, P0, P1, P2, None, "quadratic", "ccw")
    joint = JointPath(robot, cart)
    con = ContactTorqueConstraint([1.0, 1.0], constant_force(1.0))
    _, s1, s2, sf = cart.breakpoints
    grid = np.array([0.0, 0.2, s1, 0.5, s2, sf])
    a, b, c, F, g, _, _ = con.compute_constraint_params(joint, grid)
    # three blocks of 2 joints per row: T at s_i, at s_i+1, and the midpoint's Bernstein control point
    assert a.shape == (6, 6) and F.shape == (12, 6)
    # row 1 ends at s1: its second block is the free side (no contact force: c = 0)
    np.testing.assert_allclose(c[1, 2:4], 0.0, atol=1e-15)
    # row 2 starts at s1 on the contact side: c = -D^T lambda
    p1 = cart.evaluate([s1])[0]
    np.testing.assert_allclose(c[2, :2], -np.array([2 * p1[0], 2 * (p1[1] - 1.5)]), atol=1e-12)
    # row 3 ends at s2 on the contact side, row 4 starts there on the free side
    assert np.linalg.norm(c[3, 2:4]) == pytest.approx(1.0)
    np.testing.assert_allclose(c[4, :2], 0.0, atol=1e-15)
    # the second block's a includes 2 delta b (x_i+1 = x_i + 2 delta u_i)
    a_end, b_end, _ = (x[0] for x in con.coefficients(joint, joint.evaluate([s1], "left"), "left"))
    np.testing.assert_allclose(a[1, 2:4], a_end + 2 * (s1 - 0.2) * b_end, atol=1e-12)


def test_two_block_rows_are_the_first_two_of_the_midpoint_rows(robot):
    """``midpoints=False`` gives toppra's two-block interpolation rows: T at s_i and at s_i+1 (with
    x_i+1 = x_i + 2 delta u), the same as the first two blocks of the default rows, and the box |v| <= 1."""
    cart = contour_path(CIRCLE, P0, P1, P2, None, "quadratic", "ccw")
    joint = JointPath(robot, cart)
    grid = np.union1d(np.linspace(0.0, cart.breakpoints[-1], 31), cart.breakpoints)
    limit = np.array([0.8, 1.5])
    a3, b3, c3, F3, h3, _, _ = ContactTorqueConstraint(limit, constant_force(1.0)).compute_constraint_params(joint, grid)
    a2, b2, c2, F2, h2, _, _ = ContactTorqueConstraint(limit, constant_force(1.0), midpoints=False).compute_constraint_params(
        joint, grid)
    assert a2.shape == (grid.size, 4) and F2.shape == (8, 4) and h2.shape == (8,)
    for x2, x3 in ((a2, a3), (b2, b3), (c2, c3)):
        np.testing.assert_allclose(x2, x3[:, :4], rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(F2, np.kron(np.eye(2), np.vstack([np.eye(2), -np.eye(2)])))
    np.testing.assert_array_equal(h2, 1.0)


def test_torque_limits_are_read_as_floats_and_checked_per_joint():
    """Integer bounds become float pairs [-b, b]; a pair per joint, finite and increasing, or an error naming them."""
    from toppra_contact import DynamicsError

    c = ContactTorqueConstraint([1, 2], constant_force(1.0))
    assert c.torque_limit.dtype == np.float64
    assert c.torque_limit.tolist() == [[-1.0, 1.0], [-2.0, 2.0]] and c.dof == 2
    assert c.torque_center.tolist() == [0.0, 0.0] and c.torque_half.tolist() == [1.0, 2.0]
    for bad in ([[-1.0, 1.0, 2.0], [-1.0, 1.0, 2.0]], [[1.0, 1.0], [-1.0, 1.0]], [[-1.0, np.inf]], [[[1.0, 2.0]]]):
        with pytest.raises(DynamicsError, match=r"finite, increasing \[lower, upper\] pair per joint.*got \["):
            ContactTorqueConstraint(bad, constant_force(1.0))
    with pytest.raises(DynamicsError, match=r"got \[\[1\.0, 1\.0\], \[-1\.0, 1\.0\]\]"):
        ContactTorqueConstraint([[1.0, 1.0], [-1.0, 1.0]], constant_force(1.0))


def test_the_text_form_says_what_the_limits_bound():
    """toppra's repr of the constraint: the limits of T, or of the command T - g(q) under gravity compensation."""
    plain = ContactTorqueConstraint([1.0], constant_force(1.0))
    compensated = ContactTorqueConstraint([1.0], constant_force(1.0), gravity_compensated=True)
    assert "    Torque limit: [[-1.0, 1.0]]\n" in repr(plain)
    assert "    Torque limit on the command T - g(q): [[-1.0, 1.0]]\n" in repr(compensated)


def test_the_laws_are_kept_for_the_same_force_and_path_and_made_again_for_another(robot):
    """``laws(path)``: the same list while the path, the force and (for a list) each law are the same
    objects; another force, another path or a law replaced in the list gives the new laws."""
    from toppra_contact.constraints.forces import ContactLaw

    cart = contour_path(CIRCLE, P0, P1, P2, None, "line", "ccw")
    joint = JointPath(robot, cart)
    one, two = ContactLaw(constant_force(1.0)), ContactLaw(constant_force(2.0))
    con = ContactTorqueConstraint([1.0, 1.0], [one])
    first = con.laws(joint)
    assert first == [one] and con.laws(joint) is first  # kept
    con.force[0] = two  # the same list, a law replaced in it
    assert con.laws(joint) == [two]
    con.force = constant_force(3.0)  # another force
    (law,) = con.laws(joint)
    assert law.force(np.array([0.5]))[0] == 3.0


def test_the_normalized_rows_are_of_v_between_asymmetric_limits():
    """v = (T - center) / half: limits [-1, 3] N m have center 1, half 2; a b c rows scale alike."""
    con = ContactTorqueConstraint([[-1.0, 3.0]], constant_force(1.0))
    rows = con.normalized(np.array([[4.0]]), np.array([[6.0]]), np.array([[5.0]]))
    assert (rows.a[0, 0], rows.b[0, 0], rows.c[0, 0]) == (2.0, 3.0, 2.0)  # (5 - 1) / 2
