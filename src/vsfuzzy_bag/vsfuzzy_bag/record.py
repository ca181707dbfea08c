"""
Record topics to a rosbag2 bag (metadata.yaml + .mcap), serialized, as they arrive.

    ros2 run vsfuzzy_experiments record -o bags/run1                 # the experiment's topics
    ros2 run vsfuzzy_experiments record -o bags/run1 --all           # every topic that appears
    ros2 run vsfuzzy_experiments record -o bags/run1 joint_states /clock --compression zstd
    ros2 run vsfuzzy_experiments record -o bags/run1 --ros-args -p allowed_publishers:="['/sim']"

Subscriptions are raw (no deserialisation) with a QoS compatible with the topic's publishers: best
effort when any publisher is best effort, transient local when all of them are (so latched messages
like planned_path are recorded).  Topics that appear later are picked up.  Log times follow the
node's clock, so with ``-p use_sim_time:=true`` they are sim time.  The bag is flushed every
``--flush-interval`` seconds; SIGINT / SIGTERM close it cleanly and print per-topic counts.

A topic has one type: an experiment topic the one of :data:`EXPERIMENT_TOPICS`, any other the first
one seen.  A publisher of another type on it (a stranger) is refused with a warning, never
recorded in place of the real one, and named in the bag's ``metadata.yaml`` (custom data
``vsfuzzy.foreign_publishers``), so ``analyse`` and ``experiment`` report the bag as not clean.
The parameter ``run_description`` (a JSON object: the scenario as run) goes to ``metadata.yaml``
(custom data ``vsfuzzy.run``), where ``analyse`` finds a repeated path's laps and the plant's
truth.
The parameter ``allowed_publishers`` (node names, '/namespace/name'; empty: everyone) lists the
nodes of the recorder's run; a publisher of another node on a recorded topic (an unlisted one) is
named in a warning and in ``metadata.yaml`` (``vsfuzzy.unlisted_publishers``): while only unlisted
publishers publish on a topic their messages are not written, and counted; while a listed one
publishes beside them, the messages cannot be told apart (rclpy's message info carries no publisher
id), so they are written and counted as mixed.  Either way ``analyse`` reports the bag (exit 3).
Chunks carry CRCs and are compressed per ``--compression``.
A full disk ends the recording with one line naming the path and exit code 1; what was written
stays readable.
"""

from __future__ import annotations

import argparse
from contextlib import ExitStack
import importlib
import json
import sys
import threading
import time

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from vsfuzzy_params import check_overrides, ParameterError
from vsfuzzy_ros.node import request_exit, run, StartupError

from .bagio import (
    BagError,
    BagWriter,
    COMPRESSIONS,
    qos_for_bag,
    RUN_DESCRIPTION_KEY,
    SequenceGaps,
)

# Every topic of an experiment (docs/architecture.md) with its type and whether it is latched;
# relative names resolve in the recorder's namespace.  These are subscribed at once, before their
# publishers exist, so the first samples of a lock-step run are not lost to discovery.
EXPERIMENT_TOPICS = {
    'joint_states': ('sensor_msgs/msg/JointState', False),
    'joint_commands': ('sensor_msgs/msg/JointState', False),
    'joint_reference': ('sensor_msgs/msg/JointState', False),
    'joint_reference_acceleration': ('vsfuzzy_msgs/msg/JointAcceleration', False),
    'reference_interval': ('vsfuzzy_msgs/msg/ReferenceInterval', False),
    'cartesian_reference': ('geometry_msgs/msg/PointStamped', False),
    'controller_state': ('vsfuzzy_msgs/msg/ControllerState', False),
    'model_estimates': ('vsfuzzy_msgs/msg/ModelEstimates', False),
    'planned_path': ('nav_msgs/msg/Path', True),
    'planner_status': ('vsfuzzy_msgs/msg/PlannerStatus', True),
    'tool_position': ('geometry_msgs/msg/PointStamped', False),
    'sim/true_joint_states': ('sensor_msgs/msg/JointState', False),
    'disturbance': ('vsfuzzy_msgs/msg/TipDisturbance', False),
    '/clock': ('rosgraph_msgs/msg/Clock', False),
}
DEPTH = 1000
# The chunks' compression unless --compression says otherwise (scripts/bench --only recorder).
DEFAULT_COMPRESSION = 'lz4'


def message_class(type_name: str):
    """'pkg/msg/Type' -> the Python class (what rosidl_runtime_py.get_message does)."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class SubscriptionDrain:
    """
    Takes the recorder's messages, with their message info, on a thread of its own.

    Why not an executor callback: the EventsExecutor (twice the SingleThreadedExecutor's rate here)
    hands a callback no message info, and the publisher's sequence number in it is how a loss is
    seen.  So the subscriptions live on a node no executor spins, and this thread waits on all of
    them in one wait set and drains each ready one (rclpy's take, as the executors do).
    """

    BURST = 32  # messages taken from one subscription before the next one's turn

    def __init__(self, node: Node, lock: threading.RLock) -> None:
        self.node = node
        self.lock = lock
        self.callbacks: dict[object, object] = {}  # subscription -> on_message(data, info)
        self._wake = node.create_guard_condition(lambda: None)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='recorder-drain', daemon=True)
        self.error: BaseException | None = None

    def start(self) -> None:
        self._thread.start()

    def add(self, sub, on_message) -> None:
        with self.lock:
            self.callbacks[sub] = on_message
        self._wake.trigger()

    def remove(self, sub) -> None:
        with self.lock:
            self.callbacks.pop(sub, None)

    def _run(self) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        context = self.node.context
        try:
            while not self._stop.is_set() and context.ok():
                with self.lock:
                    subs = list(self.callbacks.items())
                with ExitStack() as stack:
                    for sub, _ in subs:
                        stack.enter_context(sub.handle)
                    stack.enter_context(self._wake.handle)
                    stack.enter_context(context.handle)
                    ws = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, context.handle)
                    ws.clear_entities()
                    for sub, _ in subs:
                        ws.add_subscription(sub.handle)
                    ws.add_guard_condition(self._wake.handle)
                    ws.wait(200_000_000)
                    ready = set(ws.get_ready_entities('subscription'))
                    # Round robin, a burst at a time: one busy topic must not starve the others
                    # (their histories would overflow while it is drained).
                    pending = [(sub, cb) for sub, cb in subs if sub.handle.pointer in ready]
                    while pending:
                        still = []
                        for sub, on_message in pending:
                            take, kind = sub.handle.take_message, sub.msg_type
                            with self.lock:
                                for _ in range(self.BURST):
                                    taken = take(kind, True)
                                    if taken is None:
                                        break
                                    on_message(taken[0], taken[1])
                                else:
                                    still.append((sub, on_message))
                        pending = still
        except Exception as exc:  # noqa: BLE001 - the node reports it and ends the recording
            if context.ok() and not self._stop.is_set():
                self.error = exc

    def stop(self) -> None:
        self._stop.set()
        try:
            self._wake.trigger()
        except Exception:  # noqa: BLE001 - already destroyed at shutdown
            pass
        self._thread.join(timeout=5.0)


class Recorder(Node):
    def __init__(self, options: argparse.Namespace) -> None:
        super().__init__('recorder')
        self.options = options
        try:
            overrides = getattr(self, '_parameter_overrides', {})
            check_overrides(overrides, ['allowed_publishers', 'run_description'])
            self.allowed = self._allowed_publishers()
            self.run_description = self._run_description()
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        try:
            self.bag = BagWriter(options.output, compression=options.compression)
        except (BagError, OSError) as exc:
            raise StartupError(str(exc)) from exc
        self.wanted = None if options.all else {self.resolve_topic_name(t) for t in options.topics}
        self.subs = {}  # topic -> (subscription or None, reliable, latched)
        self.types: dict[str, str] = {}  # topic -> the one type recorded on it
        # topic -> {'node (type)', ...}: publishers of another type, refused
        self.foreign: dict[str, set[str]] = {}
        self._foreign_gid: dict[tuple[str, bytes], str] = {}
        self.unlisted = UnlistedPublishers()
        self.gaps = SequenceGaps()  # messages lost on the way here, per topic
        self.reception_spans: dict[str, list[int]] = {}  # topic: [first, last] reception [ns]
        self.t0 = time.monotonic()
        self.lock = threading.RLock()  # on_message (lock held) may refresh the graph
        self.sink = Node('recorder_sink', context=self.context)  # subscriptions only; never spun
        self.endpoint_nodes = (self.sink,)  # its matches answer ~/matched_endpoints too
        self.drain = SubscriptionDrain(self.sink, self.lock)
        known = {self.resolve_topic_name(t): v for t, v in EXPERIMENT_TOPICS.items()}
        for topic, (type_name, latched) in known.items():
            if self.wanted is None or topic in self.wanted:
                self.types[topic] = type_name
                self._subscribe(topic, type_name, True, latched)
        self.create_timer(0.1, self._discover)
        self.create_timer(options.flush_interval, self._flush)
        self._discover()
        self.drain.start()
        self.get_logger().info(
            f'recording to {options.output}: '
            + ('every topic' if self.wanted is None else ', '.join(sorted(self.wanted)))
        )

    def _allowed_publishers(self) -> frozenset[str]:
        """Return the nodes whose publishers are recorded ('/ns/name'); empty: every node."""
        desc = ParameterDescriptor(
            name='allowed_publishers',
            type=ParameterType.PARAMETER_STRING_ARRAY,
            read_only=True,
            description='nodes of this run, as /namespace/name: a publisher of any other node on '
            'a recorded topic is refused, counted and named in the bag (empty: every node)',
        )
        value = self.declare_parameter('allowed_publishers', [''], desc).value
        names = [str(n) for n in value or () if str(n)]
        bad = [n for n in names if not n.startswith('/') or n.endswith('/') or ' ' in n]
        if bad:
            raise ParameterError(
                'allowed_publishers', f'{bad[0]!r} is not a node name like /sim or /ns/sim'
            )
        return frozenset(names)

    def _run_description(self) -> str:
        """Return the run's description (JSON object) for metadata.yaml, '' when none."""
        desc = ParameterDescriptor(
            name='run_description',
            type=ParameterType.PARAMETER_STRING,
            read_only=True,
            description='the scenario as run, a JSON object {name, planner, sim, controller}, '
            f"stored in metadata.yaml's custom data {RUN_DESCRIPTION_KEY} (analyse finds the "
            "laps and the plant's truth in it); empty: none",
        )
        value = str(self.declare_parameter('run_description', '', desc).value or '')
        if value:
            try:
                parsed = json.loads(value)
            except ValueError as exc:
                raise ParameterError('run_description', f'not JSON: {exc}') from None
            if not isinstance(parsed, dict):
                raise ParameterError('run_description', 'must be a JSON object')
        return value

    def _flush(self) -> None:
        error = self.drain.error
        if error is None:
            try:
                with self.lock:
                    self.bag.flush()
            except OSError as exc:
                error = self.drain.error = exc
        if error is not None:
            request_exit(self, 1, f'recording failed: {describe_error(error)}')

    def _subscribe(self, topic: str, type_name: str, reliable: bool, latched: bool) -> None:
        old = self.subs.get(topic)
        if old is not None and old[0] is not None:
            self.drain.remove(old[0])
            self.sink.destroy_subscription(old[0])
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        try:
            cls = message_class(type_name)
            self.bag.typestore_has(type_name)
        except (ImportError, AttributeError, BagError, ValueError) as exc:
            self.get_logger().warning(f'cannot record {topic} ({type_name}): {exc}')
            self.subs[topic] = (None, reliable, latched)
            return
        sub = self.sink.create_subscription(cls, topic, lambda _msg: None, qos, raw=True)
        self.drain.add(sub, self._writer_for(topic, type_name, latched))
        self.subs[topic] = (sub, reliable, latched)

    def _discover(self) -> None:
        """Subscribe to new topics; re-subscribe where a publisher needs another QoS to match."""
        for topic, _types in self.get_topic_names_and_types():
            if self.wanted is not None and topic not in self.wanted:
                continue
            if self.wanted is None and topic in ('/rosout', '/parameter_events'):
                continue
            current = self.subs.get(topic)
            if current is not None and current[0] is None:
                continue  # known to be unrecordable
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            type_name = self.types.setdefault(topic, infos[0].topic_type)
            self._note_strangers(topic, type_name, infos)
            infos = [i for i in infos if i.topic_type == type_name]
            if not infos:
                continue  # strangers only: wait for a publisher of the topic's own type
            if self.allowed:
                self._note_unlisted(topic, infos)
            # A best-effort subscription matches every publisher; a reliable one only reliable
            # publishers.  A transient-local subscription only matches transient-local publishers.
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            latched = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
            )
            if current is not None:
                _, sub_reliable, sub_latched = current
                if (sub_reliable and not reliable) or (sub_latched and not latched):
                    self.get_logger().info(
                        f're-subscribing {topic}: a publisher offers '
                        f'{"best effort" if not reliable else "volatile"}'
                    )
                    self._subscribe(
                        topic, type_name, reliable and sub_reliable, latched and sub_latched
                    )
                continue
            self._subscribe(topic, type_name, reliable, latched)
            self.get_logger().info(
                f'recording {topic} [{type_name}]'
                f'{" best effort" if not reliable else ""}{" latched" if latched else ""}'
            )

    def _note_strangers(self, topic: str, type_name: str, infos) -> None:
        """Refuse, count and name the publishers of another type than the topic's."""
        for info in infos:
            if info.topic_type == type_name:
                continue
            node = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
            who = f'{node} ({info.topic_type})'
            # One entry per publisher (its endpoint id): discovery may show it before its node's
            # name is known ('_NODE_NAME_UNKNOWN_'); the name replaces that once it is.
            key = (topic, bytes(info.endpoint_gid))
            known = self._foreign_gid.get(key)
            if known == who or (known is not None and 'UNKNOWN' in who):
                continue
            self._foreign_gid[key] = who
            self.foreign[topic] = {w for (t, _), w in self._foreign_gid.items() if t == topic}
            if known is None:
                self.get_logger().warning(
                    f'refusing a publisher of {info.topic_type} on {topic} (node {node}): this '
                    f'topic records {type_name}; the bag will name it'
                )

    def _note_unlisted(self, topic: str, infos) -> None:
        """Note which publishers on ``topic`` belong to no node of the run (allowed_publishers)."""
        listed, fresh = 0, []
        for info in infos:
            node = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
            # A publisher whose node discovery does not name yet may be the run's: written.
            if info.node_name == '_NODE_NAME_UNKNOWN_' or node in self.allowed:
                listed += 1
            elif self.unlisted.name(topic, f'{node} ({info.topic_type})'):
                fresh.append(node)
        with self.lock:
            self.unlisted.present[topic] = (listed, len(infos) - listed)
        for node in fresh:
            self.get_logger().warning(
                f'refusing a publisher of node {node} on {topic}: not a node of this run '
                f'(allowed_publishers: {", ".join(sorted(self.allowed))}); the bag will name it'
            )

    def _own_type(self, topic: str) -> list:
        """Return the publishers on ``topic`` of the type it records."""
        type_name = self.types.get(topic)
        return [
            i for i in self.get_publishers_info_by_topic(topic) if i.topic_type == type_name
        ]

    def _offered_qos(self, topic: str) -> list:
        """Return the publishers' QoS as rosbag2 records it ('offered_qos_profiles')."""
        out = []
        type_name = self.types.get(topic)
        for info in self.get_publishers_info_by_topic(topic):
            if type_name is not None and info.topic_type != type_name:
                continue
            q = info.qos_profile
            out.append(
                qos_for_bag(
                    q.reliability == ReliabilityPolicy.RELIABLE,
                    q.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                    q.depth,
                )
            )
        return out

    def _writer_for(self, topic: str, type_name: str, latched: bool = False):
        bag = self.bag
        clock = self.get_clock()

        record_seq = self.gaps.record
        now = clock.now
        spans = self.reception_spans
        unlisted = self.unlisted

        def on_message(data: bytes, info) -> None:
            if self.allowed and topic not in unlisted.present:
                self._note_unlisted(topic, self._own_type(topic))  # before discovery's next look
            if topic in unlisted.present and unlisted.present[topic][1]:
                if not unlisted.present[topic][0]:
                    # Unlisted publishers only, as of the last look: look again before refusing
                    # (one of the run's may have appeared since, its node not yet named).
                    self._note_unlisted(topic, self._own_type(topic))
                if not unlisted.admit(topic):
                    return  # only publishers of other runs' (or users') nodes on it: not written
            if topic not in bag.topics:
                # The first message: its publishers are known now, so record their QoS.
                bag.add_topic(topic, type_name, self._offered_qos(topic))
            bag.write(topic, now().nanoseconds, data)
            received = info['received_timestamp']  # ns, system clock (also under sim time)
            span = spans.get(topic)
            if span is None:
                spans[topic] = [received, received]
            else:
                span[1] = received
            # A loss shows as a gap in the publisher's sequence numbers.  Not on a latched topic:
            # its writers keep the last value only (a state, like planner_status), so a value
            # superseded before it reached us is replaced, not lost.
            if not latched and record_seq(topic, info['publication_sequence_number']):
                self.get_logger().warning(
                    f'LOST messages on {topic}: {self.gaps.lost[topic]} so far '
                    f'({self.gaps.total} on all '
                    'topics): the recorder cannot keep up, or the network drops them',
                    throttle_duration_sec=1.0,
                )

        return on_message

    def close(self) -> int:
        """Close the bag; returns 1 when the recording failed (a full disk, ...), else 0."""
        self.drain.stop()
        self.bag.set_custom_data(
            'vsfuzzy.lost_messages', json.dumps(self.gaps.lost, sort_keys=True)
        )
        # First and last wall-clock reception per topic: with the stamps, the run's real-time
        # factor (log times follow the node's clock, sim time in lock-step).
        self.bag.set_custom_data(
            'vsfuzzy.reception_span_ns', json.dumps(self.reception_spans, sort_keys=True)
        )
        self.bag.set_custom_data(
            'vsfuzzy.unlisted_publishers', json.dumps(self.unlisted.as_dict(), sort_keys=True)
        )
        if self.run_description:
            self.bag.set_custom_data(RUN_DESCRIPTION_KEY, self.run_description)
        self.bag.set_custom_data(
            'vsfuzzy.foreign_publishers',
            json.dumps({t: sorted(v) for t, v in self.foreign.items()}, sort_keys=True),
        )
        try:
            counts = self.bag.close()
        except OSError as exc:
            print(
                f'[recorder] error: cannot close {self.options.output}: {describe_error(exc)}; '
                'the messages flushed before stay readable (analyse reads the MCAP stream and '
                'reports the bag as not closed)',
                file=sys.stderr,
                flush=True,
            )
            return 1
        wall = time.monotonic() - self.t0
        lines = [f'  {topic:32s} {n:8d}' for topic, n in sorted(counts.items())]
        total = sum(counts.values())
        lost = self.gaps.total
        print(
            f'[recorder] closed {self.options.output}: {total} messages in {wall:.1f} s'
            + (f', LOST {lost} ({json.dumps(self.gaps.lost)})' if lost else ', none lost')
            + (
                f', REFUSED publishers of another type: {self._foreign_text()}'
                if self.foreign
                else ''
            )
            + (f', UNLISTED publishers: {self.unlisted.text()}' if self.unlisted.names else '')
            + '\n'
            + '\n'.join(lines),
            file=sys.stderr,
            flush=True,
        )

    def _foreign_text(self) -> str:
        return '; '.join(f'{t}: {", ".join(sorted(v))}' for t, v in sorted(self.foreign.items()))


class UnlistedPublishers:
    """
    Publishers of nodes not in the run (``allowed_publishers``), per topic, and their messages.

    ``present[topic]`` = (listed, unlisted) publishers discovery sees now.  A message on a topic
    with unlisted publishers only is theirs: dropped and counted; with both, it cannot be
    attributed (no publisher id per message in rclpy): written and counted as mixed.
    """

    def __init__(self) -> None:
        self.present: dict[str, tuple[int, int]] = {}
        self.names: dict[str, set[str]] = {}  # topic -> {'node (type)', ...}
        self.dropped: dict[str, int] = {}
        self.mixed: dict[str, int] = {}

    def name(self, topic: str, who: str) -> bool:
        """Note an unlisted publisher; True the first time it is seen on the topic."""
        known = self.names.setdefault(topic, set())
        new = who not in known
        known.add(who)
        return new

    def admit(self, topic: str) -> bool:
        """Whether a message on ``topic`` is written; counted when unlisted publishers publish."""
        listed, unlisted = self.present[topic]
        if not unlisted:
            return True
        if not listed:
            self.dropped[topic] = self.dropped.get(topic, 0) + 1
            return False
        self.mixed[topic] = self.mixed.get(topic, 0) + 1
        return True

    def as_dict(self) -> dict:
        return {
            t: {
                'publishers': sorted(who),
                'dropped': self.dropped.get(t, 0),
                'mixed': self.mixed.get(t, 0),
            }
            for t, who in self.names.items()
        }

    def text(self) -> str:
        return '; '.join(
            f'{t}: {", ".join(v["publishers"])} ({v["dropped"]} messages dropped, {v["mixed"]} '
            "mixed with the run's)"
            for t, v in sorted(self.as_dict().items())
        )


def describe_error(exc: BaseException) -> str:
    """One line for an error: an OSError names its path and reason, not its Python type."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f' ({exc.filename})' if exc.filename else ''
        return f'{exc.strerror}{where}'
    return f'{type(exc).__name__}: {exc}'


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='record', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        'topics',
        nargs='*',
        default=list(EXPERIMENT_TOPICS),
        help='topics to record (default: every topic of an experiment)',
    )
    parser.add_argument('-o', '--output', required=True, help='bag directory to create')
    parser.add_argument('--all', action='store_true', help='record every topic that appears')
    parser.add_argument(
        '--compression',
        choices=COMPRESSIONS,
        default=None,
        help=f"the MCAP chunks' compression (default {DEFAULT_COMPRESSION}); chunks always carry "
        'CRCs',
    )
    parser.add_argument(
        '--compress', action='store_true', help='zstd-compress the chunks (--compression zstd)'
    )
    parser.add_argument(
        '--flush-interval',
        type=float,
        default=1.0,
        metavar='S',
        help='seconds between flushes to disk (default 1)',
    )
    options = parser.parse_args(argv)
    if options.flush_interval <= 0:
        parser.error('--flush-interval must be > 0')
    if options.compress and options.compression not in (None, 'zstd'):
        parser.error(f'--compress is --compression zstd, not {options.compression}')
    if options.compress:
        options.compression = 'zstd'
    options.compression = options.compression or DEFAULT_COMPRESSION
    return options


def main(args=None) -> int:
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    options = parse_args(argv)
    return run(lambda: Recorder(options), args, name='recorder')


if __name__ == '__main__':
    raise SystemExit(main())
