"""
The ``ros2`` verbs the project's docs use, on rclpy, for installs without ros2cli.

    scripts/ros2 node list | info NODE
    scripts/ros2 topic list [-t] | echo TOPIC [TYPE] [--once] [--times N] | hz TOPIC | info TOPIC
    scripts/ros2 service list [-t] | call SERVICE TYPE [VALUES]
    scripts/ros2 param list [NODE] | get NODE NAME | set NODE NAME VALUE | describe NODE NAME

``scripts/ros2`` runs the real ``ros2`` where it exists (an apt install of ROS 2); the wheels from
PyPI ship no ros2cli, and then this module answers, with ros2cli's argument shapes, output and
exit codes (0 success, 1 the graph said no: an unknown node, topic or service, a refused parameter;
2 bad arguments).  Values (a service request, a parameter) are YAML, as ros2cli takes them.
Without ros2cli's daemon each command discovers the graph itself.  The list verbs (``node list``,
``topic list``, ``service list``, ``param list``) wait until the graph is complete: a node that
was running before the command started is discovered at its participant's next announcement at
the latest (``ANNOUNCE_PERIOD``), so they list after that period and a margin, once every
discovered participant's nodes are named and nothing new has come for ``QUIET`` s (about 4 s in
all; ``--spin-time S`` lists after S s instead).  The other verbs return as soon as what they
name is found, and say it does not exist after ``DISCOVERY_WAIT`` s.
Verbs it does not have (``bag``, ``launch``, ``run``, ``interface``, ``action``, ``doctor``...)
end with a message that says so, and what to use instead, exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time
from typing import Any

import yaml

__all__ = ['main', 'message_to_dict', 'set_message_fields', 'interface_class']

VERBS = {
    'node': ('list', 'info'),
    'topic': ('list', 'echo', 'hz', 'info'),
    'service': ('list', 'call'),
    'param': ('list', 'get', 'set', 'describe'),
}
INSTEAD = {
    'run': 'scripts/ros2run PACKAGE EXECUTABLE',
    'bag': 'scripts/record -o BAG and scripts/play BAG',
    'launch': 'scripts/experiment or scripts/demo (they start every node)',
}


class CliError(Exception):
    """What ros2cli would print before exiting with ``code``."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


# ---- messages <-> plain data (what rosidl_runtime_py does; it is not on PyPI) ---------------


def interface_class(type_name: str, kind: str = 'msg'):
    """'pkg/msg/Type' (or 'pkg/Type') -> the Python class; CliError when it does not exist."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    if len(parts) != 3 or not all(parts):
        raise CliError(f"The passed {kind} type '{type_name}' is invalid", 1)
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise CliError(f"The passed {kind} type '{type_name}' is invalid", 1) from None


def message_to_dict(msg) -> Any:
    """Return a message as plain data (dicts, lists, numbers, strings), fields in order."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {
            name: message_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()
        }
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ('ndarray', 'array'):
        return [message_to_dict(v) for v in msg]
    if isinstance(msg, bytes):
        return list(msg)
    if hasattr(msg, 'item'):  # a numpy scalar
        return msg.item()
    return msg


_FLOATS = ('float', 'double')
_INTS = ('int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64', 'octet', 'char')


def _convert(field_type: str, value):
    base = field_type.split('<', 1)[-1].rstrip('>').split('[')[0]
    is_sequence = field_type.startswith('sequence') or field_type.endswith(']')
    if is_sequence:
        if not isinstance(value, list):
            raise CliError(f'a list is needed for a field of type {field_type}, got {value!r}', 1)
        return [_convert(base, v) for v in value]
    if base in _FLOATS:
        return float(value)
    if base in _INTS:
        return int(value)
    if base == 'boolean':
        if not isinstance(value, bool):
            raise CliError(f'true or false is needed for a boolean field, got {value!r}', 1)
        return value
    if base in ('string', 'wstring') or base.startswith('string'):
        return str(value)
    return value


def set_message_fields(msg, values) -> None:
    """Fill ``msg`` from a mapping (YAML), nested messages included; CliError naming a bad key."""
    if values is None:
        return
    if not isinstance(values, dict):
        raise CliError(f'the values must be a YAML mapping of fields, got {values!r}', 1)
    fields = msg.get_fields_and_field_types()
    for key, value in values.items():
        if key not in fields:
            raise CliError(
                f"'{type(msg).__name__}' has no field '{key}' (fields: {', '.join(fields)})", 1
            )
        current = getattr(msg, key)
        if hasattr(current, 'get_fields_and_field_types'):
            set_message_fields(current, value)
            continue
        field_type = fields[key]
        if '/' in field_type and (field_type.startswith('sequence') or field_type.endswith(']')):
            item_type = field_type.split('<', 1)[-1].rstrip('>').split('[')[0]
            cls = interface_class(item_type)
            items = []
            for v in value:
                item = cls()
                set_message_fields(item, v)
                items.append(item)
            setattr(msg, key, items)
            continue
        try:
            setattr(msg, key, _convert(field_type, value))
        except (TypeError, ValueError, AssertionError) as exc:
            raise CliError(f"field '{key}' ({field_type}): {exc or value!r}", 1) from None


def _yaml(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=1000).rstrip()


def _values(text: str | None):
    if not text:
        return {}
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CliError(f'the values are not YAML: {exc}', 1) from None


# ---- the graph ------------------------------------------------------------------------------


ANNOUNCE_PERIOD = 3.0
"""
s: Fast DDS's default participant announcement period (``leaseDuration_announcementperiod``).

A participant that is already running answers a new one's announcement at once, or else is seen
at its own next periodic announcement.  Measured here (a sim and a controller running, a fresh
participant 40 times): first sight 0.02-3.07 s after ``rclpy.init``, none later.
"""
MARGIN = 1.0  # s beyond the announcement period: a loaded host's timers run late
QUIET = 0.5  # s without a change before a list is printed
UNNAMED = '_NODE_NAME_UNKNOWN_'  # rmw's name for the node of an endpoint not yet named


class Graph:
    """A node of this command's own; ``spin_time`` (s) of discovery first when given."""

    def __init__(self, spin_time: float | None) -> None:
        import rclpy

        self.started = time.monotonic()  # the participant's start: the period counts from it
        self.spin_time = spin_time
        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node(f'_ros2cli_{int(time.time() * 1000) % 10**8}')
        self.executor = rclpy.executors.SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spin(1.0 if spin_time is None else spin_time)

    def complete(self, wait: float = ANNOUNCE_PERIOD + MARGIN + 5.0) -> None:
        """
        Spin until the graph is complete, or ``wait`` s after the start (then say so on stderr).

        Complete: ``ANNOUNCE_PERIOD + MARGIN`` s since the start (``spin_time`` when given), no
        discovered endpoint of a participant whose nodes are not named yet, and ``QUIET`` s
        without a change.
        """
        floor = self.started + (
            ANNOUNCE_PERIOD + MARGIN if self.spin_time is None else self.spin_time
        )
        end = self.started + max(wait, floor - self.started)
        state, since = self._state(), time.monotonic()
        while self.rclpy.ok():
            now = time.monotonic()
            if now >= floor and not state[1] and now - since >= QUIET:
                return
            if now >= end:
                break
            self.spin(0.05)
            if (new := self._state()) != state:
                state, since = new, time.monotonic()
        if state[1]:
            print(
                f'scripts/ros2: {state[1]} endpoint(s) of participants whose nodes were not named '
                f'after {end - self.started:.1f} s of discovery; the list may be incomplete',
                file=sys.stderr,
            )

    def _state(self) -> tuple[tuple, int]:
        """Return the nodes, topics and services seen, and how many endpoints have no node name."""
        topics = self.topics()
        unnamed = sum(
            info.node_name == UNNAMED
            for topic in topics
            for info in (
                self.node.get_publishers_info_by_topic(topic)
                + self.node.get_subscriptions_info_by_topic(topic)
            )
        )
        seen = (tuple(self.nodes()), tuple(sorted(topics)), tuple(sorted(self.services())))
        return seen, unnamed

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.rclpy.ok():
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, future, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end and self.rclpy.ok():
            self.executor.spin_once(timeout_sec=0.05)
        return future.done()

    def nodes(self) -> list[str]:
        own = self.node.get_name()
        return sorted(
            f'{ns.rstrip("/")}/{name}'
            for name, ns in self.node.get_node_names_and_namespaces()
            if name != own
        )

    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def services(self) -> dict[str, list[str]]:
        return dict(self.node.get_service_names_and_types())

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def _node_name(name: str) -> str:
    return name if name.startswith('/') else f'/{name}'


# s a verb keeps discovering before it says what it names does not exist: the last announcement
# of a running participant, and a second for its names
DISCOVERY_WAIT = ANNOUNCE_PERIOD + MARGIN + 1.0


def _discovered(graph: Graph, lookup, wait: float = DISCOVERY_WAIT):
    """Return ``lookup()`` once it is not empty, spinning discovery up to ``wait`` s."""
    end = time.monotonic() + wait
    found = lookup()
    while not found and time.monotonic() < end and graph.rclpy.ok():
        graph.spin(0.1)
        found = lookup()
    return found


def _topic_type(graph: Graph, topic: str, given: str | None) -> str:
    if given:
        return given
    types = _discovered(graph, lambda: graph.topics().get(topic))
    if not types:
        raise CliError(f'Could not determine the type for the passed topic {topic}', 1)
    return types[0]


# ---- verbs ----------------------------------------------------------------------------------


def node_list(graph: Graph, o) -> int:
    graph.complete()
    for name in graph.nodes():
        print(name)
    return 0


def node_info(graph: Graph, o) -> int:
    """ros2cli's ``node info`` layout: subscribers, publishers, service servers, clients."""
    full = _node_name(o.node_name)
    if full not in _discovered(graph, lambda: [n for n in graph.nodes() if n == full]):
        raise CliError(f'Unable to find node {o.node_name!r}', 1)
    ns, _, name = full.rpartition('/')
    ns = ns or '/'
    node = graph.node
    sections = (
        ('Subscribers', node.get_subscriber_names_and_types_by_node(name, ns)),
        ('Publishers', node.get_publisher_names_and_types_by_node(name, ns)),
        ('Service Servers', node.get_service_names_and_types_by_node(name, ns)),
        ('Service Clients', node.get_client_names_and_types_by_node(name, ns)),
    )
    print(full)
    for title, entries in sections:
        print(f'  {title}:')
        for topic, types in sorted(entries):
            print(f'    {topic}: {", ".join(types)}')
    return 0


def topic_list(graph: Graph, o) -> int:
    graph.complete()
    for topic, types in sorted(graph.topics().items()):
        print(f'{topic} [{", ".join(types)}]' if o.show_types else topic)
    return 0


def topic_info(graph: Graph, o) -> int:
    topic = _node_name(o.topic)
    types = _discovered(graph, lambda: graph.topics().get(topic))
    if not types:
        raise CliError(f"Unknown topic '{topic}'", 1)
    print(f'Type: {", ".join(types)}')
    print(f'Publisher count: {graph.node.count_publishers(topic)}')
    print(f'Subscription count: {graph.node.count_subscribers(topic)}')
    return 0


def _subscribe(graph: Graph, topic: str, type_name: str, callback):
    from rclpy.qos import qos_profile_sensor_data, QoSProfile

    cls = interface_class(type_name)
    infos = graph.node.get_publishers_info_by_topic(topic)
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    reliable = infos and all(
        i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos
    )
    latched = infos and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
    )
    qos = QoSProfile(depth=10) if reliable else qos_profile_sensor_data
    if latched:
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return graph.node.create_subscription(cls, topic, callback, qos)


def topic_echo(graph: Graph, o) -> int:
    topic = _node_name(o.topic)
    type_name = _topic_type(graph, topic, o.message_type)
    wanted = 1 if o.once else o.times
    seen = [0]

    def show(msg) -> None:
        if wanted and seen[0] >= wanted:
            return
        seen[0] += 1
        print(_yaml(message_to_dict(msg)))
        print('---', flush=True)

    _subscribe(graph, topic, type_name, show)
    end = time.monotonic() + (o.timeout if o.timeout else math.inf)
    while graph.rclpy.ok() and (not wanted or seen[0] < wanted) and time.monotonic() < end:
        graph.spin(0.05)
    if wanted and seen[0] < wanted:
        raise CliError(f'{topic}: {seen[0]} of {wanted} messages within {o.timeout:g} s', 1)
    return 0


def topic_hz(graph: Graph, o) -> int:
    topic = _node_name(o.topic)
    type_name = _topic_type(graph, topic, None)
    stamps: list[float] = []
    _subscribe(graph, topic, type_name, lambda _msg: stamps.append(time.monotonic()))
    end = time.monotonic() + (o.duration if o.duration else math.inf)
    shown = 0
    while graph.rclpy.ok() and time.monotonic() < end:
        graph.spin(1.0)
        window = stamps[-o.window :]  # noqa: E203 - ruff's slice spacing
        if len(window) < 2 or len(stamps) == shown:
            continue
        shown = len(stamps)
        periods = [b - a for a, b in zip(window, window[1:])]
        mean = sum(periods) / len(periods)
        std = math.sqrt(sum((p - mean) ** 2 for p in periods) / len(periods))
        print(f'average rate: {1.0 / mean:.3f}')
        print(
            f'\tmin: {min(periods):.3f}s max: {max(periods):.3f}s std dev: {std:.5f}s '
            f'window: {len(window)}',
            flush=True,
        )
    if o.duration and shown == 0:
        raise CliError(f'no messages on {topic} within {o.duration:g} s', 1)
    return 0


def service_list(graph: Graph, o) -> int:
    graph.complete()
    own = f'/{graph.node.get_name()}/'
    for name, types in sorted(graph.services().items()):
        if name.startswith(own):
            continue
        print(f'{name} [{", ".join(types)}]' if o.show_types else name)
    return 0


def _call(graph: Graph, service: str, cls, request, timeout: float):
    client = graph.node.create_client(cls, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise CliError(f'waiting for service {service} to become available... timed out', 1)
        future = client.call_async(request)
        if not graph.spin_until(future, timeout):
            raise CliError(f'{service}: no response within {timeout:g} s', 1)
        return future.result()
    finally:
        graph.node.destroy_client(client)


def service_call(graph: Graph, o) -> int:
    service = _node_name(o.service_name)
    cls = interface_class(o.service_type, 'srv')
    request = cls.Request()
    set_message_fields(request, _values(o.values))
    print(f'requester: making request: {request!r}')
    response = _call(graph, service, cls, request, o.timeout)
    print(f'\nresponse:\n{response!r}')
    return 0


def _param_service(graph: Graph, node: str, which: str, timeout: float, **fields):
    from rcl_interfaces import srv

    cls = {
        'list': srv.ListParameters,
        'get': srv.GetParameters,
        'set': srv.SetParameters,
        'describe': srv.DescribeParameters,
    }[which]
    node = _node_name(node)
    request = cls.Request()
    for key, value in fields.items():
        setattr(request, key, value)
    name = {
        'list': 'list_parameters',
        'get': 'get_parameters',
        'set': 'set_parameters',
        'describe': 'describe_parameters',
    }[which]
    try:
        return _call(graph, f'{node}/{name}', cls, request, timeout)
    except CliError as exc:
        if 'to become available' in str(exc):  # discovery found no such node in ``timeout``
            raise CliError('Node not found', 1) from None
        raise


_TYPES = {
    1: 'boolean',
    2: 'integer',
    3: 'double',
    4: 'string',
    5: 'byte array',
    6: 'boolean array',
    7: 'integer array',
    8: 'double array',
    9: 'string array',
}


def _value_of(value):
    field = {
        1: 'bool_value',
        2: 'integer_value',
        3: 'double_value',
        4: 'string_value',
        5: 'byte_array_value',
        6: 'bool_array_value',
        7: 'integer_array_value',
        8: 'double_array_value',
        9: 'string_array_value',
    }.get(value.type)
    return None if field is None else message_to_dict(getattr(value, field))


def param_list(graph: Graph, o) -> int:
    if not o.node_name:
        graph.complete()
    nodes = [_node_name(o.node_name)] if o.node_name else graph.nodes()
    for node in nodes:
        try:
            result = _param_service(graph, node, 'list', o.timeout).result
        except CliError:
            if o.node_name:
                raise
            continue
        print(f'{node}:')
        for name in sorted(result.names):
            print(f'  {name}')
    return 0


def param_get(graph: Graph, o) -> int:
    values = _param_service(graph, o.node_name, 'get', o.timeout, names=[o.parameter_name]).values
    if not values or values[0].type == 0:
        raise CliError('Parameter not set', 1)
    value = values[0]
    label = {1: 'Boolean', 2: 'Integer', 3: 'Double', 4: 'String'}.get(value.type)
    if label:
        print(f'{label} value is: {_value_of(value)}')
    else:
        print(f'{_TYPES[value.type].capitalize()} value is: {_value_of(value)}')
    return 0


def _parameter_value(text: str):
    from rcl_interfaces.msg import ParameterType, ParameterValue

    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError:
        v = text
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, list) and v and all(isinstance(x, bool) for x in v):
        pv.type, pv.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, v
    elif isinstance(v, list) and v and all(isinstance(x, int) for x in v):
        pv.type, pv.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, v
    elif isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v):
        pv.type = ParameterType.PARAMETER_DOUBLE_ARRAY
        pv.double_array_value = [float(x) for x in v]
    elif isinstance(v, list) and all(isinstance(x, str) for x in v):
        pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, v
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, str(text)
    return pv


def param_set(graph: Graph, o) -> int:
    from rcl_interfaces.msg import Parameter

    parameter = Parameter(name=o.parameter_name, value=_parameter_value(o.value))
    results = _param_service(graph, o.node_name, 'set', o.timeout, parameters=[parameter]).results
    if results and results[0].successful:
        print('Set parameter successful')
        return 0
    reason = results[0].reason if results else 'no answer'
    print(f'Setting parameter failed: {reason}')
    return 1


def param_describe(graph: Graph, o) -> int:
    descriptors = _param_service(
        graph, o.node_name, 'describe', o.timeout, names=[o.parameter_name]
    ).descriptors
    if not descriptors or descriptors[0].type == 0:
        raise CliError('Parameter not set', 1)
    d = descriptors[0]
    print(f'Parameter name: {d.name}')
    print(f'  Type: {_TYPES.get(d.type, d.type)}')
    if d.description:
        print(f'  Description: {d.description}')
    lines = []
    if d.read_only:
        lines.append('    Read only: true')
    for r in d.floating_point_range:
        lines += [f'    Min value: {r.from_value}', f'    Max value: {r.to_value}']
    for r in d.integer_range:
        lines += [f'    Min value: {r.from_value}', f'    Max value: {r.to_value}']
    if d.additional_constraints:
        lines.append(f'    {d.additional_constraints}')
    if lines:
        print('  Constraints:')
        print('\n'.join(lines))
    return 0


# ---- command line -----------------------------------------------------------------------------


def _seconds(text: str) -> float:
    value = float(text)
    if not math.isfinite(value) or not 0.0 <= value <= 3600.0:
        raise argparse.ArgumentTypeError(f'a time in [0, 3600] s is needed, got {text}')
    return value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='scripts/ros2',
        description='The ros2 verbs the vsfuzzy docs use, for installs without ros2cli.',
        epilog='Provided: ' + '; '.join(f'{v} ' + ' | '.join(s) for v, s in VERBS.items()) + '.',
    )
    p.add_argument(
        '--spin-time',
        type=_seconds,
        default=None,
        help='seconds of discovery before a list is printed (default: until the graph is '
        f'complete, about {ANNOUNCE_PERIOD + MARGIN:.0f} s) and before other verbs look (1 s)',
    )
    verbs = p.add_subparsers(dest='command', metavar='COMMAND')
    verbs.required = True

    def add(verb, name, func, help_text):
        sub = subs[verb].add_parser(name, help=help_text)
        sub.set_defaults(func=func)
        sub.add_argument('--spin-time', type=_seconds, default=argparse.SUPPRESS)
        return sub

    subs = {}
    for verb, helptext in (
        ('node', 'nodes of the graph'),
        ('topic', 'topics: list, echo, hz, info'),
        ('service', 'services: list, call'),
        ('param', 'parameters: list, get, set, describe'),
    ):
        v = verbs.add_parser(verb, help=helptext)
        subs[verb] = v.add_subparsers(dest='verb', metavar='VERB')
        subs[verb].required = True
    add('node', 'list', node_list, 'the nodes')
    add('node', 'info', node_info, "a node's topics and services").add_argument('node_name')
    for verb, func in (('topic', topic_list), ('service', service_list)):
        sub = add(verb, 'list', func, f'the {verb}s')
        sub.add_argument('-t', '--show-types', action='store_true', help='with their types')
    sub = add('topic', 'echo', topic_echo, "a topic's messages, as YAML")
    sub.add_argument('topic')
    sub.add_argument('message_type', nargs='?', help='e.g. sensor_msgs/msg/JointState')
    sub.add_argument('--once', action='store_true', help='one message, then exit')
    sub.add_argument('--times', type=int, default=0, metavar='N', help='N messages, then exit')
    sub.add_argument(
        '--timeout',
        type=float,
        default=0.0,
        metavar='S',
        help='with --once / --times: give up after S s (exit 1)',
    )
    sub = add('topic', 'hz', topic_hz, "a topic's rate")
    sub.add_argument('topic')
    sub.add_argument('-w', '--window', type=int, default=10000, help='messages to average over')
    sub.add_argument(
        '--duration', type=float, default=0.0, metavar='S', help='stop after S s (default: Ctrl-C)'
    )
    sub = add('topic', 'info', topic_info, "a topic's type and endpoints")
    sub.add_argument('topic')
    sub = add('service', 'call', service_call, 'call a service')
    sub.add_argument('service_name')
    sub.add_argument('service_type', help='e.g. std_srvs/srv/SetBool')
    sub.add_argument('values', nargs='?', help="the request in YAML, e.g. '{data: true}'")
    sub.add_argument('--timeout', type=float, default=10.0, help='seconds (default 10)')
    sub = add('param', 'list', param_list, "nodes' parameters")
    sub.add_argument('node_name', nargs='?')
    sub.add_argument('--timeout', type=float, default=5.0)
    for name, func in (('get', param_get), ('describe', param_describe)):
        sub = add('param', name, func, f'{name} a parameter')
        sub.add_argument('node_name')
        sub.add_argument('parameter_name')
        sub.add_argument('--timeout', type=float, default=5.0)
    sub = add('param', 'set', param_set, 'set a parameter (YAML value)')
    sub.add_argument('node_name')
    sub.add_argument('parameter_name')
    sub.add_argument('value')
    sub.add_argument('--timeout', type=float, default=5.0)
    return p


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    if (
        argv
        and argv[0] in INSTEAD
        or (argv and not argv[0].startswith('-') and argv[0] not in VERBS)
    ):
        verb = argv[0]
        hint = f'; use {INSTEAD[verb]}' if verb in INSTEAD else ''
        print(
            f"scripts/ros2: '{verb}' is not provided here (ros2cli is not installed; this "
            f'fallback has {", ".join(VERBS)}){hint}',
            file=sys.stderr,
        )
        return 2
    options = parser().parse_args(argv)
    graph = None
    try:
        graph = Graph(options.spin_time)
        return options.func(graph, options)
    except CliError as exc:
        print(exc, file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        return 0
    finally:
        if graph is not None:
            graph.close()


if __name__ == '__main__':
    raise SystemExit(main())
