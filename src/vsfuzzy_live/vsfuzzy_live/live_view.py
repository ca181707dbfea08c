"""
Live view of a run (or of a replayed bag) over the Foxglove WebSocket protocol.

    ros2 run vsfuzzy_experiments live_view [--host 127.0.0.1] [--port 8765]

Serves, with Foxglove's own SDK (``foxglove-sdk``):

* the experiment topics (``joint_states``, ``joint_reference``, ``joint_commands``,
  ``controller_state``, ``cartesian_reference``, ``tool_position``, ``planned_path``, ...) as
  their ROS 2 CDR bytes with their ``ros2msg`` schemas, so Foxglove decodes them natively;
* ``/tf``: the arm's frames base_link -> link1 -> link2 -> tool (``foxglove.FrameTransforms``)
  from each ``joint_states`` sample it forwards and the model's kinematics, stamped with that
  sample's stamp (sim time in lock-step);
* ``/paths``: the desired path (``planned_path``) and the path the tool actually took, as 3-D
  line primitives (``foxglove.SceneUpdate``);
* ``/robot_description``: the arm's URDF (std_msgs/String), so the 3-D panel draws the arm.

It is never on the run's critical path, and a run never waits for it: it subscribes to a topic
only while a client listens to what the topic feeds (nobody watching costs the graph nothing),
best-effort with a queue of one on a node that is never spun (the publishers never wait for it);
it takes the newest message of each topic ``--max-rate`` times a second (a lock-step run makes 800
samples a second, a person sees 50; the others never leave the middleware), forwards raw bytes
without decoding them, builds frames only for the samples it forwards, lets the SDK drop the
oldest messages of a slow client, and runs at a lower CPU priority (nice +10) than the graph.
Open it in Foxglove: open connection, ``ws://localhost:8765``, then import the layout
``share/vsfuzzy_live/config/foxglove_layout.json``.
"""

from __future__ import annotations

import argparse
from collections import Counter
import logging
import math
import os
from pathlib import Path
import sys
import time

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from scara_model import forward_kinematics, load_model
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from vsfuzzy_bag.bagio import project_typestore
from vsfuzzy_bag.live_options import SINK_NODE
from vsfuzzy_bag.record import EXPERIMENT_TOPICS, message_class
from vsfuzzy_params import check_overrides, ParameterError
from vsfuzzy_params.cli import number
from vsfuzzy_ros.node import run, StartupError

__all__ = ['LiveView', 'main']

RELIABLE, BEST_EFFORT = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
TRANSIENT_LOCAL, VOLATILE = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE

# The topics the view shows, forwarded as they are (no /clock: a /clock subscriber would
# count for the sim's start condition).
LIVE_TOPICS = (
    'joint_states',
    'joint_reference',
    'joint_commands',
    'controller_state',
    'cartesian_reference',
    'tool_position',
    'planned_path',
    'planner_status',
)
FRAMES = ('base_link', 'link1', 'link2', 'tool')
PATH_POINTS = 20000  # at most this many points of the actual path (thinned by distance)
PATH_STEP = 1e-4  # m: a new point of the actual path when the tool moved this far
DEFAULT_MAX_RATE = 50.0  # Hz per topic
NICENESS = 10  # the live view runs this much below the run's nodes
MALFORMED_LOG_PERIOD = 2.0  # s: at most one line per client per period about its bad messages
_INVALID = 'Invalid message from '  # how the SDK reports a client message it cannot use


class MalformedMessages(logging.Filter):
    """
    Count the SDK's reports of malformed client messages; one log line per client per period.

    The SDK logs every message a client gets wrong (612 lines in 10 s from one client): the count
    is kept per client, the line that does go out says how many were held back, and the total is
    printed when the view stops.
    """

    def __init__(self, period: float = MALFORMED_LOG_PERIOD, clock=time.monotonic) -> None:
        super().__init__()
        self.period, self.clock = period, clock
        self.count: Counter[str] = Counter()  # client address -> malformed messages
        self._shown: dict[str, tuple[float, int]] = {}  # client -> (time, count) of its last line

    def filter(self, record: logging.LogRecord) -> bool:  # noqa: A003 - logging.Filter's API
        text = record.getMessage()
        if not text.startswith(_INVALID):
            return True
        client = text.removeprefix(_INVALID).split(': ', 1)[0]
        self.count[client] += 1
        now, shown = self.clock(), self._shown.get(client)
        if shown is not None and now - shown[0] < self.period:
            return False
        held = self.count[client] - (shown[1] if shown else 0) - 1
        self._shown[client] = (now, self.count[client])
        if held:
            record.msg = (
                f'{text} (and {held} more malformed messages from this client since its last '
                f'line; {self.count[client]} in all)'
            )
            record.args = ()
        return True

    def summary(self) -> str:
        total = sum(self.count.values())
        return f'{total} malformed client messages from {len(self.count)} client(s)'


def sdk_logging() -> MalformedMessages:
    """Route the SDK's log through Python logging (stderr), its client-message errors throttled."""
    throttle = MalformedMessages()
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter('[live_view] %(levelname)s %(message)s'))
    handler.addFilter(throttle)
    sdk = logging.getLogger('foxglove')
    sdk.addHandler(handler)
    sdk.setLevel(logging.INFO)
    sdk.propagate = False
    foxglove.set_log_level('INFO')
    return throttle


UNSUBSCRIBE_AFTER = 5.0  # s without a client for a topic before its subscription goes
SCENE_PERIOD = 0.2  # s (wall) between path updates
DESCRIPTION_PERIOD = 2.0  # s (wall) between repeats of /robot_description


def _z_rotation(angle: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(angle / 2.0), w=math.cos(angle / 2.0))


def _line(entity: str, points, color: Color, stamp: Timestamp) -> SceneEntity:
    line = LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=_z_rotation(0.0)),
        thickness=2.0,
        scale_invariant=True,
        points=[Point3(x=x, y=y, z=0.0) for x, y in points],
        color=color,
    )
    return SceneEntity(timestamp=stamp, frame_id='base_link', id=entity, lines=[line])


def frame_transforms(model, stamp: Timestamp, theta1: float, theta2: float) -> FrameTransforms:
    """Return the arm's frames at joint angles [rad]: the URDF's joints, about z."""
    zero = Vector3(x=0.0, y=0.0, z=0.0)
    links = (
        (zero, _z_rotation(theta1)),
        (Vector3(x=model.a1, y=0.0, z=0.0), _z_rotation(theta2)),
        (Vector3(x=model.a2, y=0.0, z=0.0), _z_rotation(0.0)),
    )
    return FrameTransforms(
        transforms=[
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=FRAMES[i],
                child_frame_id=FRAMES[i + 1],
                translation=translation,
                rotation=rotation,
            )
            for i, (translation, rotation) in enumerate(links)
        ]
    )


def ros2_schema(typestore, type_name: str) -> foxglove.Schema:
    """Return the ros2msg schema of a type (its definition with its dependencies)."""
    text = typestore.generate_msgdef(type_name, ros_version=2)[0]
    return foxglove.Schema(name=type_name, encoding='ros2msg', data=text.encode())


def urdf_text() -> str:
    from ament_index_python.packages import get_package_share_directory

    return (Path(get_package_share_directory('scara_model')) / 'urdf' / 'scara.urdf').read_text()


class Channels:
    """
    The view's Foxglove channels, all made before the server starts.

    A channel created while a client is connected is advertised to it at once, and a client that
    subscribes straight away could be told the channel is unknown (foxglove-sdk 0.30.3: "attempted
    to subscribe to unknown channel", seen here on a loaded host; that client then never got
    joint_states).  Made first, they are all in the server's first advertisement to every client.
    """

    def __init__(self, context: foxglove.Context) -> None:
        typestore = project_typestore()
        self.forward = {
            f'/{name}': foxglove.Channel(
                f'/{name}',
                message_encoding='cdr',
                schema=ros2_schema(typestore, EXPERIMENT_TOPICS[name][0]),
                context=context,
            )
            for name in LIVE_TOPICS
        }
        self.frames = FrameTransformsChannel('/tf', context=context)
        self.scene = SceneUpdateChannel('/paths', context=context)
        self.description = foxglove.Channel(
            '/robot_description',
            message_encoding='cdr',
            schema=ros2_schema(typestore, 'std_msgs/msg/String'),
            context=context,
        )

    def close(self) -> None:
        for channel in (*self.forward.values(), self.frames, self.scene, self.description):
            channel.close()


class LiveView(Node):
    def __init__(self, channels: Channels, *, max_rate: float, **node_options) -> None:
        super().__init__('live_view', **node_options)
        try:
            check_overrides(getattr(self, '_parameter_overrides', {}), [])
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.model = load_model()
        self.forward = channels.forward
        self.frames, self.scene = channels.frames, channels.scene
        self.description = channels.description
        self.description_data = serialize_message(String(data=urdf_text()))
        self.desired: list[tuple[float, float]] = []
        self.actual: list[tuple[float, float]] = []
        self.last_stamp = Timestamp(sec=0, nsec=0)
        self.create_timer(1.0 / max_rate, self._take)
        self.create_timer(SCENE_PERIOD, self._publish_scene)
        self.create_timer(DESCRIPTION_PERIOD, self.publish_description)
        self.publish_description()
        # The subscriptions live on a node that is never spun: nothing reaches Python per message.
        # Their history is one message deep, so the middleware keeps the newest, and the timer
        # takes it at ``max_rate``: 800 samples a second of a lock-step run cost 50 takes.  A topic
        # is subscribed only while a client listens to what it feeds (as foxglove_bridge does):
        # with nobody watching, the graph has no extra reader at all.
        self.sink = Node(SINK_NODE, context=self.context)
        self.endpoint_nodes = (self.sink,)  # its matches answer ~/matched_endpoints too
        self.subs: dict[str, object] = {}
        self.unwanted_since: dict[str, float] = {}

    # ---- topics -------------------------------------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        if self.forward[topic].has_sinks():
            return True
        if topic == '/joint_states':
            return self.frames.has_sinks() or self.scene.has_sinks()
        return topic == '/planned_path' and self.scene.has_sinks()

    def _subscribe(self, topic: str) -> None:
        type_name, latched = EXPERIMENT_TOPICS[topic[1:]]
        # Latched topics (one message, published before the run) are taken reliably; the streams
        # best-effort, so that no publisher ever waits for this node.
        qos = QoSProfile(
            depth=1,
            reliability=RELIABLE if latched else BEST_EFFORT,
            durability=TRANSIENT_LOCAL if latched else VOLATILE,
        )
        self.subs[topic] = self.sink.create_subscription(
            message_class(type_name), topic, lambda _msg: None, qos, raw=True
        )

    def _take(self) -> None:
        now = time.monotonic()
        for topic in self.forward:
            sub = self.subs.get(topic)
            if self._wanted(topic):
                self.unwanted_since.pop(topic, None)
                if sub is None:
                    self._subscribe(topic)
                    continue
            elif sub is not None:
                # Unsubscribed a while after the last client left (a client that reconnects,
                # or switches layouts, does not make the graph discover endpoints again).
                if now - self.unwanted_since.setdefault(topic, now) > UNSUBSCRIBE_AFTER:
                    self.sink.destroy_subscription(self.subs.pop(topic))
                    continue
            if sub is None:
                continue
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
            if taken is not None:
                self._emit(topic, taken[0])

    def destroy_node(self) -> None:
        self.sink.destroy_node()
        super().destroy_node()

    def _emit(self, topic: str, data: bytes) -> None:
        now = time.time_ns()
        channel = self.forward[topic]
        if channel.has_sinks():
            channel.log(data, log_time=now)
        if topic == '/joint_states':
            self._on_joint_states(data, now)
        elif topic == '/planned_path':
            from nav_msgs.msg import Path as PathMsg

            msg = deserialize_message(data, PathMsg)
            self.desired = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
            self.actual = []  # a new path: a new trace

    def _on_joint_states(self, data: bytes, now: int) -> None:
        if not (self.frames.has_sinks() or self.scene.has_sinks()):
            return
        msg = deserialize_message(data, JointState)
        if len(msg.position) < 2:
            return
        theta1, theta2 = float(msg.position[0]), float(msg.position[1])
        stamp = Timestamp(sec=msg.header.stamp.sec, nsec=msg.header.stamp.nanosec)
        self.last_stamp = stamp
        self.frames.log(frame_transforms(self.model, stamp, theta1, theta2), log_time=now)
        x, y = (float(v) for v in forward_kinematics(self.model, theta1, theta2))
        if not self.actual or math.dist(self.actual[-1], (x, y)) >= PATH_STEP:
            self.actual.append((x, y))
            if len(self.actual) > PATH_POINTS:
                self.actual = self.actual[::2]  # thin evenly, keep the shape

    # ---- scene and description ----------------------------------------------------------------
    def _publish_scene(self) -> None:
        if not self.scene.has_sinks():
            return
        entities = [
            _line('desired', self.desired, Color(r=0.2, g=0.5, b=1.0, a=1.0), self.last_stamp),
            _line('actual', self.actual, Color(r=1.0, g=0.4, b=0.1, a=1.0), self.last_stamp),
        ]
        self.scene.log(SceneUpdate(entities=entities), log_time=time.time_ns())

    def publish_description(self) -> None:
        self.description.log(self.description_data, log_time=time.time_ns())


class _Listener(foxglove.ServerListener):
    """Sends the URDF as soon as a client subscribes to it (it never changes)."""

    def __init__(self) -> None:
        self.node: LiveView | None = None

    def on_subscribe(self, client, channel) -> None:
        if self.node is not None and channel.topic == '/robot_description':
            self.node.publish_description()


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(prog='live_view', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--host',
        default='127.0.0.1',
        help='address to serve on (default 127.0.0.1: this host only)',
    )
    parser.add_argument(
        '--max-rate',
        type=number(0.0, 1000.0, lo_exclusive=True),
        default=DEFAULT_MAX_RATE,
        metavar='HZ',
        help=f'messages per second and topic, the newest of each (default {DEFAULT_MAX_RATE:g}, '
        'enough for a person; at most 1000)',
    )
    parser.add_argument(
        '--port',
        type=number(0, 65535, integer=True),
        default=8765,
        help='WebSocket port (default 8765, the Foxglove default; 0 = any free port)',
    )
    return parser.parse_known_args(argv)


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    options, rest = parse_args(argv)
    # Below the run's nodes: on a busy machine the lock-step graph gets the CPU first.
    os.nice(NICENESS)
    malformed = sdk_logging()
    context = foxglove.Context()
    channels = Channels(context)
    listener = _Listener()
    try:
        server = foxglove.start_server(
            name='vsfuzzy live view',
            host=options.host,
            port=options.port,
            context=context,
            server_listener=listener,
            message_backlog_size=64,
        )
    except Exception as exc:  # noqa: BLE001 - the SDK raises its own error for a busy port
        print(f'[live_view] cannot serve on {options.host}:{options.port}: {exc}', file=sys.stderr)
        return 2
    print(
        f'[live_view] Foxglove WebSocket server on ws://{options.host}:{server.port}',
        file=sys.stderr,
        flush=True,
    )

    def factory():
        node = LiveView(channels, max_rate=options.max_rate)
        listener.node = node
        return node

    try:
        return run(factory, ['live_view', *rest], name='live_view')
    finally:
        channels.close()  # before the server: a subscribed client's channels end first
        server.stop()
        if malformed.count:
            print(f'[live_view] {malformed.summary()}', file=sys.stderr, flush=True)


if __name__ == '__main__':
    raise SystemExit(main())
