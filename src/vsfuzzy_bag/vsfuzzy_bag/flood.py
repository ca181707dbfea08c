"""
A load generator for the recorder benchmark: JointState messages on N topics at a total rate.

    python -m vsfuzzy_bag.flood --topics 5 --rate 25000 --seconds 5 [--prefix /flood]

Publishes pre-serialized messages (``qos.STREAM``, the nodes' publisher profile: reliable, depth
1000) in bursts of one millisecond, waits for every subscriber to acknowledge, and prints
``sent N`` (the count per topic is N / topics).  Exits 0; it starts publishing once every topic
has a subscriber.
"""

from __future__ import annotations

import argparse
import sys
import time


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='flood', description=__doc__.split('\n\n')[0])
    parser.add_argument('--topics', type=int, default=5)
    parser.add_argument(
        '--rate', type=float, default=25000.0, help='messages per second, all topics'
    )
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--prefix', default='/flood')
    parser.add_argument(
        '--wait', type=float, default=20.0, help='longest wait for subscribers [s]'
    )
    o = parser.parse_args(sys.argv[1:] if args is None else args)
    import rclpy
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from vsfuzzy_ros import qos
    from vsfuzzy_ros.joint_state import make_joint_state

    rclpy.init()
    node = rclpy.create_node('flood')
    pubs = [
        node.create_publisher(JointState, f'{o.prefix}/t{i}', qos.STREAM) for i in range(o.topics)
    ]
    end = time.monotonic() + o.wait
    while time.monotonic() < end and not all(p.get_subscription_count() for p in pubs):
        time.sleep(0.02)
    time.sleep(0.5)
    per_ms = o.rate / 1000.0
    total = int(o.rate * o.seconds)
    names = ('base_joint', 'upper_joint')
    # Serialized up front (each with its own stamp), so this process only publishes.
    data = [
        serialize_message(make_joint_state(names, k, (0.1, 0.2), (0.3, 0.4), (0.5, 0.6)))
        for k in range(total)
    ]
    publish = [p.publish for p in pubs]
    n = o.topics
    print(f'flooding: {total} messages at {o.rate:g} msg/s', flush=True)
    sent, t0 = 0, time.monotonic()
    while sent < total:
        due = min(int((time.monotonic() - t0) * 1000.0 * per_ms) + 1, total)
        while sent < due:
            publish[sent % n](data[sent])
            sent += 1
        time.sleep(0.0002)
    wall = time.monotonic() - t0
    for p in pubs:
        p.wait_for_all_acked(Duration(seconds=10))
    print(f'sent {sent} in {wall:.2f} s ({sent / wall:.0f} msg/s)', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
