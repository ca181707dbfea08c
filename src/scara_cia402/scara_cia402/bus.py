"""
A CANopen bus description: the bus, the master, and each joint's drive (pure: no bus, no ROS).

One YAML file per bus, in the spirit of ros2_canopen's ``bus.yml``::

    bus:    {interface: socketcan, channel: can0, bitrate: 1000000, port: 0}
    master: {node_id: 127, heartbeat_time: 0.02}
    defaults:                    # every drive's, unless the drive says otherwise
      eds: scara_drive.eds       # EDS or DCF, relative to this file's folder
      heartbeat_time: 0.02       # s: the drive's heartbeat producer time (0x1017)
      heartbeat_timeout: 0.2     # s: the master's consumer of the drive's heartbeat
      master_timeout: 0.2        # s: the drive's consumer of the master's heartbeat (0x1016)
      abort_connection_option: 3 # 0x6007, a lost master: 1 fault, 2 disable voltage, 3 quick stop
      quick_stop_option: 2       # 0x605A: 2 = quick-stop ramp, then SWITCH ON DISABLED
      quick_stop_timeout: 1.0    # s: a quick stop not ended by then is a fault
    drives:
      - {joint: 1, node_id: 1, identity: {vendor_id: 0x..., product_code: 0x...},
         scale: {counts_per_rev: 38400, sign: 1, offset: 0.0},
         sdo: [[0x6085, 0, 1000000]]}   # (index, sub-index, value) written at start-up
      - {joint: 2, node_id: 2}

:func:`load_bus` reads it within the bounds of every parameter file (size, UTF-8, depth), checks
every key and value and names the key path of the first problem (:class:`BusError`).
:func:`load_object_dictionary` reads an EDS or DCF within bounds and checks that it has the
objects the backend uses (a random or huge file is one line, never a hang).  ROS parameters that
are set (non-empty) override the file: :func:`apply_overrides`.

The emulated bus between processes (python-can's ``udp_multicast``: one bus per UDP port) is
named here once: :data:`UDP_MULTICAST_GROUP` and :func:`udp_bus_port` (a run's and a test's
ports derive from their ROS domain id, on two bases so that the two never share a bus).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import stat
from typing import Any, Mapping, Sequence

from vsfuzzy_params import ParameterError, read_yaml_file

__all__ = [
    'UDP_MULTICAST_GROUP',
    'UDP_PORT_BASES',
    'udp_bus_port',
    'default_bus_file',
    'default_eds',
    'BusError',
    'BusDescription',
    'DriveDescription',
    'load_bus',
    'apply_overrides',
    'load_object_dictionary',
    'REQUIRED_OBJECTS',
    'MASTER_WATCH_OBJECTS',
    'MAX_OD_FILE_BYTES',
]

# python-can's default IPv4 group of udp_multicast (every emulated bus; a bus is a port).
UDP_MULTICAST_GROUP = '239.74.163.2'
# The first UDP port of an emulated bus, + the ROS domain id: experiment runs, tests.
UDP_PORT_BASES = {'run': 45000, 'test': 46000}


def udp_bus_port(domain_id: int, kind: str = 'run') -> int:
    """Return the UDP port of the emulated bus of ROS domain ``domain_id`` ('run' or 'test')."""
    return UDP_PORT_BASES[kind] + domain_id


def _shared_config(name: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    return str(Path(get_package_share_directory('scara_cia402')) / 'config' / name)


def default_eds() -> str:
    """Return the shipped drives' EDS file (share/scara_cia402/config/scara_drive.eds)."""
    return _shared_config('scara_drive.eds')


def default_bus_file() -> str:
    """Return the shipped bus description (share/scara_cia402/config/canopen_bus.yaml)."""
    return _shared_config('canopen_bus.yaml')


# An EDS/DCF larger than this is refused before it is parsed (a vendor's are 20-500 kB; a 50 MB
# file kept python-canopen's parser busy for minutes).
MAX_OD_FILE_BYTES = 4 << 20

# The objects the backend reads or writes on every drive (CiA 301 / CiA 402).
REQUIRED_OBJECTS = {
    0x1000: 'device type',
    0x1017: 'producer heartbeat time',
    0x1018: 'identity',
    0x1400: 'RPDO1 communication',
    0x1600: 'RPDO1 mapping',
    0x1800: 'TPDO1 communication',
    0x1801: 'TPDO2 communication',
    0x1A00: 'TPDO1 mapping',
    0x1A01: 'TPDO2 mapping',
    0x6040: 'controlword',
    0x6041: 'statusword',
    0x605A: 'quick stop option code',
    0x6060: 'modes of operation',
    0x6061: 'modes of operation display',
    0x6064: 'position actual value',
    0x606C: 'velocity actual value',
    0x6071: 'target torque',
    0x6072: 'max torque',
    0x6076: 'motor rated torque',
    0x6077: 'torque actual value',
    0x6502: 'supported drive modes',
}
# The objects that make a drive stop when its master dies: without them a drive keeps its last
# torque after the bridge is gone (accepted only with allow_unwatched_drives).
MASTER_WATCH_OBJECTS = {
    0x1016: 'consumer heartbeat time',
    0x6007: 'abort connection option code',
}


class BusError(ValueError):
    """The bus description or a drive's EDS/DCF cannot be used; the message names the key."""


@dataclass(frozen=True)
class DriveDescription:
    joint: int  # 1 or 2
    node_id: int
    eds: str  # path of the EDS or DCF
    heartbeat_time: float  # s
    heartbeat_timeout: float  # s
    master_timeout: float  # s
    abort_connection_option: int
    quick_stop_option: int
    quick_stop_timeout: float  # s
    counts_per_rev: int | None = None  # None: the bridge's parameters
    sign: int | None = None
    offset: float | None = None
    vendor_id: int | None = None  # None: not checked
    product_code: int | None = None
    sdo: tuple[tuple[int, int, int], ...] = ()


@dataclass(frozen=True)
class BusDescription:
    interface: str
    channel: str
    bitrate: int
    port: int
    master_node_id: int
    master_heartbeat_time: float  # s
    drives: tuple[DriveDescription, ...] = field(default_factory=tuple)
    source: str = ''

    @property
    def node_ids(self) -> tuple[int, ...]:
        return tuple(d.node_id for d in self.drives)


_BUS_KEYS = {'interface': str, 'channel': str, 'bitrate': int, 'port': int}
_MASTER_KEYS = {'node_id': int, 'heartbeat_time': float}
_DRIVE_KEYS = {
    'joint': int,
    'node_id': int,
    'eds': str,
    'heartbeat_time': float,
    'heartbeat_timeout': float,
    'master_timeout': float,
    'abort_connection_option': int,
    'quick_stop_option': int,
    'quick_stop_timeout': float,
    'identity': dict,
    'scale': dict,
    'sdo': list,
}
_RANGES = {
    'bitrate': (10_000, 1_000_000),
    'port': (0, 65535),
    'node_id': (1, 127),
    'heartbeat_time': (0.001, 10.0),
    'heartbeat_timeout': (0.002, 60.0),
    'master_timeout': (0.002, 60.0),
    'abort_connection_option': (1, 3),  # 0 (no action) would leave a drive on after its master
    'quick_stop_option': (1, 8),  # 0 (coast) is not a controlled stop
    'quick_stop_timeout': (0.01, 60.0),
    'joint': (1, 2),
    'counts_per_rev': (1, 1 << 31),
    'sign': (-1, 1),
    'offset': (-10.0, 10.0),
    'vendor_id': (0, 0xFFFFFFFF),
    'product_code': (0, 0xFFFFFFFF),
}


def _value(where: str, key: str, value: Any, kind: type) -> Any:
    if kind in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BusError(f'{where}.{key}: expected a number, got {_short(value)}')
        if kind is int and float(value) != int(value):
            raise BusError(f'{where}.{key}: expected a whole number, got {value}')
        value = int(value) if kind is int else float(value)
        if not math.isfinite(value):
            raise BusError(f'{where}.{key}: must be finite')
        lo, hi = _RANGES.get(key, (-math.inf, math.inf))
        if not lo <= value <= hi:
            raise BusError(f'{where}.{key}: {value} is outside [{lo}, {hi}]')
        return value
    if not isinstance(value, kind):
        raise BusError(f'{where}.{key}: expected a {kind.__name__}, got {_short(value)}')
    return value


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def _section(tree: Mapping, key: str, keys: Mapping[str, type], where: str) -> dict:
    body = tree.get(key, {})
    if not isinstance(body, Mapping):
        raise BusError(f'{where}{key}: expected a mapping')
    unknown = sorted(str(k) for k in body if k not in keys)
    if unknown:
        raise BusError(f'{where}{key}: unknown key {unknown[0]!r} (known: {", ".join(keys)})')
    return {k: _value(f'{where}{key}', k, v, keys[k]) for k, v in body.items()}


DEFAULTS = {
    'heartbeat_time': 0.02,
    'heartbeat_timeout': 0.2,
    'master_timeout': 0.2,
    'abort_connection_option': 3,
    'quick_stop_option': 2,
    'quick_stop_timeout': 1.0,
}


def load_bus(path: str | Path) -> BusDescription:
    """Read and check a bus description (BusError naming the file and the key)."""
    path = Path(path)
    try:
        tree = read_yaml_file(path, 'bus_file')
    except ParameterError as exc:
        raise BusError(str(exc)) from None
    try:
        return _parse(tree, path)
    except BusError as exc:
        raise BusError(f'{path}: {exc}') from None


def _parse(tree: Any, path: Path) -> BusDescription:
    if not isinstance(tree, Mapping):
        raise BusError('expected a mapping with bus, master, defaults and drives')
    unknown = sorted(str(k) for k in tree if k not in ('bus', 'master', 'defaults', 'drives'))
    if unknown:
        raise BusError(f'unknown key {unknown[0]!r} (known: bus, master, defaults, drives)')
    bus = {'interface': 'socketcan', 'channel': 'can0', 'bitrate': 1_000_000, 'port': 0}
    bus.update(_section(tree, 'bus', _BUS_KEYS, ''))
    master = {'node_id': 127, 'heartbeat_time': 0.02}
    master.update(_section(tree, 'master', _MASTER_KEYS, ''))
    defaults = {**DEFAULTS, **_section(tree, 'defaults', _DRIVE_KEYS, '')}
    entries = tree.get('drives')
    if not isinstance(entries, list) or len(entries) != 2:
        raise BusError('drives: expected a list of two drives (joint 1 and joint 2)')
    drives = []
    for k, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise BusError(f'drives[{k}]: expected a mapping')
        values = {**defaults, **_section({'d': entry}, 'd', _DRIVE_KEYS, f'drives[{k}].')}
        drives.append(_drive(values, f'drives[{k}]', path.parent))
    drives.sort(key=lambda d: d.joint)
    if [d.joint for d in drives] != [1, 2]:
        raise BusError('drives: one drive for joint 1 and one for joint 2')
    ids = [d.node_id for d in drives] + [master['node_id']]
    if len(set(ids)) != len(ids):
        raise BusError(f'drives and master: node ids must differ, got {ids}')
    return BusDescription(
        bus['interface'],
        bus['channel'],
        bus['bitrate'],
        bus['port'],
        master['node_id'],
        master['heartbeat_time'],
        tuple(drives),
        str(path),
    )


def _drive(v: dict, where: str, folder: Path) -> DriveDescription:
    for key in ('joint', 'node_id'):
        if key not in v:
            raise BusError(f'{where}.{key}: missing')
    eds = v.get('eds', '')
    if eds and not Path(eds).is_absolute():
        eds = str(folder / eds)
    identity = _subsection(
        v.get('identity', {}), f'{where}.identity', ('vendor_id', 'product_code')
    )
    scale = _subsection(
        v.get('scale', {}),
        f'{where}.scale',
        ('counts_per_rev', 'sign', 'offset'),
        floats={'offset'},
    )
    if scale.get('sign', 1) not in (-1, 1):
        raise BusError(f'{where}.scale.sign: +1 or -1')
    sdo = []
    for n, item in enumerate(v.get('sdo', [])):
        if not (isinstance(item, list) and len(item) == 3):
            raise BusError(f'{where}.sdo[{n}]: expected [index, sub-index, value]')
        index, sub, value = (
            _value(f'{where}.sdo[{n}]', name, x, int)
            for name, x in zip(('index', 'sub-index', 'value'), item)
        )
        if not (0x1000 <= index <= 0xFFFF and 0 <= sub <= 0xFF):
            raise BusError(f'{where}.sdo[{n}]: index {index:#06x} / sub-index {sub} out of range')
        sdo.append((index, sub, value))
    return DriveDescription(
        joint=v['joint'],
        node_id=v['node_id'],
        eds=eds,
        heartbeat_time=v['heartbeat_time'],
        heartbeat_timeout=v['heartbeat_timeout'],
        master_timeout=v['master_timeout'],
        abort_connection_option=v['abort_connection_option'],
        quick_stop_option=v['quick_stop_option'],
        quick_stop_timeout=v['quick_stop_timeout'],
        counts_per_rev=scale.get('counts_per_rev'),
        sign=scale.get('sign'),
        offset=scale.get('offset'),
        vendor_id=identity.get('vendor_id'),
        product_code=identity.get('product_code'),
        sdo=tuple(sdo),
    )


def _subsection(body: Any, where: str, keys: Sequence[str], floats=()) -> dict:
    if not isinstance(body, Mapping):
        raise BusError(f'{where}: expected a mapping')
    unknown = sorted(str(k) for k in body if k not in keys)
    if unknown:
        raise BusError(f'{where}: unknown key {unknown[0]!r} (known: {", ".join(keys)})')
    return {k: _value(where, k, x, float if k in floats else int) for k, x in body.items()}


def apply_overrides(bus: BusDescription, p: Mapping[str, Any], default_eds: str) -> BusDescription:
    """
    Return the bus with the bridge's CANopen parameters that are set (non-empty, non-zero).

    ``can_interface``, ``can_channel``, ``bitrate``, ``can_port``, ``node_ids``, ``eds_files``,
    ``heartbeat_time``, ``heartbeat_timeout`` (``node_ids`` [0, 0] is not set); a drive without
    an EDS gets ``default_eds``.
    """
    top = {}
    for param, key in (
        ('can_interface', 'interface'),
        ('can_channel', 'channel'),
        ('bitrate', 'bitrate'),
        ('can_port', 'port'),
    ):
        if p.get(param):
            top[key] = p[param]
    ids = [int(i) for i in p.get('node_ids') or []]
    ids = ids if any(ids) else []  # [0, 0]: the file's
    files = list(p.get('eds_files') or [])
    if ids and len(ids) != 2:
        raise BusError(f"parameter 'node_ids': two node ids (joint 1, joint 2), got {ids}")
    if files and len(files) != 2:
        raise BusError("parameter 'eds_files': two files (joint 1, joint 2)")
    drives = []
    for j, d in enumerate(bus.drives):
        changes: dict[str, Any] = {}
        if ids:
            changes['node_id'] = int(ids[j])
        if files and files[j]:
            changes['eds'] = files[j]
        for key in ('heartbeat_time', 'heartbeat_timeout'):
            if p.get(key):
                changes[key] = float(p[key])
        d = replace(d, **changes)
        if not d.eds:
            d = replace(d, eds=default_eds)
        drives.append(d)
    out = replace(bus, drives=tuple(drives), **top)
    all_ids = list(out.node_ids) + [out.master_node_id]
    if len(set(all_ids)) != len(all_ids):
        raise BusError(f'node ids must differ (drives and master), got {all_ids}')
    return out


def load_object_dictionary(path: str, node_id: int, *, allow_unwatched: bool = False):
    """
    Return (the object dictionary of an EDS/DCF, a warning), checked within bounds.

    BusError (one line) when the file is not a regular file, is larger than
    :data:`MAX_OD_FILE_BYTES`, does not parse, or lacks one of :data:`REQUIRED_OBJECTS`; the
    objects of :data:`MASTER_WATCH_OBJECTS` missing is an error unless ``allow_unwatched`` (then
    the warning names them).
    """
    import canopen

    where = f'drive {node_id}: {path}'
    try:
        st = Path(path).stat()
    except OSError as exc:
        raise BusError(f'{where}: {exc.strerror}') from None
    if not stat.S_ISREG(st.st_mode):
        raise BusError(f'{where} is not a regular file')
    if st.st_size > MAX_OD_FILE_BYTES:
        raise BusError(f'{where} is larger than {MAX_OD_FILE_BYTES >> 20} MiB: not an EDS/DCF')
    try:
        od = canopen.import_od(path, node_id)
    except Exception as exc:  # noqa: BLE001 - configparser and python-canopen raise many kinds
        why = f'{type(exc).__name__}: {_cut(exc)}'
        raise BusError(f'{where} is not a valid EDS/DCF: {why}') from None
    missing = [f'{i:#06x} {name}' for i, name in REQUIRED_OBJECTS.items() if i not in od]
    if missing:
        raise BusError(f'{where} lacks {", ".join(missing)}')
    unwatched = [f'{i:#06x} {name}' for i, name in MASTER_WATCH_OBJECTS.items() if i not in od]
    warning = ''
    if unwatched:
        warning = (
            f'{where} has no {" and no ".join(unwatched)}: this drive cannot notice that the '
            'bridge died and would keep its last torque'
        )
        if not allow_unwatched:
            raise BusError(warning + ' (set allow_unwatched_drives to accept that)')
    return od, warning


def _cut(exc: Exception) -> str:
    text = ' '.join(str(exc).split())
    return text if len(text) <= 120 else text[:117] + '...'
