"""The drive's safety rules, sample by sample (pure: no processes, no clocks)."""

import pytest
from scara_sim.safety import DriveLimits, DriveSafety

LIMITS = DriveLimits((-3.0, -2.5), (3.0, 2.5), (18.0, 28.0), 3)
NAMES = ('base', 'upper')
REST = ((0.0, 0.0), (0.0, 0.0))


def connected(**kw):
    s = DriveSafety(LIMITS, NAMES, **kw)
    s.link_up()
    return s


def test_starts_disabled_and_enables_only_with_a_link():
    s = DriveSafety(LIMITS, NAMES)
    assert not s.output_allowed
    ok, why = s.request_enable(True)
    assert not ok and 'no link' in why
    s.link_up()
    assert s.request_enable(True)[0] and s.output_allowed


def test_unauthenticated_link_refuses_enable_and_says_why():
    s = connected(authenticated=False, unauthenticated_reason='key file missing')
    ok, why = s.request_enable(True)
    assert not ok and 'not authenticated' in why and 'key file missing' in why


def test_watchdog_arms_with_the_first_command_then_trips_after_its_samples():
    s = connected()
    s.request_enable(True)
    for _ in range(10):
        assert s.on_sample(*REST) == []  # not armed: no command yet
    s.on_command()
    assert [s.on_sample(*REST) for _ in range(3)] == [[], [], []]
    assert s.on_sample(*REST) == ['watchdog'] and not s.output_allowed
    assert s.on_sample(*REST) == []  # latched once
    ok, why = s.request_enable(True)
    assert not ok and 'watchdog' in why and 'reset' in why
    assert 'watchdog' in s.reset() and s.request_enable(True)[0]


def test_limits_latch_by_kind_with_a_count_and_the_first_message():
    s = connected()
    s.request_enable(True)
    assert s.on_sample((3.5, 0.0), (0.0, 0.0)) == ['position_limit']
    for k in range(100):
        assert s.on_sample((3.5 + k, 0.0), (30.0 + k, 0.0)) == (['speed_limit'] if k == 0 else [])
    assert set(s.faults) == {'position_limit', 'speed_limit'}
    assert s.faults['position_limit'].count == 101 and '3.5000' in s.faults['position_limit'].first
    assert len(s.fault_text()) < 300  # bounded, whatever the storm


def test_estop_latches_until_reset_and_reset_never_enables():
    s = connected()
    s.request_enable(True)
    assert s.request_estop() and not s.request_estop()
    assert not s.output_allowed and not s.request_enable(True)[0]
    assert 'emergency stop' in s.reset()
    assert not s.output_allowed and s.request_enable(True)[0]


def test_link_loss_disables_and_latches_only_when_enabled():
    s = connected()
    assert not s.link_lost('timeout') and not s.faults
    s.link_up()
    s.request_enable(True)
    assert s.link_lost('timeout') and 'link_lost' in s.faults and not s.output_allowed


def test_new_limits_the_arm_is_already_outside_are_refused():
    s = connected()
    s.on_sample((0.5, 0.5), (0.0, 0.0))
    with pytest.raises(ValueError, match='base at 0.5000 rad'):
        s.configure(DriveLimits((-3.0, -2.5), (0.1, 0.1), (18.0, 28.0), 3))
    s.configure(DriveLimits((-1.0, -1.0), (1.0, 1.0), (18.0, 28.0), 3))
    assert s.limits.position_upper == (1.0, 1.0)
    with pytest.raises(ValueError):
        DriveLimits((1.0, 0.0), (0.0, 1.0), (1.0, 1.0), 3)
