"""The stiffening beyond an error band: the law alone within it, a PD on the excess beyond it."""

import math

from hypothesis import given, settings, strategies as st
import pytest
from scara_model import load_model
from vsfuzzy_controller.settings import build_controller
from vsfuzzy_controller.stiffening import (
    feedback_law,
    Stiffened,
    stiffening_of,
    StiffeningSettings,
)

MODEL = load_model()
LIMITS = MODEL.torque_limits


class Constant:
    """A law that commands a fixed torque (what the stiffening adds to is then plain)."""

    name = 'constant'

    def __init__(self, tau=(1.0, -0.5)):
        self.tau = tau
        self.resets = 0

    def step(self, theta, omega, theta_d, omega_d, dt=None):
        return self.tau

    def reset(self):
        self.resets += 1


def stiffened(band=(0.001, 0.002), kp=(1000.0, 100.0), kd=(10.0, 1.0), tau=(1.0, -0.5)):
    return Stiffened(Constant(tau), StiffeningSettings(band, kp, kd), LIMITS)


errors = st.floats(-0.05, 0.05)
speeds = st.floats(-2.0, 2.0)


@settings(max_examples=300, deadline=None)
@given(e0=errors, e1=errors, w0=speeds, w1=speeds)
def test_within_the_band_the_law_alone_beyond_it_the_pd_on_the_excess(e0, e1, w0, w1):
    law = stiffened()
    tau = law.step((0.3, -0.2), (w0, w1), (0.3 + e0, -0.2 + e1), (0.0, 0.0))
    s = law.settings
    for j, (e, w) in enumerate(((e0, w0), (e1, w1))):
        # e is theta_d - theta as the law forms it (the float difference, not the drawn value)
        e = ((0.3 + e0) - 0.3, (-0.2 + e1) - (-0.2))[j]
        base = law.law.tau[j]
        if abs(e) <= s.band[j]:
            assert tau[j] == base  # to the bit
            assert not law.engaged[j]
        else:
            want = base + s.kp[j] * math.copysign(abs(e) - s.band[j], e) + s.kd[j] * (0.0 - w)
            assert tau[j] == pytest.approx(max(-LIMITS[j], min(LIMITS[j], want)))
            assert law.engaged[j]


def test_continuous_at_the_edge_saturated_and_counted():
    law = stiffened(kd=(0.0, 0.0))
    at = law.step((0.0, 0.0), (0.0, 0.0), (0.001, 0.0), (0.0, 0.0))[0]
    just = law.step((0.0, 0.0), (0.0, 0.0), (0.001 + 1e-9, 0.0), (0.0, 0.0))[0]
    assert at == 1.0 and just == pytest.approx(1.0, abs=1e-5)
    far = law.step((0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0))[0]
    assert far == LIMITS[0]  # 1 + 1000 x 0.999 N m, saturated
    law.step((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))  # back within
    law.step((0.0, 0.0), (0.0, 0.0), (-0.01, 0.0), (0.0, 0.0))  # out again, the other way
    assert law.engagements == [2, 0]
    law.reset()
    assert law.law.resets == 1 and law.engaged == [False, False]


def test_off_by_default_and_refused_when_absurd():
    off = Stiffened(Constant(), StiffeningSettings(), LIMITS)
    assert off.step((0.0, 0.0), (0.0, 0.0), (3.0, -3.0), (9.0, 9.0)) == (1.0, -0.5)
    assert off.engagements == [0, 0]
    for kw in ({'band': (0.0, 0.001)}, {'kp': (-1.0, 0.0)}, {'kd': (math.nan, 0.0)}):
        with pytest.raises(ValueError, match='stiffening'):
            StiffeningSettings(**kw)


def test_every_law_is_built_with_it_inside_the_feedforward():
    values = {
        'controller': 'pid',
        'feedforward.mode': 'model',
        'identification.mode': 'payload',
        'stiffening.kp': [500.0, 50.0],
        'stiffening.kd': [5.0, 0.5],
    }
    law = build_controller(values, MODEL)
    inner = stiffening_of(law)
    assert inner is law.law and inner.settings.kp == (500.0, 50.0)
    assert type(feedback_law(law)).__name__ == 'PidController'
    # The torque the identification is told of is the one commanded, stiffening included.
    tau = law.step((0.0, 0.0), (0.0, 0.0), (0.05, 0.0), (0.0, 0.0), None, (0.0, 0.0))
    assert law._applied == tau and inner.engaged == [True, False]
