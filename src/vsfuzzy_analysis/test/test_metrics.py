"""Metric functions on synthetic data with known answers, and the loader's errors."""

import numpy as np
from path_planner.settings import plan_from_parameters
import pytest
from scara_model import forward_kinematics, inverse_kinematics, load_model
from vsfuzzy_analysis.metrics import (
    cartesian_error,
    compute_metrics,
    corner_errors,
    corner_indices,
    ise_mm2s,
    settling_time,
    switch_count,
)
from vsfuzzy_analysis.runs import load_bag, Run
from vsfuzzy_bag.bagio import BagError

T = 0.005
# The planner blocks of the scenarios square_200 and hexagon_400 (vsfuzzy_scenarios).
SQUARE_200 = {'path': 'square', 'v_max': 0.2}
HEXAGON_400 = {'path': 'hexagon', 'v_max': 0.4}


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
    from vsfuzzy_bag.bagio import SequenceGaps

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
    from vsfuzzy_analysis.runs import Completeness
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


@pytest.fixture(scope='module')
def square():
    return plan_from_parameters(SQUARE_200, load_model())


def test_the_hold_is_found(square):
    from vsfuzzy_analysis.metrics import hold_start

    ref = square
    k = hold_start(ref.theta)
    assert np.all(ref.theta[k:] == ref.theta[-1]) and np.any(ref.theta[k - 1] != ref.theta[-1])
    assert (ref.samples - k) * ref.sample_time == pytest.approx(0.5, abs=0.01)  # the 0.5 s hold


def _sq_errors(model, xy, readings):
    return np.sum(cartesian_error(model, xy, readings) ** 2, axis=1) * 1e6  # mm^2 per sample


@pytest.mark.parametrize('offset', [0.0, 0.5])
def test_the_floor_reading_is_on_the_grid_and_attains_the_floor(model, square, offset):
    from vsfuzzy_analysis.metrics import counts_of, exact_floor, floor_readings, grid_offset

    q = counts_of(model)
    r = floor_readings(model, square.theta, offset=offset, xy_ref=square.xy)
    assert grid_offset(r, q) == offset
    assert np.all(np.abs(r - square.theta) <= 2.0 * q)  # within two counts of theta_d
    # The "perfect" reading, held at the floor's reading at every sample, shows the floor exactly.
    floor = exact_floor(model, square.theta, T, offset=offset, xy_ref=square.xy)
    assert ise_mm2s(cartesian_error(model, square.xy, r), T) == floor
    # Nearest per joint is not nearest in x, y: the cross term of J^T J makes a neighbour nearer
    # at some samples, so the per-joint figure (the 0.0039 on this path) is no floor.
    r0 = (np.round(square.theta / q - offset) + offset) * q
    per_joint = _sq_errors(model, square.xy, r0)
    exact = _sq_errors(model, square.xy, r)
    assert np.all(exact <= per_joint)
    assert 0.05 < np.mean(exact < per_joint) < 0.5
    assert np.sum(per_joint) * T > 1.1 * floor


def test_no_reading_on_the_grid_shows_less_than_the_floor(model, square):
    from hypothesis import given, settings, strategies as st
    from vsfuzzy_analysis.metrics import counts_of, exact_floor, floor_readings

    q = counts_of(model)
    th = square.theta[::7]  # every 7th sample: a path of its own
    xy = square.xy[::7]
    floors = {o: exact_floor(model, th, T, offset=o, xy_ref=xy) for o in (0.0, 0.5)}
    best = {o: floor_readings(model, th, offset=o, xy_ref=xy) for o in (0.0, 0.5)}

    @settings(max_examples=200, deadline=None)
    @given(
        offset=st.sampled_from([0.0, 0.5]),
        seed=st.integers(0, 2**32 - 1),
        moved=st.floats(0.0, 1.0),
        spread=st.floats(0.0, 3.0),
    )
    def check(offset, seed, moved, spread):
        # Readings a good controller shows: the floor's own, a fraction ``moved`` of the samples
        # a count or a few away on either joint; or near theta_d joint by joint.
        rng = np.random.default_rng(seed)
        step = rng.integers(-1, 2, th.shape) * (rng.random(th.shape) < moved)
        near_floor = best[offset] + step * q
        k = np.round(th / q - offset + rng.normal(0.0, spread, th.shape))
        for readings in (near_floor, (k + offset) * q):
            assert ise_mm2s(cartesian_error(model, xy, readings), T) >= floors[offset]

    check()


def test_the_floor_is_the_mean_square_of_a_uniform_rounding(model, square):
    # A path that crosses many counts: theta_d's distance to the nearest count is about uniform on
    # [-q/2, q/2], mean square q^2 / 12 (a third of "half a count on each joint", q^2 / 4).
    from scara_model import jacobian_entries
    from vsfuzzy_analysis.metrics import counts_of

    q = counts_of(model)
    moving = square.theta[: len(square.theta) - 100]
    d = moving / q - np.round(moving / q)
    assert np.mean(d * d, axis=0) == pytest.approx([1 / 12, 1 / 12], rel=0.1)
    th = moving
    j11, j12, j21, j22 = jacobian_entries(model.a1, model.a2, th[:, 0], th[:, 1], np.sin, np.cos)
    col1, col2 = j11 * j11 + j21 * j21, j12 * j12 + j22 * j22
    uniform = float(np.sum(col1 * q[0] ** 2 + col2 * q[1] ** 2) / 12 * 1e6 * T)
    r0 = np.round(th / q) * q
    per_joint = ise_mm2s(cartesian_error(model, square.xy[: len(th)], r0), T)
    assert per_joint == pytest.approx(uniform, rel=0.1)


def test_the_floors_of_the_two_headline_paths(model, square):
    # Pinned: the exact floors (whole counts / their middles) of the 200 mm/s square and the
    # 400 mm/s hexagon, and the per-joint-nearest figure the issue quoted (0.0039 on the square).
    from vsfuzzy_analysis.metrics import counts_of, exact_floor

    hexagon = plan_from_parameters(HEXAGON_400, model)
    got = {
        (name, o): exact_floor(model, ref.theta, T, offset=o, xy_ref=ref.xy)
        for name, ref in (('square', square), ('hexagon', hexagon))
        for o in (0.0, 0.5)
    }
    assert got[('square', 0.0)] == pytest.approx(0.00309, rel=0.01)
    assert got[('square', 0.5)] == pytest.approx(0.00274, rel=0.01)
    assert got[('hexagon', 0.0)] == pytest.approx(0.00156, rel=0.01)
    assert got[('hexagon', 0.5)] == pytest.approx(0.00107, rel=0.01)
    q = counts_of(model)
    r0 = np.round(square.theta / q) * q
    assert ise_mm2s(cartesian_error(model, square.xy, r0), T) == pytest.approx(0.0039, rel=0.01)


def test_grid_offset_tells_the_readings_grid(model):
    from vsfuzzy_analysis.metrics import counts_of, grid_offset

    q = counts_of(model)
    k = np.array([[3.0, -7.0], [12345.0, 0.0]])
    assert grid_offset(k * q, q) == 0.0
    assert grid_offset((k + 0.5) * q, q) == 0.5
    assert grid_offset((k + 0.3) * q, q) is None
    assert grid_offset(np.array([[0.1, 0.2]]), q) is None  # a continuous reading
    with pytest.raises(ValueError, match='offset must be one of'):
        from vsfuzzy_analysis.metrics import floor_readings

        floor_readings(model, k * q, offset=0.25)


def test_metrics_give_true_and_measured_ise_beside_the_floor_per_lap(model):
    from vsfuzzy_analysis.metrics import compute_metrics, counts_of, exact_floor
    from vsfuzzy_analysis.runs import describe_from_scenario

    planner = {**SQUARE_200, 'repeat': 2}
    ref = plan_from_parameters(planner, model)
    q = counts_of(model)
    n = ref.samples
    true = ref.theta + 0.3 * q  # the true angle between counts
    reading = np.floor(true / q) * q
    view = reading + 0.5 * q  # an unbiased reading: the middle of the count
    run = Run('r', ref.t, ref.theta, ref.omega, reading, true, xy_ref=ref.xy, theta_ctrl=view)
    describe_from_scenario(run, {'planner': planner, 'sim': {'payload_mass': 3.76}}, model)
    assert len(run.laps) == 2 and run.laps[0] == 0
    # Lap 2 starts where the arm is due back at the first vertex, half way through the motion.
    k = int(run.laps[1])
    assert np.allclose(ref.xy[k], ref.vertices[0], atol=1e-9)
    assert 0.4 < k / n < 0.6
    assert run.truth['payload_mass'] == 3.76
    assert run.truth['coulomb_1'] == model.coulomb_friction[0]
    m = compute_metrics(run, model)
    assert m.floor_grid == 0.5 and m.measured_from == 'controller'
    # The true ISE's scale on whole counts, the measured ISE's bound on the controller's grid.
    assert m.floor_mm2s == exact_floor(model, ref.theta, T, offset=0.0, xy_ref=ref.xy)
    assert m.measured_floor_mm2s == exact_floor(model, ref.theta, T, offset=0.5, xy_ref=ref.xy)
    assert m.ise_measured_mm2s >= m.measured_floor_mm2s
    assert m.ise_true_mm2s == m.ise_mm2s
    assert m.ise_measured_mm2s == pytest.approx(
        ise_mm2s(cartesian_error(model, ref.xy, view), T)
    )
    assert [lap.lap for lap in m.laps] == [1, 2]
    assert sum(lap.ise_true_mm2s for lap in m.laps) == pytest.approx(m.ise_true_mm2s)
    assert sum(lap.floor_mm2s for lap in m.laps) == pytest.approx(m.floor_mm2s)
    assert sum(lap.measured_floor_mm2s for lap in m.laps) == pytest.approx(m.measured_floor_mm2s)
    # A reading on no grid (an observer's estimate): no bound for the measured ISE; the scale
    # stays.
    run.theta_ctrl = view + 0.1 * q
    m = compute_metrics(run, model)
    assert m.floor_grid is None and m.measured_floor_mm2s is None
    assert m.floor_mm2s == exact_floor(model, ref.theta, T, offset=0.0, xy_ref=ref.xy)
    assert m.laps[1].start == pytest.approx(ref.t[k])


def test_estimates_at_the_end_of_each_lap(model):
    from vsfuzzy_analysis.metrics import estimates_at

    t = np.arange(10) * T
    run = Run('r', t, np.zeros((10, 2)), np.zeros((10, 2)), np.zeros((10, 2)))
    assert estimates_at(run, 0.02) == {}
    run.estimates = {'payload_mass': np.arange(10) * 0.5}
    run.estimates_t = t
    assert estimates_at(run, 0.02) == {'payload_mass': 2.0}  # the sample at 0.02 s
    assert estimates_at(run, -1.0) == {}


def test_law_measures_count_what_a_law_adds_to_the_paths_torque():
    from scara_model import load_model
    from vsfuzzy_analysis.metrics import hold_start, law_measures, path_torque
    from vsfuzzy_analysis.runs import Run

    model = load_model()
    ref = plan_from_parameters(SQUARE_200, model)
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
