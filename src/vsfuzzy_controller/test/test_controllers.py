"""The control laws: switching logic, integral, baselines, saturation, settings."""

import math

import pytest
from scara_model import load_model
from vsfuzzy_controller.controllers import (
    AxisPidParams,
    FuzzyController,
    MODE_PD,
    MODE_PID,
    PidController,
)
from vsfuzzy_controller.settings import build_controller, default_parameters
from vsfuzzy_controller.stiffening import feedback_law
from vsfuzzy_params import ParameterError

T = 0.005


@pytest.fixture(scope='module')
def model():
    return load_model()


@pytest.fixture(scope='module')
def vsf(model):
    return build_controller({'controller': 'vsfuzzy'}, model)


def run(ctrl, errors, theta_d=(0.0, 0.0)):
    """Feed a sequence of position errors (same on both axes) with zero velocities."""
    out = []
    for e in errors:
        tau = ctrl.step((theta_d[0] - e, theta_d[1] - e), (0.0, 0.0), theta_d, (0.0, 0.0))
        out.append((tau, [d.as_dict() for d in ctrl.diagnostics]))
    return out


def test_defaults_are_the_paper(model, vsf):
    p = default_parameters()
    assert p['scaling.error'] == [0.30, 0.10]
    assert p['scaling.error_integral'] == [3.0e-4, 8.0e-4]
    assert p['scaling.output'] == [145.0, 9.8]
    law = feedback_law(vsf)  # inside the stiffening (off by default)
    assert isinstance(law, FuzzyController) and law.switching and vsf.name == 'vsfuzzy'


def test_switching_sequence(vsf):
    vsf.reset()
    e = 0.002
    steps = run(vsf, [0.05, 0.02, e, e, e, e, 0.0021, 0.0021 + 1e-4, 0.0021 + 1e-4])
    modes = [s[1][0]['mode'] for s in steps]
    # 1st sample: no e(k-1) -> PD; big changes -> PD; constant e -> PID from the 4th sample on;
    # a change of 1e-4 rad (> threshold 3e-5) -> PD, integral reset; then constant again -> PID.
    assert modes == [
        MODE_PD,
        MODE_PD,
        MODE_PD,
        MODE_PID,
        MODE_PID,
        MODE_PID,
        MODE_PD,
        MODE_PD,
        MODE_PID,
    ]
    integrals = [s[1][0]['error_integral'] for s in steps]
    assert integrals[3] == pytest.approx(e * T)  # starts at the detection sample
    assert integrals[4] == pytest.approx(2 * e * T)
    assert integrals[5] == pytest.approx(3 * e * T)
    assert integrals[6] == 0.0 and integrals[7] == 0.0  # reset when the flag goes off
    assert integrals[8] == pytest.approx((0.0021 + 1e-4) * T)


def test_flag_off_when_error_too_large(vsf):
    vsf.reset()
    # Constant error above e_ss_max (0.01 base, 0.005 upper): never steady state.
    steps = run(vsf, [0.02] * 5)
    assert all(s[1][0]['mode'] == MODE_PD and s[1][1]['mode'] == MODE_PD for s in steps)
    vsf.reset()
    # 0.007 rad: steady state on the base (< 0.01) but not on the upper axis (>= 0.005).
    steps = run(vsf, [0.007] * 4)
    assert steps[-1][1][0]['mode'] == MODE_PID and steps[-1][1][1]['mode'] == MODE_PD


def test_integral_action_grows_torque(vsf):
    vsf.reset()
    steps = run(vsf, [0.002] * 40)
    base_torques = [s[0][0] for s in steps]
    pd_torque = base_torques[0]  # the first sample has no e(k-1): PD
    assert pd_torque == pytest.approx(145.0 * 0.002 / 0.30, rel=1e-9)  # U = E near the origin
    assert steps[1][1][0]['mode'] == MODE_PID and base_torques[1] > pd_torque
    assert all(b > a for a, b in zip(base_torques[1:], base_torques[2:25]))
    # SE reaches 1 after 3e-4 / (0.002 * 0.005) = 30 samples of integration, then stays clipped.
    assert steps[-1][1][0]['scaled_error_integral'] == pytest.approx(1.0)


def test_fuzzy_pd_never_switches_and_matches_transient(model, vsf):
    pd = build_controller({'controller': 'fuzzy_pd'}, model)
    assert pd.name == 'fuzzy_pd' and not pd.switching
    vsf.reset()
    errors = [0.1, 0.05, 0.03, -0.02, 0.2, 0.15, 0.3, -0.4]  # never steady: transient only
    a, b = run(vsf, errors), run(pd, errors)
    assert [s[0] for s in a] == [s[0] for s in b]
    assert all(s[1][0]['mode'] == MODE_PD for s in b)
    steady = run(pd, [0.002] * 10)
    assert all(s[1][0]['mode'] == MODE_PD for s in steady)
    assert steady[-1][0][0] == pytest.approx(145.0 * 0.002 / 0.30)


def test_output_is_bounded_and_saturation_flagged(model):
    ctrl = build_controller({'controller': 'vsfuzzy'}, model)
    tau = ctrl.step((0.0, 0.0), (0.0, 0.0), (10.0, -10.0), (50.0, -50.0))
    assert tau == pytest.approx((145.0, -9.8))
    assert not ctrl.diagnostics[0].saturated  # 145 < 147 N m: the fuzzy output never saturates
    big = build_controller({'controller': 'fuzzy_pd', 'scaling.output': [300.0, 20.0]}, model)
    tau = big.step((0.0, 0.0), (0.0, 0.0), (10.0, -10.0), (0.0, 0.0))
    assert tau == (147.0, -9.8) and big.diagnostics[0].saturated and big.diagnostics[1].saturated


def test_error_rate_sources(model):
    diff = build_controller({'controller': 'fuzzy_pd'}, model)
    vel = build_controller({'controller': 'fuzzy_pd', 'error_rate_source': 'velocity'}, model)
    for ctrl in (diff, vel):
        ctrl.step((0.0, 0.0), (0.0, 0.0), (0.01, 0.0), (1.0, 0.0))
        ctrl.step((0.0, 0.0), (0.3, 0.0), (0.02, 0.0), (1.0, 0.0))
    assert diff.diagnostics[0].error_rate == pytest.approx(0.01 / T)
    assert vel.diagnostics[0].error_rate == pytest.approx(0.7)


def test_pid_law_and_derivative_modes(model):
    g = [AxisPidParams(100.0, 10.0, 2.0), AxisPidParams(10.0, 1.0, 0.2)]
    on_error = PidController(g, T, model.torque_limits, derivative='error')
    on_meas = PidController(g, T, model.torque_limits, derivative='measurement')
    for ctrl in (on_error, on_meas):
        ctrl.step((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    # A reference step of 0.01 rad: the derivative on error kicks, the one on measurement does not.
    t1 = on_error.step((0.0, 0.0), (0.0, 0.0), (0.01, 0.0), (0.0, 0.0))
    t2 = on_meas.step((0.0, 0.0), (0.0, 0.0), (0.01, 0.0), (0.0, 0.0))
    assert t1[0] == pytest.approx(100 * 0.01 + 10 * 0.01 * T + 2.0 * 0.01 / T)
    assert t2[0] == pytest.approx(100 * 0.01 + 10 * 0.01 * T)


@pytest.mark.parametrize('scheme', ['conditional', 'back_calculation'])
def test_pid_anti_windup(model, scheme):
    g = [AxisPidParams(1000.0, 5000.0, 0.0), AxisPidParams(100.0, 500.0, 0.0)]
    guarded = PidController(g, T, model.torque_limits, anti_windup=scheme)
    naive = PidController(g, T, model.torque_limits, anti_windup='none')
    # 1 s stuck at a large error: both saturate.
    for ctrl in (guarded, naive):
        for _ in range(200):
            tau = ctrl.step((0.0, 0.0), (0.0, 0.0), (1.0, 1.0), (0.0, 0.0))
        assert tau == (147.0, 9.8) and ctrl.diagnostics[0].saturated
    # The error reverses: the guarded PID leaves saturation at once, the naive one stays wound up.
    tau_g = guarded.step((1.05, 1.05), (0.0, 0.0), (1.0, 1.0), (0.0, 0.0))
    tau_n = naive.step((1.05, 1.05), (0.0, 0.0), (1.0, 1.0), (0.0, 0.0))
    assert tau_n[0] == 147.0
    assert tau_g[0] < 147.0 * 0.6
    assert guarded.diagnostics[0].error_integral < naive.diagnostics[0].error_integral / 5


def test_settings_reject_bad_values(model):
    with pytest.raises(ParameterError, match="'controller'.*not one of vsfuzzy, fuzzy_pd, pid"):
        build_controller({'controller': 'lqr'}, model)
    with pytest.raises(ParameterError, match="'scaling.error': expected 2 values"):
        build_controller({'scaling.error': [0.3]}, model)
    with pytest.raises(ParameterError, match="'switching.threshold'.*below the range"):
        build_controller({'switching.threshold': [0.0, 1e-5]}, model)
    with pytest.raises(ParameterError, match="'pid.kp'.*finite"):
        build_controller({'pid.kp': [math.nan, 1.0]}, model)
    with pytest.raises(ParameterError, match="'nonsense'.*unknown parameter"):
        build_controller({'nonsense': 1}, model)
    with pytest.raises(ParameterError, match="'fine_step'"):
        build_controller({'surface': 'fine', 'fine_step': 0.03}, model)


def test_surfaces_agree_on_grid_points(model):
    direct = build_controller({'surface': 'direct'}, model)
    paper = build_controller({'surface': 'paper'}, model)
    fine = build_controller({'surface': 'fine'}, model)
    # e = 0.03 rad base -> E = 0.1 (a grid point); de = 0: all three surfaces give the same torque.
    for ctrl in (direct, paper, fine):
        ctrl.step((0.0, 0.0), (0.0, 0.0), (0.03, 0.01), (0.0, 0.0))
    assert paper.diagnostics[0].torque == pytest.approx(direct.diagnostics[0].torque, abs=1e-9)
    assert fine.diagnostics[1].torque == pytest.approx(direct.diagnostics[1].torque, abs=1e-9)


def test_actual_interval_is_used_when_a_sample_was_lost(model):
    nominal = build_controller({'controller': 'fuzzy_pd'}, model)
    lost = build_controller({'controller': 'fuzzy_pd'}, model)
    for ctrl in (nominal, lost):
        ctrl.step((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    # The reference ramps at 1 rad/s: after one sample e = 0.005, after a lost one e = 0.010.
    nominal.step((0.0, 0.0), (0.0, 0.0), (0.005, 0.0), (1.0, 0.0))
    lost.step((0.0, 0.0), (0.0, 0.0), (0.010, 0.0), (1.0, 0.0), dt=2 * T)
    assert nominal.diagnostics[0].error_rate == pytest.approx(1.0)
    assert lost.diagnostics[0].error_rate == pytest.approx(1.0)  # not 2.0: no derivative kick
    vs = build_controller({'controller': 'vsfuzzy'}, model)
    for _ in range(3):
        vs.step((0.0, 0.0), (0.0, 0.0), (0.002, 0.0), (0.0, 0.0), dt=2 * T)
    assert vs.diagnostics[0].error_integral == pytest.approx(2 * 0.002 * 2 * T)


# ---- soft switching
# ---------------------------------------------------------------------------------


def test_soft_switching_at_mu_0_is_the_pd_table_and_at_mu_1_the_pid_table(model):
    soft = build_controller({'controller': 'vsfuzzy', 'switching.mode': 'soft'}, model)
    crisp_pd = build_controller({'controller': 'fuzzy_pd'}, model)
    tables = soft.surface
    # Far from steady state (|e| above error_zero): mu = 0, exactly the PD table.
    for e in (0.05, -0.2, 0.02):
        t_soft = soft.step((-e, -e), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        t_pd = crisp_pd.step((-e, -e), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        assert soft.diagnostics[0].membership == 0.0 and t_soft == t_pd
    # At rest with a small constant error (|e| below error_full, no change): mu = 1, the PID table
    # with the integral of every sample since.
    soft.reset()
    e = 0.001
    for k in range(20):
        tau = soft.step((-e, -e), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    d = soft.diagnostics[0]
    assert d.membership == 1.0 and d.mode == MODE_PID
    assert d.error_integral == pytest.approx(19 * e * T)  # mu = 0 on the first sample only
    U, _ = tables.pid(d.scaled_error, d.scaled_error_rate, d.scaled_error_integral)
    assert tau[0] == pytest.approx(U * 145.0)


def test_soft_membership_blends_and_the_integral_leaks_instead_of_resetting(model):
    soft = build_controller({'controller': 'vsfuzzy', 'switching.mode': 'soft'}, model)
    for _ in range(30):
        soft.step((-0.001, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    before = soft.diagnostics[0].error_integral
    # The error changes by 2.5e-4 rad in one sample: between the rate breakpoints, 0 < mu < 1.
    soft.step((-0.00125, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    d = soft.diagnostics[0]
    assert 0.0 < d.membership < 1.0
    assert 0.0 < d.error_integral < before + 0.00125 * T  # leaked, not reset
    tables = soft.surface
    blend = (1 - d.membership) * tables.pd(
        d.scaled_error, d.scaled_error_rate
    ) + d.membership * tables.pid(d.scaled_error, d.scaled_error_rate, d.scaled_error_integral)[0]
    assert d.output == pytest.approx(blend)


def test_laws_configure_validates_as_a_whole(model, vsf):
    with pytest.raises(ValueError):
        vsf.configure(error_rate_source='velocity', switching_mode='fuzzy')
    assert vsf.error_rate_source == 'difference' and not vsf.soft  # nothing changed
    vsf.configure(switching_mode='soft')
    assert vsf.soft
    vsf.configure(switching_mode='crisp')
    pid = build_controller({'controller': 'pid'}, model)
    with pytest.raises(ValueError):
        pid.configure(derivative='measurement', anti_windup='sometimes')
    assert pid.derivative == 'error'


def test_the_shape_is_a_controller_parameter():
    from scara_model import load_model
    from vsfuzzy_controller.settings import build_controller
    from vsfuzzy_params import ParameterError

    model = load_model()
    paper = build_controller({'controller': 'vsfuzzy'}, model)
    shaped = build_controller({'controller': 'vsfuzzy', 'shape.error': 0.2}, model)
    a = paper.step((0.0, 0.0), (0.0, 0.0), (0.03, 0.01), (0.0, 0.0))
    b = shaped.step((0.0, 0.0), (0.0, 0.0), (0.03, 0.01), (0.0, 0.0))
    assert a != b
    with pytest.raises(ParameterError, match='shape.error'):
        build_controller({'shape.error': 1.0}, model)
