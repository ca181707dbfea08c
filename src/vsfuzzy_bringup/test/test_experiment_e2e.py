"""
End to end: sim, planner, controller and recorder as separate processes over DDS.

In lock-step.
"""

import numpy as np
import pytest
from scara_model import load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_bringup.runner import run_over_dds
from vsfuzzy_ros.testing import fresh_domain_ids
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

pytestmark = pytest.mark.e2e


@pytest.fixture(scope='module')
def model():
    return load_model()


def test_square_over_dds_equals_in_process(model, tmp_path):
    """
    No sample dropped, duplicated or paired with the wrong reference.

    The DDS graph computes exactly what the in-process loop computes.
    """
    scenario = Scenario.load('square_200')
    dds = run_over_dds(scenario, model, tmp_path / 'square', domain_id=next(fresh_domain_ids()))
    local = run_in_process(scenario, model)
    a, b = compute_metrics(dds, model), compute_metrics(local, model)
    assert dds.samples == local.samples == 1168
    assert a.ise_mm2s == pytest.approx(b.ise_mm2s, rel=1e-9)
    assert np.array_equal(dds.theta_true, local.theta_true)
    assert np.array_equal(dds.torque, local.torque)
    # The square is tracked: a few mm during the motion, well under 1 mm at the end.
    assert a.cart_max_mm < 10.0 and a.final_cart_error_mm < 0.5
    assert len(a.corner_errors_mm) == 4
    assert all(t.gaps == 0 and t.lost == 0 for t in dds.timing)
    # Measured from the bag, not read from a log: the stamps' span over the recorder's wall-clock
    # reception span.  How many samples had to be published again depends on the host's load (1
    # was seen on a loaded one, histories still bit-identical), so it is printed, not asserted.
    assert 0.05 < dds.real_time_factor < 100.0
    print(f'real-time factor {dds.real_time_factor:.2f}, republished {dds.republished}')


def test_conventional_leaves_a_steady_state_error_the_proposed_removes(model, tmp_path):
    """The paper's closed-loop check, over DDS: joint move with the paper's 3.76 kg payload."""
    errors = {}
    for controller in ('fuzzy_pd', 'vsfuzzy'):
        s = Scenario.load('joint_move').with_overrides(
            controller=controller, payload='paper', name=f'joint_{controller}'
        )
        run = run_over_dds(s, model, tmp_path / s.name, domain_id=next(fresh_domain_ids()))
        errors[controller] = compute_metrics(run, model).steady_state_error
        assert run.mode is not None
        if controller == 'vsfuzzy':
            assert run.mode[-1].tolist() == [1, 1]  # it ends in PID mode on both axes
        else:
            assert not run.mode.any()
    conventional, proposed = errors['fuzzy_pd'], errors['vsfuzzy']
    assert abs(conventional[0]) > 2e-3  # stiction holds the base off target
    assert abs(proposed[0]) < 0.2 * abs(conventional[0])  # >= 80 % removed
    assert abs(proposed[0]) < 3 * model.joints[0].radians_per_count
    assert abs(proposed[1]) < 3 * model.joints[1].radians_per_count


@pytest.mark.parametrize('interval, observer', [('mean', 'model'), ('mid_sample', 'none')])
def test_feedforward_over_dds_equals_in_process_and_is_recorded(
    model, tmp_path, interval, observer
):
    """
    The planner's reference_interval and joint_reference_acceleration reach the controller.

    With feedforward.mode: model the DDS graph computes what the in-process loop computes, bit
    for bit — with the interval-mean feedforward and the reading stage's model observer too — and
    the bag holds the intervals and the accelerations beside the references.
    """
    from rosbags.highlevel import AnyReader
    from vsfuzzy_scenarios.scenario import tuned_params_file

    s = Scenario.load('square_400').with_controller_params(tuned_params_file('fuzzy_pd'))
    s.controller['feedforward.mode'] = 'model'
    s.controller['feedforward.interval'] = interval
    s.controller['observer.mode'] = observer
    dds = run_over_dds(s, model, tmp_path / 'ff', domain_id=next(fresh_domain_ids()))
    local = run_in_process(s, model)
    assert np.array_equal(dds.torque, local.torque)
    assert np.array_equal(dds.theta_true, local.theta_true)
    ise = compute_metrics(dds, model).ise_mm2s
    assert ise < 0.03, ise  # 0.120 without the feedforward
    with AnyReader([tmp_path / 'ff']) as reader:
        for topic in ('/joint_reference_acceleration', '/reference_interval'):
            connections = [c for c in reader.connections if c.topic == topic]
            assert len(connections) == 1
            assert sum(1 for _ in reader.messages(connections=connections)) >= dds.samples


def test_identification_over_dds_equals_in_process_and_is_recorded(model, tmp_path):
    """
    The controller node identifies exactly what the in-process law identifies.

    The paper's payload in the arm, not in the model: model_estimates is recorded with every
    sample, and its values are Run.estimates of the in-process run, bit for bit.
    """
    from rosbags.highlevel import AnyReader
    from vsfuzzy_scenarios.scenario import tuned_params_file

    s = Scenario.load('hexagon_400').with_overrides(payload='paper')
    s = s.with_controller_params(tuned_params_file('pid-feedforward'))
    s.controller['identification.mode'] = 'payload'
    dds = run_over_dds(s, model, tmp_path / 'ident', domain_id=next(fresh_domain_ids()))
    local = run_in_process(s, model)
    assert np.array_equal(dds.torque, local.torque)
    with AnyReader([tmp_path / 'ident']) as reader:
        topic = [c for c in reader.connections if c.topic == '/model_estimates']
        assert [c.msgtype for c in topic] == ['vsfuzzy_msgs/msg/ModelEstimates']
        recorded = {}
        for connection, _, raw in reader.messages(connections=topic):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            recorded[stamp] = (list(msg.name), msg.value.copy())
    assert len(recorded) == local.samples
    names, _ = next(iter(recorded.values()))
    assert names == list(local.estimates) == ['payload_mass', 'payload_inertia']
    values = np.array([recorded[k][1] for k in sorted(recorded)])
    assert np.array_equal(values, np.column_stack([local.estimates[n] for n in names]))
    assert abs(values[-1, 0] / 3.76 - 1.0) < 0.02


def test_a_repeated_path_over_dds_gives_each_lap_as_in_process(model, tmp_path):
    """The bag carries the scenario as run; the laps are the planner's, found in the bag."""
    s = Scenario.load('hexagon_400').with_overrides(payload='paper', name='hexagon_two_laps')
    s.planner['repeat'] = 2
    dds = run_over_dds(s, model, tmp_path / s.name, domain_id=next(fresh_domain_ids()))
    local = run_in_process(s, model)
    assert list(dds.laps) == list(local.laps) and len(dds.laps) == 2
    assert dds.truth == local.truth and dds.truth['payload_mass'] == 3.76
    # The controller's own view: its measured_position over DDS, theta_d - e in-process.
    assert np.allclose(dds.theta_ctrl, local.theta_ctrl, rtol=0.0, atol=1e-12)
    a, b = compute_metrics(dds, model), compute_metrics(local, model)
    assert [lap.ise_true_mm2s for lap in a.laps] == [lap.ise_true_mm2s for lap in b.laps]
    assert [lap.ise_measured_mm2s for lap in a.laps] == [lap.ise_measured_mm2s for lap in b.laps]
    assert a.floor_mm2s == b.floor_mm2s and a.floor_grid == 0.5  # the middle of the count
