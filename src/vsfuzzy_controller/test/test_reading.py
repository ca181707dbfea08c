"""The reading stage: resolver semantics, the unbiased reading, the model observer, parameters."""

import pytest
from scara_model import dynamics_params, inverse_dynamics, load_model
from vsfuzzy_controller.reading import ModelObserver, ReadingStage
from vsfuzzy_controller.settings import build_controller, build_reading, ParameterError

MODEL = load_model()
Q = tuple(j.radians_per_count for j in MODEL.joints)
T = MODEL.sample_time


def test_a_floor_counter_is_read_at_the_middle_of_its_count():
    stage = ReadingStage(Q, T, counter='floor', unbiased=True)
    reading = (100 * Q[0], -7 * Q[1])
    pos, vel = stage.estimate(reading, (0.1, -0.2))
    assert pos == pytest.approx((100.5 * Q[0], -6.5 * Q[1]), rel=1e-15)
    assert vel == (0.1, -0.2)


def test_a_rounding_counter_or_a_biased_reading_is_the_reading_itself():
    reading = (3 * Q[0], 5 * Q[1])
    assert ReadingStage(Q, T, counter='round').estimate(reading, (0, 0))[0] == reading
    assert ReadingStage(Q, T, counter='floor', unbiased=False).estimate(reading, (0, 0))[0] == (
        reading
    )


def test_the_unbiased_floor_reading_has_no_mean_error_and_the_raw_one_has_half_a_count():
    import numpy as np

    stage = ReadingStage(Q, T)
    true = np.linspace(0.1, 0.1 + 50 * Q[0], 10_001)
    raw = np.floor(true / Q[0]) * Q[0]
    est = np.array([stage.estimate((r, 0.0), (0.0, 0.0))[0][0] for r in raw])
    assert abs(np.mean(est - true)) < 0.01 * Q[0]
    assert np.mean(true - raw) == pytest.approx(Q[0] / 2, rel=0.01)


def observer(**kw):
    return ModelObserver(dynamics_params(MODEL), T, **kw)


def test_the_observer_predicts_the_model_under_the_torque_it_was_commanded():
    obs = observer()
    theta, omega, alpha = (0.3, 1.1), (0.8, -0.5), (12.0, -30.0)
    tau = inverse_dynamics(obs.params, theta, omega, alpha)
    got = obs.acceleration(theta, omega, tau)
    assert got == pytest.approx(alpha, rel=1e-12)
    th, om = obs.predict(theta, omega, tau, 1e-4)
    assert om == pytest.approx((omega[0] + 1e-4 * alpha[0], omega[1] + 1e-4 * alpha[1]), rel=1e-6)


def test_a_prediction_inside_the_count_is_kept_and_one_outside_is_projected_onto_its_edge():
    obs = observer(velocity_gain=0.5)
    centre, half = (10.5 * Q[0], 4.5 * Q[1]), (Q[0] / 2, Q[1] / 2)
    inside = (10.2 * Q[0], 4.9 * Q[1])
    th, om, trusted = obs.correct(inside, (0.1, 0.2), centre, half, Q, T)
    assert trusted and th == inside and om == (0.1, 0.2)
    above = (11.4 * Q[0], 4.9 * Q[1])  # 0.4 counts above the base joint's count
    th, om, trusted = obs.correct(above, (0.1, 0.2), centre, half, Q, T)
    assert trusted and th == (pytest.approx(11 * Q[0]), 4.9 * Q[1])
    assert om[0] == pytest.approx(0.1 - 0.5 * 0.4 * Q[0] / T) and om[1] == 0.2


def test_a_reading_the_model_did_not_predict_falls_back_to_the_unbiased_reading():
    stage = ReadingStage(Q, T, observer=observer(max_counts=2.0))
    pos, vel = stage.estimate((0.0, 0.0), (0.0, 0.0))
    assert pos == pytest.approx((Q[0] / 2, Q[1] / 2))  # the first reading starts it
    stage.commanded((0.0, 0.0))
    # At rest with no torque the model stays put: a reading 5 counts away is not explained.
    pos, vel = stage.estimate((5 * Q[0], 0.0), (5 * Q[0] / T, 0.0))
    assert stage.fallbacks == 1
    assert pos == pytest.approx((5.5 * Q[0], Q[1] / 2)) and vel == (5 * Q[0] / T, 0.0)
    stage.commanded((0.0, 0.0))
    # From there the model predicts 5 counts a sample, and the next reading agrees.
    pos, _ = stage.estimate((10 * Q[0], 0.0), (5 * Q[0] / T, 0.0))
    assert stage.fallbacks == 1 and 10 * Q[0] <= pos[0] <= 11 * Q[0]


def test_the_observer_holds_the_true_angle_between_counts_when_the_model_is_right():
    """A free coast (no torque, no friction): the model's prediction stays inside every count."""
    from dataclasses import replace

    params = replace(dynamics_params(MODEL), viscous=(0.0, 0.0), coulomb=(0.0, 0.0))
    obs = ModelObserver(params, T, velocity_gain=0.1)
    stage = ReadingStage(Q, T, observer=obs)
    theta, omega = (0.2, 1.0), (0.05, 0.0)
    import math

    errors = []
    for k in range(60):
        reading = tuple(math.floor(theta[j] / Q[j]) * Q[j] for j in (0, 1))
        est, _ = stage.estimate(reading, omega)
        assert all(reading[j] <= est[j] <= reading[j] + Q[j] for j in (0, 1))  # in the count
        errors.append(abs(est[0] - theta[0]))
        stage.commanded((0.0, 0.0))
        theta, omega = obs.predict(theta, omega, (0.0, 0.0), T)
    assert stage.fallbacks == 0
    # Each count edge the arm crosses narrows the estimate: far below the reading's q/2.
    assert max(errors[30:]) < 0.1 * Q[0] and errors[0] > 0.15 * Q[0]


@pytest.mark.parametrize(
    'name, value',
    [
        ('resolver.counter', 'ceil'),
        ('resolver.unbiased', 'yes'),
        ('observer.mode', 'kalman'),
        ('observer.max_counts', 0.0),
        ('observer.velocity_gain', 3.0),
        ('feedforward.interval', 'end'),
    ],
)
def test_bad_reading_and_interval_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=name.replace('.', r'\.')):
        build_reading({name: value}, MODEL)
    with pytest.raises(ParameterError, match=name.replace('.', r'\.')):
        build_controller({name: value, 'feedforward.mode': 'model'}, MODEL)


def test_the_settings_build_the_stage_the_parameters_describe():
    stage = build_reading({'resolver.counter': 'round', 'observer.mode': 'model'}, MODEL)
    assert stage.counter == 'round' and stage.centre_offset == (0.0, 0.0)
    assert stage.observer is not None and stage.observer.max_counts == 2.0
    default = build_reading({}, MODEL)
    assert default.unbiased and default.counter == 'floor' and default.observer is None
