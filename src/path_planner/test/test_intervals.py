"""The hold intervals' quadrature nodes from the continuous trajectory (Reference.intervals)."""

import numpy as np
from path_planner.settings import plan_from_parameters
from path_planner.trajectory import INTERVAL_CHUNK, IntervalCache
import pytest
from scara_model import load_model
from scara_model.kinematics import inverse_kinematics_array

MODEL = load_model()


@pytest.fixture(scope='module')
def square():
    return plan_from_parameters({'path': 'square', 'v_max': 0.4}, MODEL)


def test_the_trajectory_at_the_sample_times_is_the_sampled_reference(square):
    theta, omega, _ = square.timeline.joint_state(MODEL, square.t, square.theta)
    assert np.array_equal(theta, square.theta) and np.array_equal(omega, square.omega)


@pytest.mark.parametrize('path', ['square', 'hexagon', 'joint'])
def test_the_mean_acceleration_over_each_interval_is_the_velocity_change(path):
    """The quadrature integrates alpha over each interval: omega[k+1] - omega[k] over T."""
    ref = plan_from_parameters({'path': path, 'v_max': 0.4}, MODEL)
    iv = ref.intervals()
    mean = np.add.reduceat(iv.alpha * iv.weight[:, None], iv.offsets[:-1])
    scale = np.max(np.abs(ref.alpha))
    assert np.max(np.abs(mean[:-1] - ref.alpha[:-1])) < 1e-9 * scale
    # Cartesian: the intervals with a blend's start or end inside get more than one piece.
    pieces = np.diff(iv.offsets) // 3
    assert pieces.min() == 1 and (pieces.max() == 2) == (path != 'joint')


def test_cartesian_node_rates_match_finite_differences_of_the_inverse_kinematics(square):
    iv = square.intervals(100, 400)
    h = 1e-6
    inside = (iv.time - h > 0) & np.isin(np.arange(len(iv.time)), np.arange(0, len(iv.time), 7))
    t = iv.time[inside]

    def ik(t):
        xy, _, _ = square.timeline.cartesian(t)
        th1, th2, _ = inverse_kinematics_array(MODEL, xy[:, 0], xy[:, 1], 1)
        return np.unwrap(np.column_stack([th1, th2]), axis=0)

    # Nodes sit strictly between the acceleration's steps, so a small h never straddles one.
    fd_w = (ik(t + h) - ik(t - h)) / (2 * h)
    fd_a = (ik(t + h) - 2 * ik(t) + ik(t - h)) / h**2
    assert iv.omega[inside] == pytest.approx(fd_w, rel=1e-6, abs=1e-7)
    assert iv.alpha[inside] == pytest.approx(fd_a, rel=2e-3, abs=2e-3)
    assert np.max(np.abs(iv.alpha[inside])) > 1.0  # the blends are in the window


def test_chunks_are_aligned_so_every_caller_computes_the_same_bits(square):
    cache = IntervalCache(square)
    whole = square.intervals(0, INTERVAL_CHUNK)
    for k in (0, 1, 57, square.samples - 1):
        nodes = cache.nodes(k)
        assert nodes == whole.nodes(k)
        assert sum(nodes.weight) == pytest.approx(1.0, abs=1e-14)
        assert all(0.0 < t < square.sample_time for t in nodes.time)


def test_after_the_path_the_interval_holds_the_last_pose(square):
    last = IntervalCache(square).nodes(square.samples - 1)
    assert last.position == tuple(tuple(square.theta[-1]) for _ in last.weight)
    assert all(v == (0.0, 0.0) for v in last.velocity + last.acceleration)


def test_a_reference_without_its_trajectory_has_no_intervals(square):
    from dataclasses import replace

    with pytest.raises(ValueError, match='no continuous trajectory'):
        replace(square, timeline=None).intervals()
