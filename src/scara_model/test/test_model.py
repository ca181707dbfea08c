"""Tests of the robot model: constants, kinematics, dynamics, conversions."""

import copy
from importlib import resources
import math

import numpy as np
import pytest
from scara_model import (
    cartesian_velocity,
    dynamics_params,
    forward_kinematics,
    inverse_kinematics,
    inverse_kinematics_array,
    jacobian,
    joint_velocities,
    load_model,
    mass_matrix,
    model_from_dict,
    ModelError,
    Payload,
    radial_margin,
    singularity_distance,
    Unreachable,
)
import yaml


@pytest.fixture(scope='module')
def model():
    return load_model()


@pytest.fixture(scope='module')
def raw():
    return yaml.safe_load(
        resources.files('scara_model').joinpath('data', 'scara.yaml').read_text()
    )


# ---- constants ----------------------------------------------------------------------------------


def test_paper_constants(model):
    assert model.sample_time == 0.005
    assert model.torque_limits == (147.0, 9.8)
    assert model.coulomb_friction == (3.2, 0.17)
    assert model.viscous_friction == (0.24, 0.035)
    assert [j.counts_per_rev for j in model.joints] == [38400, 25600]
    assert model.joints[0].speed_limit == pytest.approx(3 * 2 * math.pi)
    assert model.joints[1].speed_limit == pytest.approx(4.5 * 2 * math.pi)
    assert model.payload('paper') == Payload(3.76, 0.012)


def test_link_lengths_consistent_with_p_coefficients(model):
    a1, a2 = model.a1, model.a2
    assert model.p1.per_payload_mass == pytest.approx(a1 * a2, abs=1e-12)
    assert model.p2.per_payload_mass == pytest.approx(a2 * a2, abs=1e-12)
    # The paper rounds a1^2 + a2^2 = 0.1649 to 0.165.
    assert model.p3.per_payload_mass == pytest.approx(a1 * a1 + a2 * a2, abs=1e-3)


def test_inertia_terms_with_payload(model):
    p1, p2, p3 = model.inertia_terms(model.payload('paper'))
    assert p1 == pytest.approx(0.123 + 0.08 * 3.76)
    assert p2 == pytest.approx(0.138 + 0.0625 * 3.76 + 0.012)
    assert p3 == pytest.approx(1.676 + 0.165 * 3.76 + 0.012)


@pytest.mark.parametrize(
    'path, key',
    [
        (('links', 'a1'), 'links.a1'),
        (('joints', 0, 'torque_limit'), 'joints[0].torque_limit'),
        (('inertia', 'p2', 'base'), 'inertia.p2.base'),
        (('drive',), "'drive'"),
    ],
)
def test_missing_key_is_named(raw, path, key):
    data = copy.deepcopy(raw)
    node = data
    for part in path[:-1]:
        node = node[part]
    del node[path[-1]]
    with pytest.raises(ModelError, match=key.replace('[', r'\[').replace(']', r'\]')):
        model_from_dict(data)


def test_negative_mass_is_rejected(raw):
    data = copy.deepcopy(raw)
    data['payloads']['paper']['mass'] = -1.0
    with pytest.raises(ModelError, match='payloads.paper.mass'):
        model_from_dict(data)


def test_negative_link_and_nan_are_rejected(raw):
    data = copy.deepcopy(raw)
    data['links']['a2']['value'] = -0.25
    with pytest.raises(ModelError, match=r'links\.a2.*> 0'):
        model_from_dict(data)
    data = copy.deepcopy(raw)
    data['joints'][1]['coulomb_friction']['value'] = float('nan')
    with pytest.raises(ModelError, match='joints\\[1\\].coulomb_friction.*finite'):
        model_from_dict(data)


def test_wrong_types_are_rejected(raw):
    data = copy.deepcopy(raw)
    data['joints'][0]['counts_per_rev']['value'] = 'many'
    with pytest.raises(ModelError, match='counts_per_rev.*number'):
        model_from_dict(data)
    data = copy.deepcopy(raw)
    data['joints'][0]['position_limits']['value'] = [1.0, -1.0]
    with pytest.raises(ModelError, match='position_limits'):
        model_from_dict(data)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ModelError, match='model file: cannot read'):
        load_model(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('links: [unclosed')
    with pytest.raises(ModelError, match='not valid YAML'):
        load_model(bad)


def test_unknown_payload_lists_known(model):
    with pytest.raises(ModelError, match='none, paper'):
        model.payload('elephant')


# ---- kinematics ---------------------------------------------------------------------------------


def _workspace_points(model, n=4000, seed=1):
    rng = np.random.default_rng(seed)
    inner, outer = abs(model.a1 - model.a2), model.a1 + model.a2
    r = rng.uniform(inner + 1e-6, outer - 1e-6, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    return r * np.cos(phi), r * np.sin(phi)


@pytest.mark.parametrize('elbow', [1, -1])
def test_ik_fk_round_trip(model, elbow):
    x, y = _workspace_points(model)
    worst = 0.0
    for xi, yi in zip(x, y):
        res = inverse_kinematics(model, float(xi), float(yi), elbow)
        assert res.ok, res.reason
        assert elbow * math.sin(res.theta2) >= 0.0
        fx, fy = forward_kinematics(model, res.theta1, res.theta2)
        worst = max(worst, math.hypot(fx - xi, fy - yi))
    assert worst < 1e-12


@pytest.mark.parametrize('elbow', [1, -1])
def test_vectorised_ik_matches_scalar(model, elbow):
    x, y = _workspace_points(model, 500, seed=2)
    t1, t2, codes = inverse_kinematics_array(model, x, y, elbow)
    assert np.all(codes == Unreachable.OK)
    for i in range(0, 500, 50):
        res = inverse_kinematics(model, float(x[i]), float(y[i]), elbow)
        assert (res.theta1, res.theta2) == pytest.approx((t1[i], t2[i]), abs=1e-15)


def test_fk_of_known_poses(model):
    assert forward_kinematics(model, 0.0, 0.0) == pytest.approx((0.57, 0.0))
    assert forward_kinematics(model, math.pi / 2, -math.pi / 2) == pytest.approx((0.25, 0.32))


def test_unreachable_points_have_reasons(model):
    far = inverse_kinematics(model, 0.6, 0.0)
    assert not far and 'beyond the outer reach' in far.reason and math.isnan(far.theta1)
    near = inverse_kinematics(model, 0.05, 0.0)
    assert not near and 'inside the inner reach' in near.reason
    assert 'finite' in inverse_kinematics(model, math.nan, 0.0).reason
    assert 'elbow' in inverse_kinematics(model, 0.3, 0.0, elbow=0).reason
    _, _, codes = inverse_kinematics_array(model, [0.6, 0.05, 0.3, math.inf], [0.0, 0.0, 0.1, 0.0])
    assert list(codes) == [
        Unreachable.BEYOND_REACH,
        Unreachable.INSIDE_INNER,
        Unreachable.OK,
        Unreachable.NOT_FINITE,
    ]


def test_boundary_is_singular(model):
    res = inverse_kinematics(model, model.a1 + model.a2, 0.0)
    assert res.ok and res.theta2 == pytest.approx(0.0, abs=1e-7)
    assert singularity_distance(res.theta2) == pytest.approx(0.0, abs=1e-7)
    assert radial_margin(model, model.a1 + model.a2, 0.0) == pytest.approx(0.0)
    assert radial_margin(model, 0.35, 0.0) == pytest.approx(0.22)
    assert radial_margin(model, 0.8, 0.0) < 0


def test_jacobian_against_finite_differences(model):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(200):
        t1, t2 = rng.uniform(-math.pi, math.pi), rng.uniform(-2.6, 2.6)
        J = jacobian(model, t1, t2)
        num = np.empty((2, 2))
        for j, (d1, d2) in enumerate([(h, 0.0), (0.0, h)]):
            xp = np.array(forward_kinematics(model, t1 + d1, t2 + d2))
            xm = np.array(forward_kinematics(model, t1 - d1, t2 - d2))
            num[:, j] = (xp - xm) / (2 * h)
        np.testing.assert_allclose(J, num, atol=1e-9)
        assert np.linalg.det(J) == pytest.approx(model.a1 * model.a2 * math.sin(t2), abs=1e-12)


def test_joint_velocities_invert_the_jacobian(model):
    rng = np.random.default_rng(4)
    for _ in range(100):
        t1, t2 = rng.uniform(-math.pi, math.pi), rng.uniform(0.2, 2.6)
        w = rng.normal(size=2)
        xd = jacobian(model, t1, t2) @ w
        assert joint_velocities(model, t1, t2, xd[0], xd[1]) == pytest.approx(tuple(w), abs=1e-9)
        assert cartesian_velocity(model, t1, t2, w[0], w[1]) == pytest.approx(tuple(xd), abs=1e-12)


# ---- dynamics -----------------------------------------------------------------------------------


@pytest.mark.parametrize('payload', ['none', 'paper'])
def test_mass_matrix_spd(model, payload):
    params = dynamics_params(model, model.payload(payload))
    for t2 in np.linspace(*model.joints[1].position_limits, 301):
        M = mass_matrix(params, t2)
        assert np.array_equal(M, M.T)
        assert np.all(np.linalg.eigvalsh(M) > 0.0)


# ---- conversions --------------------------------------------------------------------------------


def test_counts_and_radians(model):
    assert model.joints[0].radians_per_count == pytest.approx(1.636e-4, rel=1e-3)
    assert model.joints[1].radians_per_count == pytest.approx(2.454e-4, rel=1e-3)
    assert model.counts_to_radians(0, 38400) == pytest.approx(2 * math.pi)
    assert model.radians_to_counts(1, math.pi) == 12800
    step = model.joints[0].radians_per_count
    assert model.quantise(0, 2.5 * step) == pytest.approx(2 * step)
    assert model.quantise(0, -0.5 * step) == pytest.approx(-step)


def test_torque_and_volts(model):
    assert model.torque_to_volts(0, 147.0) == pytest.approx(10.0)
    assert model.torque_to_volts(1, -9.8) == pytest.approx(-10.0)
    assert model.torque_to_volts(1, -50.0) == -10.0
    assert model.volts_to_torque(0, 5.0) == pytest.approx(73.5)
    assert model.volts_to_torque(1, 12.0) == pytest.approx(9.8)
    assert model.saturate_torque(0, 200.0) == 147.0


def test_saturate_clips_and_maps_nan_to_zero():
    from scara_model import saturate

    assert saturate(5.0, 2.0) == 2.0 and saturate(-5.0, 2.0) == -2.0 and saturate(1.5, 2.0) == 1.5
    assert saturate(math.nan, 2.0) == 0.0
    assert saturate(math.inf, 2.0) == 2.0 and saturate(-math.inf, 2.0) == -2.0
    model = load_model()
    assert model.saturate_torque(0, math.nan) == 0.0
    assert model.torque_to_volts(0, 1e300) == model.volts_full_scale


def test_inverse_dynamics_is_the_model_inverted():
    """M alpha + v + b omega + T tanh(omega / band), from the one kernel; a mid-sample mean."""
    import math

    import numpy as np
    from scara_model import (
        coriolis,
        dynamics_params,
        inverse_dynamics,
        load_model,
        mass_matrix,
        mid_sample_inverse_dynamics,
    )

    model = load_model()
    p = dynamics_params(model, model.payload('paper'))
    assert inverse_dynamics(p, (0.3, 1.1), (0.0, 0.0), (0.0, 0.0)) == (0.0, 0.0)
    theta, omega, alpha = (0.3, 1.1), (0.8, -1.5), (12.0, -30.0)
    tau = np.array(inverse_dynamics(p, theta, omega, alpha, coulomb_band=0.05))
    expected = mass_matrix(p, theta[1]) @ alpha + np.array(coriolis(p, theta[1], *omega))
    expected += np.array(p.viscous) * omega
    expected += np.array(p.coulomb) * np.tanh(np.array(omega) / 0.05)
    assert np.allclose(tau, expected, rtol=0, atol=1e-12)
    # At high speed the smoothed Coulomb term is the full friction torque; at rest none.
    fast = inverse_dynamics(p, theta, (5.0, 0.0), (0.0, 0.0))[1]
    assert math.isclose(fast - coriolis(p, theta[1], 5.0, 0.0)[1], 0.0, abs_tol=1e-12)
    # A constant acceleration trajectory: the mid-sample mean is that acceleration exactly.
    T, a = 0.005, np.array([2.0, -3.0])
    t = np.arange(50)[:, None] * T
    th, om = 0.5 * a * t**2, a * t
    mid = mid_sample_inverse_dynamics(p, th, om, T)
    k = 20
    thm, omm = th[k] + 0.5 * T * om[k], om[k] + 0.5 * T * a
    assert np.allclose(mid[k], inverse_dynamics(p, thm, omm, a), atol=1e-9)
    with pytest.raises(ValueError, match='coulomb_band'):
        inverse_dynamics(p, theta, omega, alpha, coulomb_band=0.0)


def test_a_model_file_that_is_not_a_regular_file_or_huge_is_refused_before_parsing(tmp_path):
    import os

    fifo = tmp_path / 'model.fifo'
    os.mkfifo(fifo)  # opened and read, it would block for ever
    with pytest.raises(ModelError, match=r'model file: .*model\.fifo is not a regular file'):
        load_model(fifo)
    huge = tmp_path / 'huge.yaml'
    huge.write_text('# ' + 'x' * (300 << 10))
    with pytest.raises(ModelError, match='is larger than 256 KiB'):
        load_model(huge)


def test_model_numbers_read_as_yaml_1_2(tmp_path):
    text = resources.files('scara_model').joinpath('data', 'scara.yaml').read_text()
    raw = yaml.safe_load(text)
    raw['sample_time'] = '5e-3'  # YAML 1.1 (PyYAML's default) would read the bare 5e-3 as a string
    path = tmp_path / 'm.yaml'
    path.write_text(yaml.safe_dump(raw).replace("'5e-3'", '5e-3'))
    assert load_model(path).sample_time == 0.005
