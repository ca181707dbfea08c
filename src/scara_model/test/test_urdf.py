"""
The URDF: generated from the model, committed unchanged, and checked by Pinocchio.

(the reference rigid-body library): forward kinematics, mass matrix and Coriolis/centrifugal terms.
"""

from pathlib import Path

import numpy as np
import pytest
from scara_model import (
    coriolis,
    dynamics_params,
    forward_kinematics,
    load_model,
    mass_matrix,
    Payload,
)
from scara_model.urdf import link_inertials, urdf_text

MODEL = load_model()
COMMITTED = Path(__file__).resolve().parents[1] / 'urdf' / 'scara.urdf'
import pinocchio as pin  # noqa: E402, I100 - the reference library (requirements/python.txt)


def test_the_committed_urdf_is_the_generators():
    assert COMMITTED.read_text() == urdf_text(MODEL), (
        'regenerate: ros2 run scara_model urdf -o src/scara_model/urdf/scara.urdf'
    )


def test_joints_links_and_limits_come_from_the_model():
    import xml.etree.ElementTree as ET

    robot = ET.fromstring(urdf_text(MODEL))
    joints = {j.get('name'): j for j in robot.iter('joint')}
    assert list(joints) == [*MODEL.joint_names, 'tool_joint']
    for spec in MODEL.joints:
        limit = joints[spec.name].find('limit')
        assert (
            float(limit.get('lower')) == spec.position_limits[0]
            and float(limit.get('upper')) == spec.position_limits[1]
        )
        assert (
            float(limit.get('velocity')) == spec.speed_limit
            and float(limit.get('effort')) == spec.torque_limit
        )
    assert {ln.get('name') for ln in robot.iter('link')} == {'base_link', 'link1', 'link2', 'tool'}
    assert 'payload' in urdf_text(MODEL, Payload(3.76, 0.012))
    assert all(v > 0 for m, _, i in link_inertials(MODEL).values() for v in (m, i))


def grid():
    (lo1, hi1), (lo2, hi2) = (j.position_limits for j in MODEL.joints)
    return [(a, b) for a in np.linspace(lo1, hi1, 25) for b in np.linspace(lo2, hi2, 25)]


@pytest.mark.parametrize(
    'payload', [Payload(), Payload(3.76, 0.012)], ids=['no payload', '3.76 kg']
)
def test_pinocchio_agrees_with_the_model(payload):
    model = pin.buildModelFromXML(urdf_text(MODEL, payload))
    model.gravity.setZero()  # a horizontal SCARA
    data = model.createData()
    tool = model.getFrameId('tool')
    params = dynamics_params(MODEL, payload)
    rng = np.random.default_rng(7)
    worst = {'fk': 0.0, 'M': 0.0, 'v': 0.0}
    for q in grid():
        q = np.array(q)
        pin.framesForwardKinematics(model, data, q)
        x, y = forward_kinematics(MODEL, q[0], q[1])
        worst['fk'] = max(
            worst['fk'],
            float(np.hypot(data.oMf[tool].translation[0] - x, data.oMf[tool].translation[1] - y)),
        )
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        worst['M'] = max(worst['M'], float(np.abs(M - mass_matrix(params, q[1])).max()))
        w = rng.uniform(-10.0, 10.0, 2)
        nle = pin.nonLinearEffects(model, data, q, w)  # RNEA at zero acceleration, no gravity
        worst['v'] = max(
            worst['v'], float(np.abs(nle - np.array(coriolis(params, q[1], w[0], w[1]))).max())
        )
    print(
        f'{payload}: worst |FK| {worst["fk"]:.2e} m, |M| {worst["M"]:.2e} kg m^2, |v| '
        f'{worst["v"]:.2e} N m'
    )
    assert worst['fk'] < 1e-12 and worst['M'] < 1e-9 and worst['v'] < 1e-9
