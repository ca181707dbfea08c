"""The sim's lock-step bookkeeping and the drives' command watchdog: no processes, no clocks."""

import pytest
from scara_hardware.watchdog import CommandWatchdog
from scara_sim.lockstep import APPLY, Lockstep, REPEAT, REPUBLISH, STALE, TIMED_OUT


def test_only_the_awaited_sample_is_applied_and_repeats_are_told_from_stale_commands():
    steps = Lockstep(command_timeout=2.0, republish_timeout=0.1)
    steps.published(0, now=0.0)
    assert steps.on_command(5) == STALE and steps.waiting_for == 0
    assert steps.on_command(0) == APPLY and steps.waiting_for is None
    assert steps.on_command(0) == REPEAT  # the answer to a sample published again
    steps.published(5, now=0.01)
    assert steps.on_command(0) == REPEAT and steps.on_command(7) == STALE
    assert (steps.stale, steps.repeated) == (2, 2)
    assert steps.on_command(5) == APPLY


def test_a_lost_sample_is_published_again_then_the_run_times_out():
    steps = Lockstep(command_timeout=1.0, republish_timeout=0.1)
    assert steps.supervise(now=5.0) is None  # nothing awaited
    steps.published(0, now=0.0)
    assert steps.supervise(now=0.05) is None
    assert steps.supervise(now=0.15) == REPUBLISH and steps.republished == 1
    steps.published(0, now=0.15, again=True)  # the republish does not restart the timeout
    assert steps.supervise(now=0.2) is None
    assert steps.supervise(now=1.01) == TIMED_OUT
    never = Lockstep(command_timeout=1.0, republish_timeout=0.0)
    never.published(0, now=0.0)
    assert never.supervise(now=0.9) is None and never.republished == 0


def test_watchdog_expires_once_recovers_once_and_counts_every_sample_without_a_command():
    dog = CommandWatchdog(2)
    assert dog.check(0) == 'expired' and dog.trips == 1  # no command at all
    dog.command(1)
    assert dog.check(1) == 'recovered' and dog.check(3) is None  # 2 samples old: still fresh
    assert dog.check(3.5) == 'expired' and dog.check(4) is None and dog.trips == 3
    dog.configure(5)
    assert dog.check(4) == 'recovered'
    dog.disarm()
    assert not dog.armed and not dog.fresh(1)
    with pytest.raises(ValueError):
        CommandWatchdog(0)
