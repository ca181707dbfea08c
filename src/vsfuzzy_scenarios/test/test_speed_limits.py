"""
The hardware bridge's default speed limits fit the arm's shipped paths (bridge_settings.py).

The planner's peak joint speeds over every shipped scenario, recomputed: the default is the margin
above them, and far below the motors' own limits.
"""

import numpy as np
import pytest
from scara_hardware.bridge_settings import default_parameters, speed_limits_for_path, SPEED_MARGIN
from scara_model import load_model
from vsfuzzy_scenarios.scenario import list_scenarios, Scenario

MODEL = load_model()


@pytest.fixture(scope='module')
def peaks():
    """Return {scenario: peak |omega| per joint [rad/s]} of the planner's references."""
    return {
        name: np.abs(Scenario.load(name).plan(MODEL).omega).max(axis=0)
        for name in list_scenarios()
    }


def test_the_shipped_scenarios_are_the_ones_the_limits_were_derived_from(peaks):
    for kind in ('square', 'triangle', 'hexagon'):
        assert {f'{kind}_200', f'{kind}_400'} <= set(peaks)
    assert 'joint_move' in peaks


def test_the_default_speed_limits_are_the_paths_peaks_times_the_margin(peaks):
    limits = np.array(default_parameters()['speed_limits'])
    worst = np.max(list(peaks.values()), axis=0)
    print(f'peak joint speeds {np.round(worst, 3)} rad/s, limits {limits} rad/s')
    assert np.all(limits >= SPEED_MARGIN * worst)  # the margin over every shipped path
    assert np.all(limits <= SPEED_MARGIN * worst + 0.5)  # and no more than rounding up adds
    assert np.all(limits <= 0.25 * np.array(MODEL.speed_limits))  # well below the motors'
    assert SPEED_MARGIN >= 1.5


def test_a_faster_path_gets_the_margin_over_its_own_peaks_never_beyond_the_motors():
    default = default_parameters()['speed_limits']
    assert speed_limits_for_path((0.1, 0.1), MODEL) == default  # a slow path: the default
    fast = speed_limits_for_path((3.0, 4.0), MODEL)
    assert fast == pytest.approx([SPEED_MARGIN * 3.0, SPEED_MARGIN * 4.0])
    assert speed_limits_for_path((30.0, 40.0), MODEL) == list(MODEL.speed_limits)
