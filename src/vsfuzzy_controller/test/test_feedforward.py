"""Model feedforward (pure): the model's inverse dynamics added to any law, and its pairing."""

import pytest
from scara_model import (
    dynamics_params,
    interval_torque,
    IntervalNodes,
    inverse_dynamics,
    load_model,
    mid_sample_torque,
)
from vsfuzzy_controller.feedforward import ModelFeedforward, WithFeedforward
from vsfuzzy_controller.pairing import AccelerationMatcher, RecentByStamp
from vsfuzzy_controller.settings import build_controller

MODEL = load_model()


def test_the_feedforward_is_the_inverse_dynamics_at_the_middle_of_the_sample():
    ff = ModelFeedforward(MODEL, 'paper', 0.05)
    theta, omega, alpha = (0.4, 1.2), (0.7, -1.1), (20.0, -35.0)
    T = MODEL.sample_time
    mid_theta = (0.4 + 0.5 * T * 0.7, 1.2 - 0.5 * T * 1.1)
    mid_omega = (0.7 + 0.5 * T * 20.0, -1.1 - 0.5 * T * 35.0)
    expected = inverse_dynamics(
        dynamics_params(MODEL, MODEL.payload('paper')), mid_theta, mid_omega, alpha
    )
    assert ff.torque(theta, omega, alpha) == pytest.approx(expected, abs=1e-12)
    assert ModelFeedforward(MODEL).torque((0.3, 1.0), (0.0, 0.0), (0.0, 0.0)) == (0.0, 0.0)
    with pytest.raises(ValueError, match="payload 'brick'"):
        ModelFeedforward(MODEL, 'brick')
    with pytest.raises(ValueError, match='coulomb_band'):
        ModelFeedforward(MODEL, 'none', 0.0)


@pytest.mark.parametrize('law', ['vsfuzzy', 'fuzzy_pd', 'pid'])
def test_every_law_takes_the_feedforward_and_the_sum_stays_within_the_limits(law):
    plain = build_controller({'controller': law}, MODEL)
    with_ff = build_controller({'controller': law, 'feedforward.mode': 'model'}, MODEL)
    assert isinstance(with_ff, WithFeedforward) and with_ff.name == plain.name
    args = ((0.1, 0.2), (0.0, 0.0), (0.1002, 0.2001), (0.5, -0.4))
    fb = plain.step(*args)
    alpha = (30.0, -50.0)
    tau = with_ff.step(*args, None, alpha)
    ff = with_ff.last_feedforward
    assert tau == pytest.approx((fb[0] + ff[0], fb[1] + ff[1]))
    huge = with_ff.step(*args, None, (1e4, 1e4))  # beyond what the motors give
    assert all(abs(t) <= lim for t, lim in zip(huge, MODEL.torque_limits))
    assert with_ff.diagnostics == with_ff.law.diagnostics


def test_a_reference_waits_for_its_acceleration_in_either_order_and_both_are_bounded():
    m = AccelerationMatcher(window=3)
    assert m.reference(10, ('p', 'v', 10)) is None
    assert m.acceleration(10, (1.0, 2.0)) == ('p', 'v', 10, (1.0, 2.0))
    assert m.acceleration(20, (3.0, 4.0)) is None
    assert m.reference(20, ('p2', 'v2', 20)) == ('p2', 'v2', 20, (3.0, 4.0))
    for k in range(100):  # a stream of accelerations that never get a reference
        m.acceleration(1000 + k, (0.0, 0.0))
    assert len(m.accelerations) == 3 and m.dropped == 97
    recent = RecentByStamp(size=4)
    for s in (5, 15, 10):
        recent.add(s, (float(s), 0.0))
    assert recent.at(12) == (10.0, 0.0) and recent.at(100) == (15.0, 0.0)
    assert recent.at(1) is None


NODES = IntervalNodes(
    (0.001, 0.004),
    (0.5, 0.5),
    ((0.01, 0.02), (0.011, 0.021)),
    ((0.3, 0.4), (0.31, 0.41)),
    ((40.0, -20.0), (-40.0, 25.0)),
)


def test_with_an_interval_the_feedforward_is_its_mean_and_without_it_the_mid_sample_torque():
    model = load_model()
    law = build_controller(
        {
            'controller': 'pid',
            'pid.kp': [0.0, 0.0],
            'pid.ki': [0.0, 0.0],
            'pid.kd': [0.0, 0.0],
            'feedforward.mode': 'model',
        },
        model,
    )
    assert law.feedforward.interval == 'mean'  # the default
    theta, omega, alpha = (0.01, 0.02), (0.3, 0.4), (5.0, 2.0)
    tau = law.step(theta, omega, theta, omega, None, alpha, interval=NODES)
    assert tau == pytest.approx(interval_torque(law.feedforward.params, NODES), rel=1e-12)
    mid = law.step(theta, omega, theta, omega, None, alpha)
    assert mid == pytest.approx(
        mid_sample_torque(law.feedforward.params, theta, omega, alpha, model.sample_time)
    )
    assert mid != pytest.approx(tau, rel=1e-3)
