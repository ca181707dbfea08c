"""Metric functions on synthetic data with known answers, and the loader's errors."""

import numpy as np
import pytest
from scara_model import forward_kinematics, inverse_kinematics, load_model
from vsfuzzy_experiments.bagio import BagError
from vsfuzzy_experiments.metrics import (
    cartesian_error,
    compute_metrics,
    corner_errors,
    corner_indices,
    ise_mm2s,
    settling_time,
    switch_count,
)
from vsfuzzy_experiments.runs import load_bag, Run

T = 0.005


@pytest.fixture(scope='module')
def model():
    return load_model()


def test_ise_of_a_constant_error():
    # 1 mm in x for 2 s: 1 mm^2 * 2 s.
    err = np.tile([1e-3, 0.0], (400, 1))
    assert ise_mm2s(err, T) == pytest.approx(2.0)
    # (3, 4) mm -> 25 mm^2 for 10 samples.
    assert ise_mm2s(np.tile([3e-3, 4e-3], (10, 1)), T) == pytest.approx(25 * 10 * T)


def test_cartesian_error_is_zero_on_the_reference(model):
    xy = np.array([[0.3, 0.1], [0.4, -0.05]])
    theta = np.array([[r.theta1, r.theta2] for r in (inverse_kinematics(model, *p) for p in xy)])
    assert np.allclose(cartesian_error(model, xy, theta), 0.0, atol=1e-15)
    e = cartesian_error(model, xy + [0.001, 0.0], theta)
    assert np.allclose(e, [[0.001, 0.0]] * 2)


def test_corners_of_a_synthetic_stop_and_go_path():
    # Move, stop for one sample, move, stop for ten (the end): two stops.
    s = np.concatenate([np.linspace(0, 1, 50), [1.0], np.linspace(1, 2, 50)[1:], np.full(10, 2.0)])
    xy = np.column_stack([s, np.zeros_like(s)])
    corners = corner_indices(xy)
    assert len(corners) == 2
    assert xy[corners[0], 0] == pytest.approx(1.0) and xy[corners[1], 0] == pytest.approx(2.0)
    errs = corner_errors(np.arange(len(s), dtype=float), corners, window=3)
    assert list(errs) == [corners[0] + 3, corners[1] + 3]


def test_settling_time():
    t = np.arange(100) * 0.01
    err = np.where(t < 0.55, 1.0, 0.0)
    assert settling_time(err, t, 0.5, 0.1) == pytest.approx(0.05)
    assert np.isnan(settling_time(np.ones(100), t, 0.5, 0.1))
    assert settling_time(np.zeros(100), t, 0.5, 0.1) == 0.0


def test_switch_count():
    assert switch_count([0, 1, 1, 0, 1, 0, 0, 1]) == 3
    assert switch_count([1, 1, 1]) == 0


def test_compute_metrics_of_a_synthetic_run(model):
    n = 200
    t = np.arange(n) * T
    theta_ref = np.tile([0.5, 1.0], (n, 1))
    theta = theta_ref.copy()
    theta[:, 0] -= 0.002  # a constant base error of 2 mrad
    mode = np.zeros((n, 2), dtype=np.int8)
    mode[100:, 0] = 1
    sat = np.zeros((n, 2), dtype=bool)
    sat[:10, 1] = True
    xr, yr = [float(v) for v in forward_kinematics(model, 0.5, 1.0)]
    run = Run(
        'synthetic',
        t,
        theta_ref,
        np.zeros((n, 2)),
        theta,
        theta,
        np.zeros((n, 2)),
        mode,
        sat,
        np.tile([xr, yr], (n, 1)),
        controller='vsfuzzy',
    )
    m = compute_metrics(run, model)
    assert m.steady_state_error == pytest.approx([0.002, 0.0])
    assert m.rms_joint_error == pytest.approx([0.002, 0.0])
    assert m.iae_joint == pytest.approx([0.002 * n * T, 0.0])
    # A base rotation of 2 mrad moves the tool by r * 2 mrad (r = distance from the base axis).
    r = np.hypot(xr, yr)
    assert m.cart_max_mm == pytest.approx(r * 0.002 * 1e3, rel=1e-5)
    assert m.ise_mm2s == pytest.approx((r * 2.0) ** 2 * n * T, rel=1e-5)
    assert m.switches == [1, 0] and m.time_in_pid == pytest.approx([100 * T, 0.0])
    assert m.time_saturated == pytest.approx([0.0, 10 * T])


def test_missing_and_foreign_bags_are_clear_errors(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        load_bag(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='holds no .mcap'):
        load_bag(tmp_path / 'empty')
    # A real bag without the needed topics.
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores

    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types['std_msgs/msg/String']
    with Writer(tmp_path / 'foreign', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=store)
        w.write(conn, 1, store.serialize_cdr(String(data='hello'), 'std_msgs/msg/String'))
    with pytest.raises(BagError, match='lacks the topic.*/joint_states, /joint_reference'):
        load_bag(tmp_path / 'foreign')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='no readable message'):
        load_bag(tmp_path / 'junk')


def test_sequence_gaps_count_losses_per_topic_and_publisher():
    from vsfuzzy_experiments.bagio import SequenceGaps

    g = SequenceGaps()
    assert [g.record('/a', s) for s in (1, 2, 3, 7, 8)] == [0, 0, 0, 3, 0]
    # A second publisher on /a counts from 1 as well; interleaved, each stream keeps its own count.
    for s_a, s_b in zip(range(9, 20), range(1, 12)):
        g.record('/a', s_a)
        g.record('/a', s_b)
    assert g.lost == {'/a': 3}
    assert g.record('/a', 15) == 3 and g.lost['/a'] == 6 and g.total == 6
    assert g.record('/b', 5) == 0  # the first message seen may not be number 1


def test_completeness_names_every_problem():
    from vsfuzzy_experiments.runs import Completeness
    from vsfuzzy_msgs.msg import PlannerStatus

    ok = Completeness(planner_state=PlannerStatus.STATE_DONE, planned_samples=100, samples=100)
    assert ok.problems() == []
    bad = Completeness(
        closed=False,
        planner_state=PlannerStatus.STATE_RUNNING,
        planner_sample=40,
        planned_samples=100,
        samples=50,
        lost={'/joint_states': 3},
    )
    text = ' | '.join(bad.problems())
    assert (
        'not closed' in text
        and 'RUNNING at sample 40 of 100' in text
        and '50 paired samples' in text
    )
    assert 'lost 3 messages' in text
    assert 'end of the run is unknown' in Completeness().problems()[0]


def test_the_resolver_floor_is_half_a_count_through_the_jacobian_and_the_hold_is_found():
    from scara_model import jacobian, load_model
    from vsfuzzy_experiments.experiment import Scenario
    from vsfuzzy_experiments.metrics import hold_start, resolver_floor

    model = load_model()
    ref = Scenario.load('square_200').plan(model)
    half = np.array([0.5 * j.radians_per_count for j in model.joints])
    direct = sum(
        float(np.sum((jacobian(model, *th) * half) ** 2)) * 1e6 * ref.sample_time
        for th in ref.theta
    )
    assert resolver_floor(model, ref.theta, ref.sample_time) == pytest.approx(direct, rel=1e-12)
    k = hold_start(ref.theta)
    assert np.all(ref.theta[k:] == ref.theta[-1]) and np.any(ref.theta[k - 1] != ref.theta[-1])
    assert (ref.samples - k) * ref.sample_time == pytest.approx(0.5, abs=0.01)  # the 0.5 s hold


def test_law_measures_count_what_a_law_adds_to_the_paths_torque():
    from scara_model import load_model
    from vsfuzzy_experiments.experiment import Scenario
    from vsfuzzy_experiments.metrics import hold_start, law_measures, path_torque
    from vsfuzzy_experiments.runs import Run

    model = load_model()
    ref = Scenario.load('square_200').plan(model)
    tau = path_torque(model, ref.theta, ref.omega, ref.sample_time)
    n = ref.samples
    mode = np.zeros((n, 2), np.int8)
    mode[-40::2, 1] = 1  # the upper joint chatters through the last 0.2 s of the hold
    counts = np.array([j.radians_per_count for j in model.joints])
    run = Run(
        'r',
        ref.t,
        ref.theta,
        ref.omega,
        ref.theta,
        ref.theta - 2.5 * counts,
        tau.copy(),
        mode,
        np.zeros((n, 2), bool),
        ref.xy,
        sample_time=ref.sample_time,
    )
    m = law_measures(run, model)
    assert m.torque_rate == [0.0, 0.0] and m.hold_torque_rate == [0.0, 0.0]
    assert m.hold_error_counts == pytest.approx([2.5, 2.5])
    hold = (n - hold_start(ref.theta)) * ref.sample_time
    assert m.hold_switches_per_s[0] == 0.0
    assert m.hold_switches_per_s[1] == pytest.approx(40 / hold)  # 20 pulses
    run.torque[n // 2, 0] += 1.0  # one 1 N m blip: two changes of 1 N m
    assert law_measures(run, model).torque_rate[0] == pytest.approx(np.sqrt(2.0 / (n - 1)))
