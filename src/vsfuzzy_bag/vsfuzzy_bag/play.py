"""
Replay a bag: its topics republished with their original timing.

    ros2 run vsfuzzy_experiments play BAG [--rate 2.0] [--topics joint_reference ...] [--clock]
                                          [--start 1.0] [--stop 4.0] [--delay 1.0]
                                          [--live [--live-host H] [--live-port P] [--live-wait S]]

Messages go out serialized, as recorded, each topic with the QoS it was recorded with (latched
topics stay latched).  ``--rate`` scales time (2 = twice as fast); ``--start`` / ``--stop`` are
seconds from the bag's first message; ``--clock`` publishes /clock from the bag's log times
(instead of a recorded /clock).  Useful to drive the analysis live, or to send a recorded reference
to the real arm.  ``--live`` starts the live view beside it (``live_view``, Foxglove WebSocket) and
replays into it.

Each topic is published with the type its MCAP channel's schema names; a ``metadata.yaml`` that
names another type is refused before anything is sent (exit 3, naming the topic and both types).
Every chunk is checked (CRC) before any of its messages goes out: a damaged chunk is skipped whole,
never sent, and the messages it cost are counted per topic from the file's statistics; the
data-section and summary CRCs are checked too.  Exit codes, as ``analyse``: 0 every message of the
bag played; 3 some could not be read (each reason printed in one line, naming the byte offset:
damaged chunks, a chunk without a CRC, a file cut short, messages missing per topic) or the
metadata disagrees with the MCAP; 1 the bag cannot be opened; 2 bad options.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from vsfuzzy_params.cli import number

from .bagio import (
    BagError,
    iter_intact_messages,
    mcap_topic_types,
    StreamCheck,
    type_disagreements,
)
from .live_options import add_live_options
from .record import message_class


def _qos(conn) -> QoSProfile:
    profiles = getattr(conn.ext, 'offered_qos_profiles', None) or []
    reliable, latched = True, False
    if profiles:
        p = profiles[0]
        reliable = p.reliability.name == 'RELIABLE'
        latched = p.durability.name == 'TRANSIENT_LOCAL'
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000 if not latched else 1,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class _NotPlayed(Exception):
    """The bag cannot be played at all: the exit code, and the lines that say why."""

    def __init__(self, code: int, *lines: str) -> None:
        super().__init__(lines[-1])
        self.code, self.lines = code, lines

    def report(self) -> int:
        for line in self.lines:
            print(f'error: {line}', file=sys.stderr)
        return self.code


def _open_checked(bag: Path):
    """
    Return the bag's open reader and the type each topic's MCAP schema names.

    :class:`_NotPlayed` when it cannot be opened or read (1) or its metadata.yaml names other
    types than its MCAP schemas (3): nothing is sent then.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2 import ReaderError

    if not bag.exists():
        raise _NotPlayed(1, f'bag {bag} does not exist')
    try:
        reader = AnyReader([bag])
        reader.open()
    except (AnyReaderError, ReaderError, OSError) as exc:
        raise _NotPlayed(1, f'cannot open {bag}: {exc}') from None
    try:
        disagree = type_disagreements(bag)
        types = {}
        for path in _mcap_files(bag):
            types.update(mcap_topic_types(path))
    except (BagError, OSError) as exc:
        reader.close()
        raise _NotPlayed(1, f'cannot read {bag}: {exc}') from None
    if disagree:
        reader.close()
        raise _NotPlayed(
            3,
            *(f'{bag}: {line}' for line in disagree),
            f'{bag}: nothing played: the types disagree (exit 3)',
        )
    return reader, types


def _publishers(node, reader, types: dict, options) -> dict:
    """Return a publisher per connection played (its recorded QoS), by connection id."""
    wanted = None
    if options.topics:
        wanted = {t if t.startswith('/') else '/' + t for t in options.topics}
    missing = sorted((wanted or set()) - {c.topic for c in reader.connections})
    if missing:
        raise BagError(f'{options.bag} has no topic {", ".join(missing)}')
    pubs = {}
    for c in reader.connections:
        if wanted is not None and c.topic not in wanted:
            continue
        if options.clock and c.topic == '/clock':
            continue
        try:
            cls = message_class(types.get(c.topic, c.msgtype))
            pubs[c.id] = node.create_publisher(cls, c.topic, _qos(c))
        except (ImportError, AttributeError, ValueError) as exc:
            node.get_logger().warning(
                f'skipping {c.topic}: type {types.get(c.topic, c.msgtype)} unavailable ({exc})'
            )
    return pubs


def _wait_for_subscribers(pubs: dict, delay: float) -> None:
    """
    Return once every topic has a subscriber, or after ``delay`` s.

    Discovery takes a while (0.3 - 2 s here); some topics never get one (nobody listens to them).
    """
    deadline = time.monotonic() + delay
    while (
        time.monotonic() < deadline
        and rclpy.ok()
        and not all(p.get_subscription_count() for p in pubs.values())
    ):
        time.sleep(0.02)


def _replay(bag: Path, check: StreamCheck, by_topic: dict, clock_pub, window, rate: float):
    """
    Publish the intact messages within ``window`` (log times [ns]) on their original timing.

    ``by_topic``: the publisher of each topic played.

    Returns (messages sent, seconds it took), or None when interrupted.
    """
    start_ns, stop_ns = window
    t_wall0 = time.monotonic()
    sent = 0
    for topic, _schema, log_time, raw in _intact(bag, check):
        pub = by_topic.get(topic)
        if pub is None or not start_ns <= log_time <= stop_ns:
            continue
        delay = t_wall0 + (log_time - start_ns) * 1e-9 / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        if not rclpy.ok():
            return None  # interrupted mid-replay
        if clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(log_time, 1_000_000_000)
            clock_pub.publish(msg)
        pub.publish(raw)
        sent += 1
    return sent, time.monotonic() - t_wall0


def _verdict(bag: Path, check: StreamCheck, sent: int) -> int:
    """Return 0 when every message of the bag was read, else 3 with each reason printed."""
    problems = check.problems()
    if not problems:
        return 0
    for line in problems:
        print(f'error: {bag}: {line}', file=sys.stderr)
    print(f'error: {bag}: played {sent} messages; the bag is damaged (exit 3)', file=sys.stderr)
    return 3


def play(options: argparse.Namespace, args) -> int:
    bag = options.bag
    try:
        reader, types = _open_checked(bag)
    except _NotPlayed as exc:
        return exc.report()
    rclpy.init(args=args)
    node = rclpy.create_node('player')
    try:
        pubs = _publishers(node, reader, types, options)
        clock_pub = node.create_publisher(Clock, '/clock', 10) if options.clock else None
        start_ns = reader.start_time + int(options.start * 1e9)
        stop_ns = (
            reader.end_time
            if options.stop is None
            else reader.start_time + int(options.stop * 1e9)
        )
        node.get_logger().info(f'playing {bag} ({len(pubs)} topics) at rate {options.rate}')
        _wait_for_subscribers(pubs, options.delay)
        if options.live and options.live_wait:
            _wait_for_viewer(node, options.live_wait)
        if not rclpy.ok():
            return 0  # interrupted (rclpy's handler shut the context down) before the first
        time.sleep(0.1)
        check = StreamCheck()
        by_topic = {c.topic: pubs[c.id] for c in reader.connections if c.id in pubs}
        played = _replay(bag, check, by_topic, clock_pub, (start_ns, stop_ns), options.rate)
        if played is None:
            return 0
        node.get_logger().info(f'played {played[0]} messages in {played[1]:.2f} s')
        time.sleep(0.5)  # let reliable subscribers take the last messages
        return _verdict(bag, check, played[0])
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        reader.close()
        node.destroy_node()
        rclpy.try_shutdown()


def _mcap_files(bag: Path) -> list[Path]:
    """Return the bag's .mcap files in name order (the bag itself when it is one)."""
    files = [bag] if bag.suffix == '.mcap' else sorted(bag.glob('*.mcap'))
    if not files:
        raise BagError(f'{bag} holds no .mcap file')
    return files


def _intact(bag: Path, check: StreamCheck):
    """Every intact message of a bag (its .mcap files in name order), see iter_intact_messages."""
    for path in _mcap_files(bag):
        yield from iter_intact_messages(path, check)


VIEWER_SETTLE = 1.0  # s between seeing the live view's subscription and the first message


def _wait_for_viewer(node, seconds: float) -> None:
    """Wait, at most ``seconds``, until a client of the live view watches the arm."""
    from .live_options import watched

    node.get_logger().info(f'waiting up to {seconds:g} s for a client of the live view')
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and rclpy.ok():
        if watched(node):
            # Seen from here is not yet matched over there: the view (at nice +10) may take a
            # while to learn of this player's writers, and drops what comes before.
            time.sleep(VIEWER_SETTLE)
            return
        time.sleep(0.05)
    if rclpy.ok():
        node.get_logger().info(f'no live view client within {seconds:g} s: playing without')


def main(args=None) -> int:
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    parser = argparse.ArgumentParser(prog='play', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', type=Path, help='bag directory (metadata.yaml + .mcap)')
    parser.add_argument(
        '--rate',
        type=number(0.0, 1000.0, lo_exclusive=True),
        default=1.0,
        help='time scale, in (0, 1000] (default 1)',
    )
    parser.add_argument('--topics', nargs='+', help='only these topics')
    parser.add_argument('--clock', action='store_true', help='publish /clock from the log times')
    parser.add_argument(
        '--start', type=number(0.0, 1e6), default=0.0, metavar='S', help='start offset [s]'
    )
    parser.add_argument(
        '--stop', type=number(0.0, 1e6), default=None, metavar='S', help='stop offset [s]'
    )
    parser.add_argument(
        '--delay',
        type=number(0.0, 600.0),
        default=3.0,
        metavar='S',
        help='longest wait for subscribers before the first message (default 3 s)',
    )
    add_live_options(parser, rate=False)
    options = parser.parse_args(argv)
    if options.start < 0 or (options.stop is not None and options.stop <= options.start):
        parser.error('need 0 <= --start < --stop')
    if not options.live:
        return play(options, args)
    import signal
    import subprocess

    from vsfuzzy_ros.processes import executable_path, parent_death_signal

    command = [str(executable_path('vsfuzzy_experiments', 'live_view'))]
    command += ['--host', options.live_host, '--port', str(options.live_port)]
    print(f'live view: ws://{options.live_host}:{options.live_port}', file=sys.stderr)
    # SIGTERM to the viewer when play dies, even by SIGKILL: it never outlives the player.
    viewer = subprocess.Popen(command, preexec_fn=parent_death_signal())
    try:
        return play(options, args)
    finally:
        viewer.send_signal(signal.SIGINT)
        try:
            viewer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            viewer.kill()
            viewer.wait()


if __name__ == '__main__':
    raise SystemExit(main())
