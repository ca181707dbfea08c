"""Ziegler-Nichols starting gains: the ultimate gain is where the sampled P loop turns unstable."""

import math

import numpy as np
import pytest
from scara_model import load_model
from vsfuzzy_tuning.ziegler_nichols import (
    _loop_matrix,
    joint_inertia,
    ultimate_gain,
    ziegler_nichols,
)

MODEL = load_model()


def radius(inertia, viscous, gain):
    return max(abs(np.linalg.eigvals(_loop_matrix(inertia, viscous, MODEL.sample_time, gain))))


@pytest.mark.parametrize('joint', [0, 1])
def test_the_ultimate_gain_is_the_edge_of_stability_of_each_joint(joint):
    inertia = joint_inertia(MODEL, 0.5)[joint]
    viscous = MODEL.viscous_friction[joint]
    ug = ultimate_gain(inertia, viscous, MODEL.sample_time)
    assert radius(inertia, viscous, 0.99 * ug.ku) < 1.0 < radius(inertia, viscous, 1.01 * ug.ku)
    # The oscillation at Ku: its period in samples from the critical eigenvalue's angle.
    eig = np.linalg.eigvals(_loop_matrix(inertia, viscous, MODEL.sample_time, ug.ku))
    crit = eig[np.argmax(np.abs(eig))]
    assert ug.tu == pytest.approx(2 * math.pi * MODEL.sample_time / abs(np.angle(crit)))
    kp, ki, kd = ziegler_nichols(ug)
    kp0 = 0.6 * ug.ku
    assert (kp, ki, kd) == pytest.approx((kp0, kp0 / (ug.tu / 2), kp0 * ug.tu / 8))


def test_bad_plants_are_refused():
    with pytest.raises(ValueError):
        ultimate_gain(0.0, 1.0, 0.005)
