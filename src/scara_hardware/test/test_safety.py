"""The drive's safety rules, sample by sample (pure: no processes, no clocks)."""

import pytest
from scara_hardware.safety import BRAKE, DriveLimits, DriveSafety, OFF, TORQUE

LIMITS = DriveLimits((-3.0, -2.5), (3.0, 2.5), (18.0, 28.0), 3)
NAMES = ('base', 'upper')
T = 5_000_000  # ns: one sample
REST = ((0.0, 0.0), (0.0, 0.0))
MOVING = ((0.0, 0.0), (1.0, -0.5))  # rad, rad/s: faster than the 0.05 rad/s standstill speed


class Board:
    """Feed samples stamped k T, k = 1, 2, ...: what the bridge's link thread does."""

    def __init__(self, safety: DriveSafety) -> None:
        self.safety, self.k = safety, 0

    def sample(self, position=(0.0, 0.0), velocity=(0.0, 0.0)) -> list[str]:
        self.k += 1
        return self.safety.on_sample(position, velocity, self.k * T)

    def answer(self, age: int = 0) -> bool:
        """Send a command answering the sample ``age`` samples before the newest."""
        return self.safety.on_command((self.k - age) * T)


def connected(limits=LIMITS, **kw):
    s = DriveSafety(limits, NAMES, **kw)
    s.link_up()
    return s, Board(s)


def enabled(limits=LIMITS, velocity=(0.0, 0.0)):
    """Return safety rules enabled, one sample at ``velocity`` seen and answered: 'torque'."""
    s, b = connected(limits)
    assert s.request_enable(True)[0]
    b.sample(velocity=velocity)
    assert b.answer() and s.output_mode == TORQUE
    return s, b


def test_starts_disabled_and_enables_only_with_a_link():
    s = DriveSafety(LIMITS, NAMES)
    assert not s.output_allowed and s.output_mode == OFF
    ok, why = s.request_enable(True)
    assert not ok and 'no link' in why
    s.link_up()
    assert s.request_enable(True)[0] and s.output_allowed and s.output_mode == TORQUE


def test_unauthenticated_link_refuses_enable_and_says_why():
    s, _ = connected(authenticated=False, unauthenticated_reason='key file missing')
    ok, why = s.request_enable(True)
    assert not ok and 'not authenticated' in why and 'key file missing' in why


def test_a_command_is_judged_by_the_stamp_of_the_sample_it_answers():
    s, b = connected()  # command_age_samples = 2 (the default)
    assert s.command_age(0) is None and not b.answer()  # no sample yet: nothing to answer
    for _ in range(5):
        b.sample()
    assert [s.command_age((5 - a) * T) for a in range(3)] == [0, 1, 2]
    assert s.command_age(2 * T) is None  # 3 samples old: older than every sample kept
    assert s.command_age(4 * T + 1) == 1  # between two samples: counted from the earlier
    assert s.command_age(5 * T + 1) == -1  # after the newest sample: it answers nothing seen
    assert [b.answer(a) for a in (0, 1, 2, 3, 10)] == [True, True, True, False, False]
    assert s.stale_commands == 3 and s.early_commands == 0  # the one before any sample too
    assert not s.on_command(6 * T) and s.early_commands == 1


def test_watchdog_arms_at_the_enable_then_trips_after_its_samples():
    s, b = connected()
    assert 'a fresh command is due within 3 samples' in s.request_enable(True)[1]
    # Armed from the enable: no answer for watchdog_samples (3) samples, then the 4th trips it.
    assert [b.sample() for _ in range(4)] == [[], [], [], ['watchdog']]
    assert 'watchdog' in s.reset() and s.request_enable(True)[0]
    assert b.answer()
    assert [b.sample() for _ in range(3)] == [[], [], []]
    assert b.sample() == ['watchdog'] and not s.output_allowed
    assert b.sample() == []  # latched once
    ok, why = s.request_enable(True)
    assert not ok and 'watchdog' in why and 'reset' in why
    assert 'watchdog' in s.reset() and s.request_enable(True)[0]


def test_late_answers_that_keep_arriving_trip_the_watchdog():
    """A starved controller: an answer arrives every sample, but for a sample 3 samples old."""
    s, b = enabled()
    trips = []
    for k in range(10):
        trips.append(b.sample())
        assert not b.answer(age=3)  # stale: missing for the watchdog
    # The last fresh command answered sample 1; watchdog_samples = 3: sample 5 trips it.
    assert trips == [[], [], [], ['watchdog']] + [[]] * 6
    assert s.stale_commands == 10 and 'at most 2 samples old' in s.faults['watchdog'].first


def test_a_controller_whose_every_answer_is_late_trips_the_watchdog_armed_at_the_enable():
    """A starved controller: 10 samples late from the enable on, never fresh."""
    s, b = connected()
    s.request_enable(True)
    trips = []
    for _ in range(6):
        trips.append(b.sample())
        b.answer(age=10)  # never fresh (older than the samples seen, or than 2)
    # Armed at the enable (sample 0): sample 4 is 4 > watchdog_samples 3 after it and trips,
    # before a path could have gone anywhere.
    assert trips == [[], [], [], ['watchdog'], [], []] and not s.output_allowed


def test_the_watchdog_counts_from_the_sample_a_command_answers_not_its_arrival():
    s, b = enabled()  # answered sample 1
    b.sample(), b.sample()
    assert b.answer(age=2)  # fresh (2 <= command_age_samples), but for sample 1 again
    assert b.sample() == []  # sample 4: 3 after sample 1
    assert b.sample() == ['watchdog']  # sample 5: 4 after it, whatever arrived since


def test_limits_latch_by_kind_with_a_count_and_the_first_message():
    s, b = connected()
    s.request_enable(True)
    assert b.sample((3.5, 0.0), (0.0, 0.0)) == ['position_limit']
    for k in range(100):
        assert b.sample((3.5 + k, 0.0), (30.0 + k, 0.0)) == (['speed_limit'] if k == 0 else [])
    assert set(s.faults) == {'position_limit', 'speed_limit'}
    assert s.faults['position_limit'].count == 101 and '3.5000' in s.faults['position_limit'].first
    assert len(s.fault_text()) < 300  # bounded, whatever the storm


def test_estop_latches_until_reset_and_reset_never_enables():
    s, _ = connected()
    s.request_enable(True)
    assert s.request_estop() and not s.request_estop()
    assert not s.output_allowed and not s.request_enable(True)[0]
    assert 'emergency stop' in s.reset()
    assert not s.output_allowed and s.request_enable(True)[0]


def test_link_loss_disables_and_latches_only_when_enabled():
    s, _ = connected()
    assert not s.link_lost('timeout') and not s.faults
    s.link_up()
    s.request_enable(True)
    assert s.link_lost('timeout') and 'link_lost' in s.faults and not s.output_allowed


def test_new_limits_the_arm_is_already_outside_are_refused():
    s, b = connected()
    b.sample((0.5, 0.5), (0.0, 0.0))
    with pytest.raises(ValueError, match='base at 0.5000 rad'):
        s.configure(DriveLimits((-3.0, -2.5), (0.1, 0.1), (18.0, 28.0), 3))
    s.configure(DriveLimits((-1.0, -1.0), (1.0, 1.0), (18.0, 28.0), 3, command_age_samples=5))
    assert s.limits.position_upper == (1.0, 1.0) and s.recent.samples.maxlen == 6
    with pytest.raises(ValueError):
        DriveLimits((1.0, 0.0), (0.0, 1.0), (1.0, 1.0), 3)
    with pytest.raises(ValueError, match='standstill_speed'):
        DriveLimits((-1.0, -1.0), (1.0, 1.0), (1.0, 1.0), 3, standstill_speed=0.0)


# ---- the stop: category 1 (brake, then off) while moving, category 0 otherwise ---------------
@pytest.mark.parametrize(
    'stop',
    [
        lambda s, b: s.latch('watchdog', 'test'),
        lambda s, b: s.request_estop(),
        lambda s, b: s.request_enable(False),
        lambda s, b: b.sample((0.0, 0.0), (18.5, 0.0)),  # the speed limit latches
        lambda s, b: b.sample((3.5, 0.0), (1.0, 0.0)),  # a position limit
    ],
    ids=['fault', 'estop', 'disable', 'speed_limit', 'position_limit'],
)
def test_a_stop_while_moving_brakes_until_every_joint_is_at_standstill_then_off(stop):
    s, b = enabled(velocity=MOVING[1])
    stop(s, b)
    assert s.output_mode == BRAKE and s.brakes == 1  # from the event on, no sample later
    b.answer()
    assert s.output_mode == BRAKE  # commands change nothing
    b.sample(velocity=(0.5, -0.2))
    b.sample(velocity=(0.0, 0.06))  # one joint still above 0.05 rad/s
    assert s.output_mode == BRAKE and s.brake_samples == 2
    b.sample(velocity=(0.0, -0.05))  # every joint at or below: power off
    assert s.output_mode == OFF and s.brake_samples == 3 and s.brake_timeouts == 0


def test_a_stop_at_standstill_is_off_at_once():
    s, b = enabled(velocity=(0.05, -0.05))
    s.request_estop()
    assert s.output_mode == OFF and s.brakes == 0


def test_a_controlled_stop_ends_after_brake_samples_whatever_the_speed():
    limits = DriveLimits((-3.0, -2.5), (3.0, 2.5), (18.0, 28.0), 3, brake_samples=4)
    s, b = enabled(limits, velocity=MOVING[1])
    s.request_estop()
    modes = []
    for _ in range(5):
        b.sample(velocity=(1.0, 0.0))  # not slowing down
        modes.append(s.output_mode)
    assert modes == [BRAKE] * 3 + [OFF] * 2 and s.brake_timeouts == 1


@pytest.mark.parametrize('kind', ['link_lost', 'board', 'heartbeat', 'internal'])
def test_faults_that_make_braking_impossible_are_category_0_even_while_braking(kind):
    s, b = enabled(velocity=MOVING[1])
    s.latch(kind, 'test')
    assert s.output_mode == OFF and s.brakes == 0
    s, b = enabled(velocity=MOVING[1])
    s.request_estop()
    assert s.output_mode == BRAKE
    s.latch(kind, 'test')  # braking cannot go on: power off now
    assert s.output_mode == OFF


def test_losing_the_link_ends_a_controlled_stop():
    s, b = enabled(velocity=MOVING[1])
    s.request_estop()
    assert s.output_mode == BRAKE
    s.link_lost('timeout')
    assert s.output_mode == OFF
    s.link_up()
    assert s.output_mode == OFF  # it does not resume: nothing is known about the arm meanwhile


def test_a_stop_while_already_stopped_does_not_restart_braking_and_reset_does_not_end_it():
    s, b = enabled(velocity=MOVING[1])
    s.request_enable(False)  # off? no: braking
    assert s.output_mode == BRAKE
    b.sample(velocity=MOVING[1])
    s.latch('watchdog', 'late')  # a second stop while braking: still the same stop
    assert s.output_mode == BRAKE and s.brakes == 1 and s.brake_samples == 1
    s.reset()
    assert s.output_mode == BRAKE
    b.sample(velocity=(0.0, 0.0))
    assert s.output_mode == OFF
    s.request_estop()  # disabled, arm still: nothing to brake
    assert s.output_mode == OFF and s.brakes == 1


def test_enabling_again_hands_the_arm_back_to_the_controller():
    s, b = enabled(velocity=MOVING[1])
    s.request_enable(False)
    assert s.output_mode == BRAKE
    assert s.request_enable(True)[0] and s.output_mode == TORQUE and not s.braking


def test_figures_report_the_mode_the_stale_commands_and_the_stops():
    s, b = enabled(velocity=MOVING[1])
    b.answer(age=3)
    s.request_estop()
    f = s.figures()
    assert (f['output_mode'], f['stale_commands'], f['brakes']) == ('brake', 1, 1)
    assert f['stop_stamp_ns'] == b.k * T  # the sample the stop began at
    assert s.summary() == ('error', 'fault, braking')
