"""
The hardware bridge's parameters (one list, with descriptions and ranges) and what they describe.

Pure (no rclpy): the bridge node declares them; the drive values (counts per revolution, gain,
position limits) default to what ``scara_model`` says, a real arm's factory values override them.

The speed limits are the arm's, not the motors': the shipped paths' needs plus a margin.  The
planner's peak joint speeds over the shipped scenarios (square, triangle and hexagon at 200 and
400 mm/s, the joint move) are 1.61 rad/s (base, square_400) and 2.10 rad/s (upper, square_400);
times :data:`SPEED_MARGIN` (2: the controller's own transients beside the path, a disturbance)
and rounded up to 0.5 rad/s that is the default ``speed_limits`` of ``config/bridge.yaml``, 3.5
and 4.5 rad/s — 19 % and 16 % of the motors' 18.8 and 28.3 rad/s.  A faster path gets the same
margin over its own peaks (:func:`speed_limits_for_path`, what ``experiment --hardware``
passes), never above the motors'.
``src/vsfuzzy_scenarios/test/test_speed_limits.py`` recomputes the peaks and checks all this.
"""

from __future__ import annotations

import math
from typing import Sequence

from scara_model import load_model
from vsfuzzy_params import packaged_parameters, ParamSpec
from vsfuzzy_params.realtime import SPECS as REALTIME_SPECS

from .drive import BrakeLaw
from .safety import DriveLimits

__all__ = [
    'SPECS',
    'SPEED_MARGIN',
    'brake_law',
    'default_parameters',
    'drive_limits',
    'model_parameters',
    'speed_limits_for_path',
]

SPEED_MARGIN = 2.0  # the speed limit over a path's peak joint speed

SPECS = (
    ParamSpec(
        'backend',
        'string',
        'The bus to the drives, an installed backend (entry-point group scara_hardware.backends):'
        " link: the project's I/O board (protocol v3); canopen: CiA 402 servo drives over "
        'CANopen (cyclic synchronous torque)',
        read_only=True,
    ),
    ParamSpec(
        'transport', 'string', 'Link to the board', choices=('udp', 'serial'), read_only=True
    ),
    ParamSpec('address', 'string', "UDP: the board's address (name or IPv4)", read_only=True),
    ParamSpec('port', 'int', "UDP: the board's port", lo=1, hi=65535, read_only=True),
    ParamSpec('local_port', 'int', 'UDP: our port (0 = any)', lo=0, hi=65535, read_only=True),
    ParamSpec('serial_port', 'string', 'Serial: the device', read_only=True),
    ParamSpec('baud', 'int', 'Serial: baud rate', lo=1200, hi=12_000_000, read_only=True),
    ParamSpec(
        'key_file',
        'string',
        "The arm's link secret (owner-only file); empty: the default key "
        '($VSFUZZY_BOARD_KEY or ~/.config/vsfuzzy/board.key, created on first use)',
        read_only=True,
    ),
    ParamSpec(
        'allow_unauthenticated',
        'bool',
        'Allow enabling the outputs over a link without a key '
        '(anybody who reaches the board could then drive the arm)',
        read_only=True,
    ),
    ParamSpec(
        'takeover',
        'bool',
        'Take the arm from another PC whose session is alive (the board refuses a second PC '
        'otherwise, and tells the first one it lost the arm)',
        read_only=True,
    ),
    ParamSpec(
        'counts_per_rev',
        'double_array',
        'Resolver counts per revolution, per joint',
        lo=1.0,
        hi=1e9,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'volts_per_newton_metre',
        'double_array',
        'Drive gain per joint [V/(N m)]',
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
        read_only=True,
    ),
    ParamSpec(
        'offsets',
        'double_array',
        'Angle added after the count conversion, per joint [rad]',
        lo=-10.0,
        hi=10.0,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'signs',
        'double_array',
        'Counter direction per joint (+1 / -1)',
        lo=-1.0,
        hi=1.0,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'position_lower',
        'double_array',
        'Lower position limits [rad]',
        lo=-20.0,
        hi=20.0,
        length=2,
    ),
    ParamSpec(
        'position_upper',
        'double_array',
        'Upper position limits [rad]',
        lo=-20.0,
        hi=20.0,
        length=2,
    ),
    ParamSpec(
        'speed_limits',
        'double_array',
        'Speed limits per joint [rad/s]: above one latches a fault (default: the shipped '
        "paths' peak joint speeds x 2)",
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'watchdog_samples',
        'int',
        'Samples (board STATUS frames / SYNCs) since the sample the newest fresh command '
        'answered before a latched watchdog fault stops the arm',
        lo=1,
        hi=1000,
    ),
    ParamSpec(
        'command_age_samples',
        'int',
        'A joint_commands answering a sample more than this many samples older than the newest '
        '(by its header stamp) is stale: refused, counted, missing for the watchdog',
        lo=0,
        hi=100,
    ),
    ParamSpec(
        'standstill_speed',
        'double',
        'A controlled stop ends (outputs to 0 V) once every joint is at or below this speed '
        '[rad/s]; a stop while slower is at 0 V at once',
        lo=0.001,
        hi=10.0,
    ),
    ParamSpec(
        'brake_timeout',
        'double',
        'Longest controlled stop [s]: then 0 V whatever the speed (counted as brake_timeouts)',
        lo=0.005,
        hi=10.0,
    ),
    ParamSpec(
        'brake_deceleration',
        'double_array',
        'Board link: the deceleration a controlled stop asks of each joint [rad/s^2] (scaled '
        "down together where the motors' torque limits require)",
        lo=0.0,
        hi=1000.0,
        length=2,
        lo_exclusive=True,
        read_only=True,
    ),
    ParamSpec(
        'brake_time_constant',
        'double',
        'Board link: time constant of the controlled stop near standstill [s] (deceleration '
        'speed / this, up to brake_deceleration)',
        lo=0.01,
        hi=1.0,
        read_only=True,
    ),
    ParamSpec(
        'link_timeout',
        'double',
        'Time without a status frame before the link counts as lost [s]',
        lo=0.0,
        hi=60.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'reconnect_max_backoff',
        'double',
        'Longest wait between reconnection attempts [s]',
        lo=0.05,
        hi=600.0,
    ),
    ParamSpec(
        'publish_clock',
        'bool',
        "Publish /clock from the board's sample time, so the planner and "
        'the controller can run lock-step with the board (board-synchronous)',
        read_only=True,
    ),
    ParamSpec('diagnostics_period', 'double', 'Period of /diagnostics [s]', lo=0.05, hi=60.0),
    ParamSpec(
        'bus_file',
        'string',
        'CANopen: the bus description (YAML: the bus, the master, each drive: node id, EDS/DCF, '
        "SDO writes, scale, heartbeat times, identity); empty: the package's "
        'share/scara_cia402/config/canopen_bus.yaml.  The CANopen parameters below that are set '
        '(non-empty, non-zero) override it',
        read_only=True,
    ),
    ParamSpec(
        'can_interface',
        'string',
        "CANopen: python-can's interface (socketcan on a real bus; udp_multicast between "
        "processes, for the emulator); empty: the bus file's",
        read_only=True,
    ),
    ParamSpec(
        'can_channel',
        'string',
        'CANopen: the channel (socketcan: can0; udp_multicast: the multicast group); empty: the '
        "bus file's",
        read_only=True,
    ),
    ParamSpec(
        'bitrate',
        'int',
        "CANopen: bit rate [bit/s] (socketcan); 0: the bus file's",
        lo=0,
        hi=1_000_000,
        read_only=True,
    ),
    ParamSpec(
        'can_port',
        'int',
        "CANopen over udp_multicast: the UDP port (one bus per port); 0: the bus file's",
        lo=0,
        hi=65535,
        read_only=True,
    ),
    ParamSpec(
        'node_ids',
        'int_array',
        "CANopen: the node id of each joint drive; [0, 0]: the bus file's",
        lo=0,
        hi=127,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'eds_files',
        'string_array',
        "CANopen: each drive's EDS or DCF file; empty: the bus file's (the shipped one names "
        "the emulator's share/scara_cia402/config/scara_drive.eds)",
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'heartbeat_time',
        'double',
        "CANopen: the drives' heartbeat producer time the bridge sets [s]; 0: the bus file's",
        lo=0.0,
        hi=10.0,
        read_only=True,
    ),
    ParamSpec(
        'heartbeat_timeout',
        'double',
        'CANopen: a drive silent this long [s] latches a heartbeat fault, all torques to zero; '
        "0: the bus file's",
        lo=0.0,
        hi=60.0,
        read_only=True,
    ),
    ParamSpec(
        'sync_hold',
        'double',
        'CANopen, board-synchronous runs (publish_clock): the longest a SYNC waits past its '
        'deadline for the command answering the last sample [s], so that on a loaded host a '
        'late answer still takes effect at that SYNC (0: the SYNC keeps its period, as a real '
        "bus's drives expect; the emulator's runs use one period)",
        lo=0.0,
        hi=0.02,
        read_only=True,
    ),
    ParamSpec(
        'allow_unwatched_drives',
        'bool',
        'CANopen: accept drives without a heartbeat consumer (0x1016) or abort connection '
        'option (0x6007): such a drive keeps its last torque when the bridge dies',
        read_only=True,
    ),
    *REALTIME_SPECS,
)


def model_parameters(model) -> dict:
    """Return the arm's drive parameters as the model gives them (a real arm overrides them)."""
    return {
        'counts_per_rev': [int(j.counts_per_rev) for j in model.joints],
        'volts_per_newton_metre': [model.volts_per_newton_metre(j) for j in range(2)],
        'position_lower': [j.position_limits[0] for j in model.joints],
        'position_upper': [j.position_limits[1] for j in model.joints],
    }


def speed_limits_for_path(peaks: Sequence[float], model) -> list[float]:
    """
    Return the speed limits [rad/s] for a path whose peak joint speeds are ``peaks`` [rad/s].

    :data:`SPEED_MARGIN` over the peaks, never below the default ``speed_limits`` (the shipped
    paths') nor above the motors' limits.
    """
    default = default_parameters()['speed_limits']
    return [
        min(model.speed_limits[j], max(default[j], SPEED_MARGIN * abs(peaks[j])))
        for j in range(2)
    ]


def default_parameters() -> dict:
    """Return the bridge's defaults: the drive values derived from the model, then bridge.yaml."""
    packaged = packaged_parameters('scara_hardware', 'bridge.yaml')
    return {**model_parameters(load_model()), **packaged}


def drive_limits(p, sample_time: float | None = None) -> DriveLimits:
    """
    Return the safety limits a parameter set describes (ValueError naming the problem).

    ``sample_time`` [s] (default: the model's) turns ``brake_timeout`` into samples.
    """
    if any(s not in (-1.0, 1.0) for s in p['signs']):
        raise ValueError("parameter 'signs': each sign must be +1 or -1")
    period = load_model().sample_time if sample_time is None else sample_time
    try:
        return DriveLimits(
            tuple(p['position_lower']),
            tuple(p['position_upper']),
            tuple(p['speed_limits']),
            p['watchdog_samples'],
            command_age_samples=p['command_age_samples'],
            standstill_speed=p['standstill_speed'],
            brake_samples=max(1, math.ceil(p['brake_timeout'] / period - 1e-9)),
        )
    except ValueError as exc:
        raise ValueError(f"parameters 'position_lower' / 'position_upper': {exc}") from None


def brake_law(p, model) -> BrakeLaw:
    """Return the board link's controlled stop a parameter set describes."""
    return BrakeLaw(model, tuple(p['brake_deceleration']), p['brake_time_constant'])
