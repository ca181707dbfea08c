"""Quadrature of a hold interval and the interval-mean torque (scara_model.interval)."""

import numpy as np
import pytest
from scara_model import (
    dynamics_params,
    interval_torque,
    IntervalNodes,
    inverse_dynamics,
    joint_accelerations,
    joint_velocities,
    load_model,
    quadrature_nodes,
)
from scara_model.interval import gauss_legendre
from scara_model.kinematics import inverse_kinematics_array

T = 0.005


@pytest.mark.parametrize('points', [1, 2, 3, 4])
def test_gauss_legendre_is_exact_to_degree_2n_minus_1_and_not_beyond(points):
    x, w = gauss_legendre(points)
    for degree in range(2 * points):
        assert np.dot(w, x**degree) == pytest.approx(1.0 / (degree + 1), rel=1e-13)
    assert abs(np.dot(w, x ** (2 * points)) - 1.0 / (2 * points + 1)) > 1e-6


def test_gauss_legendre_refuses_a_count_it_does_not_offer():
    for bad in (0, 9, 2.0):
        with pytest.raises(ValueError, match='points'):
            gauss_legendre(bad)


def mean_over(f, starts, breakpoints, points):
    offsets, times, weights = quadrature_nodes(starts, T, breakpoints, points)
    return np.add.reduceat(weights * f(times), offsets[:-1])


def test_every_interval_is_a_partition_of_unity_with_nodes_inside():
    starts = np.arange(50) * T
    cuts = [0.0123, 0.0125, 0.1, 0.2 + 1e-12]
    offsets, times, weights = quadrature_nodes(starts, T, cuts, 3)
    sums = np.add.reduceat(weights, offsets[:-1])
    assert sums == pytest.approx(np.ones(50), abs=1e-15)
    owner = np.repeat(np.arange(50), np.diff(offsets))
    assert np.all((times > starts[owner]) & (times < starts[owner] + T))
    assert np.all(np.diff(times) > 0)
    # Two cuts inside interval 2 make three pieces; a cut on an interval's edge cuts nothing.
    assert list(np.diff(offsets)[[0, 2, 20]]) == [3, 9, 3]


def test_a_step_of_the_acceleration_inside_the_interval_is_integrated_exactly():
    t_step = 0.0123  # inside [0.010, 0.015]

    def alpha(t):
        return np.where(t < t_step, 2.5, -4.0)

    exact = (2.5 * (t_step - 0.010) - 4.0 * (0.015 - t_step)) / T
    got = mean_over(alpha, [0.010], [t_step], 2)
    assert got[0] == pytest.approx(exact, rel=1e-14)
    # One evaluation per sample, or nodes that ignore the step, get it wrong.
    blind = mean_over(alpha, [0.010], [], 2)[0]
    assert abs(blind - exact) > 0.2


@pytest.mark.parametrize('points', [1, 2, 3])
def test_piecewise_polynomials_of_the_order_are_integrated_exactly(points):
    rng = np.random.default_rng(points)
    cut = 0.0071
    left, right = rng.normal(size=2 * points), rng.normal(size=2 * points)

    def f(t):
        return np.where(t < cut, np.polyval(left, t - cut), np.polyval(right, t - cut))

    def integral(c, a, b):
        p = np.polyint(c)
        return np.polyval(p, b - cut) - np.polyval(p, a - cut)

    exact = (integral(left, 0.005, cut) + integral(right, cut, 0.010)) / T
    assert mean_over(f, [0.005], [cut], points)[0] == pytest.approx(exact, rel=1e-12, abs=1e-15)


def test_the_interval_torque_is_the_weighted_mean_of_the_one_kernel():
    model = load_model()
    params = dynamics_params(model)
    nodes = IntervalNodes(
        (0.001, 0.004),
        (0.25, 0.75),
        ((0.1, 1.2), (0.11, 1.19)),
        ((0.5, -0.3), (0.6, -0.4)),
        ((20.0, -5.0), (-30.0, 8.0)),
    )
    want = [0.0, 0.0]
    for w, th, om, al in zip(nodes.weight, nodes.position, nodes.velocity, nodes.acceleration):
        tau = inverse_dynamics(params, th, om, al, coulomb_band=0.02)
        want = [want[0] + w * tau[0], want[1] + w * tau[1]]
    assert interval_torque(params, nodes, coulomb_band=0.02) == pytest.approx(want, rel=1e-15)
    single = IntervalNodes((0.0025,), (1.0,), ((0.1, 1.2),), ((0.5, -0.3),), ((20.0, -5.0),))
    assert interval_torque(params, single) == inverse_dynamics(
        params, (0.1, 1.2), (0.5, -0.3), (20.0, -5.0)
    )


def test_joint_accelerations_match_finite_differences_of_the_inverse_kinematics():
    model = load_model()
    t = np.linspace(0.0, 0.5, 11)
    h = 1e-5

    def path(t):  # a curved Cartesian path with non-zero velocity and acceleration
        return 0.35 + 0.05 * np.sin(3.0 * t), 0.02 + 0.04 * np.cos(2.0 * t) - 0.1 * t**2

    def ik(t):
        x, y = path(t)
        th1, th2, _ = inverse_kinematics_array(model, x, y, 1)
        return np.column_stack([th1, th2])

    x, y = path(t)
    xd, yd = 0.15 * np.cos(3.0 * t), -0.08 * np.sin(2.0 * t) - 0.2 * t
    xdd, ydd = -0.45 * np.sin(3.0 * t), -0.16 * np.cos(2.0 * t) - 0.2
    theta = ik(t)
    w1, w2 = joint_velocities(model, theta[:, 0], theta[:, 1], xd, yd)
    a1, a2 = joint_accelerations(model, theta[:, 0], theta[:, 1], w1, w2, xdd, ydd)
    fd_w = (ik(t + h) - ik(t - h)) / (2 * h)
    fd_a = (ik(t + h) - 2 * theta + ik(t - h)) / h**2
    assert np.column_stack([w1, w2]) == pytest.approx(fd_w, rel=1e-7, abs=1e-8)
    assert np.column_stack([a1, a2]) == pytest.approx(fd_a, rel=1e-4, abs=1e-4)
    # The J_dot theta_dot term matters: J^-1 x_ddot alone is far off.
    b1, _ = joint_velocities(model, theta[:, 0], theta[:, 1], xdd, ydd)
    assert np.max(np.abs(b1 - fd_a[:, 0])) > 0.1
