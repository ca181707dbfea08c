"""The CiA 402 profile (pure): the drive's state machine, quick stop, heartbeat consumer, units."""

import math

import pytest
from scara_cia402.drive_profile import next_control, State, state_of, statusword, Units
from scara_cia402.strict_drive import HeartbeatConsumer, PowerStateMachine, QuickStopRamp

S = State
# The sequence of controlwords that puts a fresh (powered-up) drive in each state.
TO = {
    S.SWITCH_ON_DISABLED: (),
    S.READY_TO_SWITCH_ON: (0x06,),
    S.SWITCHED_ON: (0x06, 0x07),
    S.OPERATION_ENABLED: (0x06, 0x07, 0x0F),
    S.QUICK_STOP_ACTIVE: (0x06, 0x07, 0x0F, 0x02),
}


def machine_in(state: State, *, option: int = 2, refuse_enable: bool = False):
    m = PowerStateMachine(refuse_enable=refuse_enable)
    m.quick_stop_option = option
    m.power_up()
    if state is S.FAULT:
        m.fault()
    for word in TO.get(state, ()):
        m.apply(word)
    assert m.state is state
    return m


@pytest.mark.parametrize('state', list(State))
def test_every_statusword_decodes_to_its_state(state):
    assert state_of(statusword(state)) is state
    assert state_of(statusword(state, warning=True)) is state


@pytest.mark.parametrize('state', [s for s in State if s is not S.FAULT_REACTION_ACTIVE])
def test_the_drives_statusword_decodes_to_its_state_with_every_flag(state):
    m = PowerStateMachine()
    if state is not S.NOT_READY:
        m = machine_in(state)
    for flags in ({}, {'warning': True, 'limited': True, 'follows': True}):
        word = m.word(**flags)
        assert state_of(word) is state, hex(word)
        assert bool(word & 0x0020) == (state is not S.QUICK_STOP_ACTIVE)  # bit 5: not stopping
        assert bool(word & 0x0200) == (state is not S.NOT_READY)  # remote


# (state, controlword, next state): every transition of the CiA 402 state machine, 2-16.
TRANSITIONS = [
    (S.SWITCH_ON_DISABLED, 0x06, S.READY_TO_SWITCH_ON),  # 2
    (S.READY_TO_SWITCH_ON, 0x07, S.SWITCHED_ON),  # 3
    (S.READY_TO_SWITCH_ON, 0x0F, S.OPERATION_ENABLED),  # 3 + 4
    (S.SWITCHED_ON, 0x0F, S.OPERATION_ENABLED),  # 4
    (S.OPERATION_ENABLED, 0x07, S.SWITCHED_ON),  # 5
    (S.SWITCHED_ON, 0x06, S.READY_TO_SWITCH_ON),  # 6
    (S.READY_TO_SWITCH_ON, 0x00, S.SWITCH_ON_DISABLED),  # 7 disable voltage
    (S.READY_TO_SWITCH_ON, 0x02, S.SWITCH_ON_DISABLED),  # 7 quick stop
    (S.OPERATION_ENABLED, 0x06, S.READY_TO_SWITCH_ON),  # 8
    (S.OPERATION_ENABLED, 0x00, S.SWITCH_ON_DISABLED),  # 9
    (S.SWITCHED_ON, 0x00, S.SWITCH_ON_DISABLED),  # 10 disable voltage
    (S.SWITCHED_ON, 0x02, S.SWITCH_ON_DISABLED),  # 10 quick stop
    (S.OPERATION_ENABLED, 0x02, S.QUICK_STOP_ACTIVE),  # 11
    (S.QUICK_STOP_ACTIVE, 0x00, S.SWITCH_ON_DISABLED),  # 12 disable voltage (cuts the ramp)
    (S.FAULT, 0x80, S.SWITCH_ON_DISABLED),  # 15
    # Commands a state does not take: it stays.
    (S.SWITCH_ON_DISABLED, 0x07, S.SWITCH_ON_DISABLED),
    (S.SWITCH_ON_DISABLED, 0x0F, S.SWITCH_ON_DISABLED),
    (S.QUICK_STOP_ACTIVE, 0x0F, S.QUICK_STOP_ACTIVE),  # 0x605A 2: no transition 16
    (S.QUICK_STOP_ACTIVE, 0x06, S.QUICK_STOP_ACTIVE),
    (S.FAULT, 0x0F, S.FAULT),
    (S.FAULT, 0x06, S.FAULT),
]


@pytest.mark.parametrize('start, word, after', TRANSITIONS)
def test_each_transition_of_the_state_machine(start, word, after):
    assert machine_in(start).apply(word) is after


def test_transition_16_only_with_quick_stop_option_5_or_6():
    for option in (5, 6):
        assert machine_in(S.QUICK_STOP_ACTIVE, option=option).apply(0x0F) is S.OPERATION_ENABLED
    for option in (1, 2):
        assert machine_in(S.QUICK_STOP_ACTIVE, option=option).apply(0x0F) is S.QUICK_STOP_ACTIVE


def test_a_fault_reset_is_a_rising_edge_of_bit_7_between_applied_controlwords():
    m = machine_in(S.FAULT)
    m.last_control = 0x80  # bit 7 already high when the fault came: no edge
    assert m.apply(0x80) is S.FAULT
    assert m.apply(0x00) is S.FAULT and m.apply(0x80) is S.SWITCH_ON_DISABLED
    m.fault()
    assert m.apply(0x86) is S.FAULT  # still high: no edge
    assert m.apply(0x06) is S.FAULT and m.apply(0x86) is S.SWITCH_ON_DISABLED  # edge only


def test_quick_stop_options_coast_or_end_disabled_or_hold_after_standstill():
    assert machine_in(S.OPERATION_ENABLED, option=0).apply(0x02) is S.SWITCH_ON_DISABLED
    for option, end in ((1, S.SWITCH_ON_DISABLED), (2, S.SWITCH_ON_DISABLED)):
        m = machine_in(S.QUICK_STOP_ACTIVE, option=option)
        assert m.torque_on  # braking
        m.standstill()
        assert m.state is end and not m.torque_on
    for option in (5, 6):
        m = machine_in(S.QUICK_STOP_ACTIVE, option=option)
        m.standstill()
        assert m.state is S.QUICK_STOP_ACTIVE and m.word() & 0x0400  # at standstill, held


def test_disable_voltage_during_the_ramp_is_counted_as_cut_after_standstill_not():
    m = machine_in(S.QUICK_STOP_ACTIVE, option=6)
    m.apply(0x00)
    assert m.ramps_cut == 1
    m = machine_in(S.QUICK_STOP_ACTIVE, option=6)
    m.standstill()
    m.apply(0x00)
    assert m.ramps_cut == 0 and m.state is S.SWITCH_ON_DISABLED


def test_a_drive_that_refuses_to_enable_stays_switched_on():
    m = machine_in(S.READY_TO_SWITCH_ON, refuse_enable=True)
    assert m.apply(0x0F) is S.SWITCHED_ON and m.apply(0x0F) is S.SWITCHED_ON


def test_the_masters_controlwords_enable_and_reset_the_strict_drive():
    """The contract between next_control (the master's) and the drive's state machine."""
    m = machine_in(S.FAULT)
    last, seen = 0, []
    for _ in range(8):
        last = next_control(m.word(), 'enabled', reset=True, last=last)
        seen.append(m.apply(last))
    assert seen[-1] is S.OPERATION_ENABLED and S.SWITCH_ON_DISABLED in seen


def test_the_quick_stop_ramp_brakes_within_its_deceleration_and_torque_bound():
    ramp = QuickStopRamp(gain=100.0)
    omega, inertia, dt = 4.0, 1.9, 0.005
    ramp.start(omega)
    steps = 0
    while not ramp.at_standstill(omega):
        tau = ramp.torque(omega, 20.0, 60.0, dt)
        assert -60.0 <= tau <= 0.0
        omega += tau / inertia * dt
        steps += 1
        assert steps < 400
    # 4 rad/s at 20 rad/s^2 is 0.2 s, and the loop's lag (gain 100, inertia 1.9: 19 ms) after.
    assert 0.2 <= steps * dt <= 0.2 + 10 * inertia / 100.0


def test_the_heartbeat_consumer_starts_with_the_first_heartbeat_and_reports_a_loss_once():
    c = HeartbeatConsumer()
    assert HeartbeatConsumer.parse(0x007F0064) == (0x7F, 0.1)
    c.configure(1, 0x007F0064)
    assert c.expired(100.0) == [] and c.next_deadline() == math.inf  # not monitored yet
    c.heard(0x7F, 10.0)
    assert c.expired(10.1) == [] and c.expired(10.11) == [0x7F] and c.expired(11.0) == []
    assert c.heard(0x7F, 12.0)  # resumed
    assert c.conflicts(2, 0x007F0032) and not c.conflicts(1, 0x007F0032)
    c.configure(1, 0)
    assert c.producers == set()


def test_units_convert_counts_and_per_mille_to_si_and_saturate_int16():
    u = Units(38400, 50_000, sign=-1, offset=0.5)
    assert u.position(38400) == pytest.approx(-2 * 3.141592653589793 + 0.5)
    assert u.velocity(-38400) == pytest.approx(2 * 3.141592653589793)
    assert u.per_mille(-5.0) == 100 and u.torque(100) == pytest.approx(-5.0)
    assert Units(25600, 3_300).per_mille(1e9) == 32767
    assert Units(25600, 3_300).per_mille(-1e9) == -32768
