"""The CiA 402 profile: the drive's state machine, the master's controlwords, the units (pure)."""

import pytest
from scara_sim.cia402.drive_profile import (
    Control,
    DriveStateMachine,
    next_control,
    State,
    state_of,
    statusword,
    Units,
)


@pytest.mark.parametrize('state', list(State))
def test_every_statusword_decodes_to_its_state(state):
    assert state_of(statusword(state)) is state
    assert state_of(statusword(state, warning=True)) is state


def drive_to(want, machine, *, reset=False, cycles=10):
    """Let the master's controlwords act on a drive for some cycles; return the states seen."""
    seen, last = [], 0
    for _ in range(cycles):
        last = next_control(machine.word, want, reset=reset, last=last)
        seen.append(machine.control(last))
    return seen


def test_the_master_enables_a_drive_through_the_states_and_only_then_torque_flows():
    m = DriveStateMachine()
    assert not m.torque_allowed
    seen = drive_to('enabled', m)
    assert seen[:3] == [State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED]
    assert m.torque_allowed
    drive_to('disabled', m, cycles=1)
    assert m.state is State.READY_TO_SWITCH_ON and not m.torque_allowed


def test_quick_stop_stops_torque_at_once_and_ends_switched_off():
    m = DriveStateMachine()
    drive_to('enabled', m)
    assert drive_to('quick_stop', m, cycles=1) == [State.QUICK_STOP_ACTIVE]
    assert not m.torque_allowed
    drive_to('quick_stop', m, cycles=2)
    assert m.state is State.SWITCH_ON_DISABLED


def test_a_fault_is_left_only_by_a_fault_reset_edge_then_enabled_again():
    m = DriveStateMachine()
    drive_to('enabled', m)
    m.fault()
    assert not m.torque_allowed
    drive_to('enabled', m)  # no reset asked: stays in FAULT
    assert m.state is State.FAULT
    m.control(Control.FAULT_RESET)
    m.control(Control.FAULT_RESET)  # held high: one edge only
    assert m.state is State.SWITCH_ON_DISABLED
    m2 = DriveStateMachine()
    m2.fault()
    drive_to('enabled', m2, reset=True)
    assert m2.state is State.OPERATION_ENABLED


def test_a_drive_that_refuses_to_enable_stays_switched_on():
    m = DriveStateMachine(refuse_enable=True)
    drive_to('enabled', m)
    assert m.state is State.SWITCHED_ON and not m.torque_allowed


def test_units_convert_counts_and_per_mille_to_si_and_saturate_int16():
    u = Units(38400, 50_000, sign=-1, offset=0.5)
    assert u.position(38400) == pytest.approx(-2 * 3.141592653589793 + 0.5)
    assert u.velocity(-38400) == pytest.approx(2 * 3.141592653589793)
    assert u.per_mille(-5.0) == 100 and u.torque(100) == pytest.approx(-5.0)
    assert Units(25600, 3_300).per_mille(1e9) == 32767
    assert Units(25600, 3_300).per_mille(-1e9) == -32768
