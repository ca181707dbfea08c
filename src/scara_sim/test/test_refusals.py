"""A refused reset of the sim names the bad value without echoing it whole."""

import pytest
from scara_model import load_model
from scara_sim.settings import check_reset


def test_a_refused_reset_of_the_sim_names_the_pose_without_echoing_it():
    with pytest.raises(ValueError) as info:
        check_reset(load_model(), [0.1] * 25_000, 0.0, 0.0)
    assert str(info.value) == (
        'position must be two finite angles, got [0.1, 0.1, 0.1, 0.1, ...] (25000 values)'
    )
