"""Closed-loop properties of the laws, run in process (the three cores in one loop, no DDS)."""

import numpy as np
import pytest
from scara_model import load_model
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario


@pytest.fixture(scope='module')
def model():
    return load_model()


def test_soft_switching_on_the_square_is_smoother_and_still_ends_within_two_counts(model):
    """
    Base axis: the switching spikes (25 N m on a ~5 N m baseline) at least halve.

    Upper axis: the largest step falls too, but not to half: the fuzzy PD alone (no switching at
    all) already has 0.30 N m steps there (one resolver count of error), more than half of crisp's
    0.43 N m.
    """
    runs = {}
    for mode in ('crisp', 'soft'):
        scenario = Scenario.load('square_200')
        scenario.controller['switching.mode'] = mode  # the same (Table 1) scales
        runs[mode] = run_in_process(scenario, model)
    rate = {m: np.sqrt(np.mean(np.diff(r.torque, axis=0) ** 2, axis=0)) for m, r in runs.items()}
    step = {m: np.max(np.abs(np.diff(r.torque, axis=0)), axis=0) for m, r in runs.items()}
    print(
        f'torque-rate RMS crisp {rate["crisp"]} soft {rate["soft"]}; largest step crisp '
        f'{step["crisp"]} '
        f'soft {step["soft"]} N m'
    )
    assert np.all(rate['soft'] < rate['crisp'])
    assert step['soft'][0] <= 0.5 * step['crisp'][0] and step['soft'][1] < step['crisp'][1]
    counts = np.array([j.radians_per_count for j in model.joints])
    final = np.abs(runs['soft'].theta_ref[-1] - runs['soft'].theta_true[-1]) / counts
    assert np.all(final <= 2.0), final


def test_a_variable_structure_law_that_never_switches_is_the_fuzzy_pd_to_the_bit(model):
    """``switching.mode: never`` (a tuner's search box reaches the fuzzy PD through it)."""
    scales = {'scaling.error': [0.02, 0.05], 'scaling.output': [120.0, 8.0]}
    pd = Scenario.load('square_200')
    pd.controller.update({'controller': 'fuzzy_pd', **scales})
    vs = Scenario.load('square_200')
    vs.controller.update({'controller': 'vsfuzzy', 'switching.mode': 'never', **scales})
    a, b = run_in_process(pd, model), run_in_process(vs, model)
    assert np.array_equal(a.torque, b.torque) and np.array_equal(a.theta_true, b.theta_true)
    assert not b.mode.any()
    crisp = Scenario.load('square_200')
    crisp.controller.update({'controller': 'vsfuzzy', **scales})
    assert run_in_process(crisp, model).mode.any()  # the same law switches when it may


def test_model_feedforward_removes_most_of_the_tracking_error_of_a_tuned_law():
    """
    The inverse dynamics of the desired trajectory added to the tuned fuzzy PD, in-process.

    Measured: 400 mm/s square 0.120 -> 0.014 mm^2 s, hexagon with 3.76 kg 37.8 -> 0.010 (the
    payload in the model): the feedback no longer has to discover inertia and coupling as error.
    """
    from scara_model import load_model
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_scenarios.scenario import Scenario, tuned_params_file

    model = load_model()
    for name, payload in (('square_400', None), ('hexagon_400', 'paper')):
        s = Scenario.load(name)
        if payload:
            s = s.with_overrides(payload=payload)
        s = s.with_controller_params(tuned_params_file('fuzzy_pd'))
        plain = compute_metrics(run_in_process(s, model), model).ise_mm2s
        s.controller.update(
            {'feedforward.mode': 'model', 'feedforward.payload': payload or 'none'}
        )
        ff = compute_metrics(run_in_process(s, model), model).ise_mm2s
        assert ff < 0.2 * plain and ff < 0.03, (name, plain, ff)
        # Without the payload in the model the feedforward misses its inertia: worse, still a gain.
        if payload:
            s.controller['feedforward.payload'] = 'none'
            blind = compute_metrics(run_in_process(s, model), model).ise_mm2s
            assert ff < blind < plain, (ff, blind, plain)


def test_online_identification_finds_the_payload_the_model_is_not_told_of():
    """
    The shipped pid-feedforward, the paper's payload in the arm only, two laps of the hexagon.

    Measured: the mass within 5 % after 0.32 s of motion (3.800 at the end); the second lap's
    true ISE 0.0011 mm^2 s (0.00040 with the payload in the model), against 8.85 blind.
    """
    from scara_model import load_model
    from vsfuzzy_analysis.metrics import cartesian_error, ise_mm2s
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_scenarios.scenario import Scenario, tuned_params_file

    model = load_model()
    s = Scenario.load('hexagon_400').with_overrides(payload='paper')
    s = s.with_controller_params(tuned_params_file('pid-feedforward'))
    s.planner['repeat'] = 2
    ref = s.plan(model)
    lap = int(np.searchsorted(ref.t, ref.vertex_times[5] - 1e-9))

    def second_lap(run):
        return ise_mm2s(cartesian_error(model, run.xy_ref, run.theta_true)[lap:], ref.sample_time)

    s.controller['identification.mode'] = 'none'  # the shipped file identifies: blind here
    blind = run_in_process(s, model)
    assert blind.estimates is None
    s.controller['identification.mode'] = 'payload'
    run = run_in_process(s, model)
    assert set(run.estimates) == {'payload_mass', 'payload_inertia'}
    mass = run.estimates['payload_mass']
    assert mass.shape == (ref.samples,) and mass[0] == 0.0  # from the model's payload, 'none'
    moving = int(np.argmax(np.any(ref.omega != 0.0, axis=1)))
    after = moving + int(0.5 / ref.sample_time)
    assert np.all(np.abs(mass[after:] / 3.76 - 1.0) < 0.05)  # within 5 % from 0.5 s of motion
    assert second_lap(run) < 0.012 and second_lap(run) < 0.02 * second_lap(blind)
