"""The CANopen master's pure parts: one controlword per SYNC, and the bus description."""

from pathlib import Path

import pytest
from scara_cia402.bus import (
    apply_overrides,
    BusError,
    load_bus,
    load_object_dictionary,
    MAX_OD_FILE_BYTES,
)
from scara_cia402.commander import DriveCommander
from scara_cia402.drive_profile import Control, State, statusword

CONFIG = Path(__file__).resolve().parents[1] / 'config'
OE, QSA, SOD = State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED


def commander(**bounds):
    return DriveCommander(
        **{'enable_cycles': 100, 'disable_cycles': 20, 'quick_stop_cycles': 200, **bounds}
    )


def word(state):
    return statusword(state)


def test_enabling_takes_one_transition_per_sync_and_torque_only_in_operation_enabled():
    c = commander()
    seen = []
    for state in (SOD, State.READY_TO_SWITCH_ON, State.SWITCHED_ON, OE):
        d = c.step(word(state), 'enabled')
        seen.append((d.control, d.torque))
    assert seen == [
        (Control.SHUTDOWN, False),
        (Control.SWITCH_ON, False),
        (Control.ENABLE_OPERATION, False),
        (Control.ENABLE_OPERATION, True),
    ]


def test_a_fault_reset_is_bit_7_low_at_one_sync_and_high_at_the_next():
    c = commander()
    fault = word(State.FAULT)
    controls = [c.step(fault, 'enabled', reset=True).control for _ in range(4)]
    # low, high, low, high: the drive sees a rising edge from one SYNC to the next, never a
    # low and a high in one SYNC interval (only the last RPDO of an interval counts).
    assert controls == [0x80, 0x00, 0x80, 0x00]
    c = commander()
    c.step(word(OE), 'enabled')  # the last control had bit 7 low
    assert c.step(fault, 'enabled', reset=True).control == Control.FAULT_RESET
    assert c.step(fault, 'enabled', reset=False).control == Control.DISABLE_VOLTAGE


def test_quick_stop_is_held_until_the_drive_reports_switch_on_disabled_whatever_is_wanted():
    c = commander(quick_stop_cycles=5)
    assert c.step(word(OE), 'quick_stop').control == Control.QUICK_STOP
    for want in ('disabled', 'enabled', 'quick_stop', 'disabled'):
        d = c.step(word(QSA), want)
        assert d.control == Control.QUICK_STOP and not d.torque, want  # never cut the ramp
    assert c.step(word(QSA), 'disabled').fault.startswith('still in QUICK STOP ACTIVE after 5')
    assert c.step(word(SOD), 'disabled').control == Control.SHUTDOWN


def test_disabling_an_enabled_drive_brakes_it_first():
    c = commander()
    assert c.step(word(OE), 'disabled').control == Control.QUICK_STOP
    assert c.step(word(State.SWITCHED_ON), 'disabled').control == Control.SHUTDOWN


def test_a_state_not_reached_in_its_bound_is_a_fault_naming_the_state():
    c = commander(enable_cycles=3)
    faults = [c.step(word(State.SWITCHED_ON), 'enabled').fault for _ in range(4)]
    assert faults[:2] == ['', ''] and 'did not reach OPERATION ENABLED within 3' in faults[2]
    assert 'switched on' in faults[2].lower() and faults[3] == ''  # once, not every SYNC
    c = commander(disable_cycles=3)
    faults = [c.step(word(OE), 'quick_stop').fault for _ in range(3)]
    assert 'did not reach a state without torque within 3 SYNCs' in faults[2]


def test_an_unknown_want_is_an_error():
    with pytest.raises(ValueError, match='want must be one of'):
        commander().step(word(OE), 'coast')


# ---- the bus description ------------------------------------------------------------------------
def write(tmp_path, text, name='bus.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


BUS = """
bus: {interface: udp_multicast, channel: 239.74.163.2, port: 46001}
master: {node_id: 100, heartbeat_time: 0.01}
defaults: {eds: drive.eds, master_timeout: 0.08}
drives:
  - {joint: 2, node_id: 5, quick_stop_option: 6, identity: {vendor_id: 0x1234}}
  - joint: 1
    node_id: 4
    scale: {counts_per_rev: 1000, sign: -1, offset: 0.5}
    sdo: [[0x6085, 0, 1000000], [0x2000, 3, -7]]
"""


def test_the_shipped_bus_file_reads_and_names_the_shipped_eds():
    bus = load_bus(CONFIG / 'canopen_bus.yaml')
    assert bus.node_ids == (1, 2) and bus.master_node_id == 127
    assert all(Path(d.eds) == CONFIG / 'scara_drive.eds' for d in bus.drives)
    assert all(d.abort_connection_option == 3 and d.quick_stop_option == 2 for d in bus.drives)


def test_a_bus_file_gives_each_drive_its_values_and_the_defaults(tmp_path):
    bus = load_bus(write(tmp_path, BUS))
    one, two = bus.drives  # sorted by joint
    assert (one.joint, one.node_id, two.node_id) == (1, 4, 5)
    assert (one.counts_per_rev, one.sign, one.offset) == (1000, -1, 0.5)
    assert one.sdo == ((0x6085, 0, 1000000), (0x2000, 3, -7))
    assert two.quick_stop_option == 6 and two.vendor_id == 0x1234 and two.product_code is None
    assert one.master_timeout == two.master_timeout == 0.08
    assert one.eds == str(tmp_path / 'drive.eds')
    assert (bus.interface, bus.port, bus.master_heartbeat_time) == ('udp_multicast', 46001, 0.01)


def test_set_parameters_override_the_bus_file(tmp_path):
    bus = load_bus(write(tmp_path, BUS))
    p = {
        'can_interface': 'socketcan',
        'can_channel': '',
        'bitrate': 0,
        'can_port': 0,
        'node_ids': [7, 8],
        'eds_files': ['', '/x.dcf'],
        'heartbeat_time': 0.0,
        'heartbeat_timeout': 0.25,
    }
    out = apply_overrides(bus, p, '/default.eds')
    assert (out.interface, out.channel, out.port) == ('socketcan', '239.74.163.2', 46001)
    assert out.node_ids == (7, 8) and out.drives[1].eds == '/x.dcf'
    assert [d.heartbeat_timeout for d in out.drives] == [0.25, 0.25]
    assert out.drives[0].heartbeat_time == 0.02  # 0: the file's (here its default)
    assert apply_overrides(bus, {**p, 'node_ids': [0, 0]}, '').node_ids == (4, 5)
    with pytest.raises(BusError, match='node ids must differ'):
        apply_overrides(bus, {**p, 'node_ids': [100, 8]}, '/default.eds')  # the master's id


@pytest.mark.parametrize(
    'text, message',
    [
        ('drives: []', 'drives: expected a list of two drives'),
        ('bus: {bitrate: 5}\n' + BUS.split('\n', 2)[2], 'bus.bitrate: 5 is outside'),
        (BUS.replace('quick_stop_option: 6', 'quick_stop_option: 0'), 'quick_stop_option: 0'),
        (BUS.replace('node_id: 5', 'node_id: 4'), 'node ids must differ'),
        (BUS.replace('joint: 2', 'joint: 1'), 'one drive for joint 1 and one for joint 2'),
        (BUS.replace('sdo: [[', 'sdo: [[0x10000, 0, 1], ['), 'index 0x10000'),
        (BUS.replace('master:', 'masters:'), "unknown key 'masters'"),
        (BUS.replace('identity: {vendor_id: 0x1234}', 'identity: {vendor: 1}'), "'vendor'"),
        (BUS.replace('heartbeat_time: 0.01', 'heartbeat_time: .inf'), 'is not a finite number'),
        (BUS.replace('port: 46001', 'port: [' + '1, ' * 5000 + '1]'), 'a number, got [1,'),
    ],
)
def test_a_bad_bus_file_is_one_line_naming_the_key(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(BusError, match=message.replace('[', r'\[').replace('(', r'\(')) as err:
        load_bus(path)
    text = str(err.value)
    assert '\n' not in text and str(path) in text and len(text) < 300, text


def test_an_eds_with_the_objects_the_backend_needs_is_read():
    od, warning = load_object_dictionary(str(CONFIG / 'scara_drive.eds'), 1)
    assert 0x6040 in od and 0x1016 in od and 0x6007 in od and warning == ''


def test_a_bad_eds_is_one_line_and_never_a_hang(tmp_path):
    import random

    rng = random.Random(3)
    junk = write(tmp_path, ''.join(chr(rng.randrange(32, 127)) for _ in range(3000)), 'r.eds')
    with pytest.raises(BusError, match='is not a valid EDS/DCF|lacks'):
        load_object_dictionary(str(junk), 1)
    big = tmp_path / 'big.eds'
    with big.open('wb') as f:
        f.truncate(MAX_OD_FILE_BYTES + 1)  # sparse: 4 MiB + 1 without writing it
    with pytest.raises(BusError, match='larger than 4 MiB'):
        load_object_dictionary(str(big), 1)
    with pytest.raises(BusError, match='is not a regular file'):
        load_object_dictionary(str(tmp_path), 1)
    with pytest.raises(BusError, match='No such file'):
        load_object_dictionary(str(tmp_path / 'none.eds'), 1)


def test_an_eds_without_the_master_watch_objects_needs_the_users_consent(tmp_path):
    text = (CONFIG / 'scara_drive.eds').read_text()
    lean = write(tmp_path, _without(text, ('1016', '6007')), 'lean.eds')
    with pytest.raises(BusError, match='no 0x1016 consumer heartbeat time.*allow_unwatched'):
        load_object_dictionary(str(lean), 1)
    od, warning = load_object_dictionary(str(lean), 1, allow_unwatched=True)
    assert 'would keep its last torque' in warning and 0x6040 in od
    bare = write(tmp_path, _without(text, ('6072',)), 'bare.eds')
    with pytest.raises(BusError, match='lacks 0x6072 max torque'):
        load_object_dictionary(str(bare), 1, allow_unwatched=True)


def _without(eds: str, indices) -> str:
    """Return the EDS text without the sections (and list entries) of ``indices``."""
    out, skip = [], False
    for line in eds.splitlines():
        if line.startswith('['):
            skip = any(line.upper().startswith(f'[{i}') for i in indices)
        elif '=0x' in line and any(line.upper().endswith(f'=0X{i}') for i in indices):
            continue
        if not skip:
            out.append(line)
    return '\n'.join(out) + '\n'
