"""
The live view as the tools ask for it: the ``--live`` options, and whether a client watches.

The player (``play --live``) and the experiment runner start the live view (vsfuzzy_live's
``live_view``, installed as ``ros2 run vsfuzzy_experiments live_view``) beside them as a process;
this is all they need of it.  It sits below the view, which reads the bag package's type store, so
neither imports the other's side.
"""

from __future__ import annotations

from vsfuzzy_params.cli import number

__all__ = ['SINK_NODE', 'add_live_options', 'watched']

SINK_NODE = 'live_view_sink'  # the live view's node holding its subscriptions


def watched(node) -> bool:
    """
    Tell whether, as far as ``node`` has discovered, a live view client watches the arm.

    The view then subscribes to joint_states (the topic its frames come from).
    """
    infos = node.get_subscriptions_info_by_topic('/joint_states')
    return any(i.node_name == SINK_NODE for i in infos)


def add_live_options(parser, *, rate: bool) -> None:
    """Add --live, --live-host, --live-port, --live-wait (and --live-rate) to a tool."""
    parser.add_argument(
        '--live',
        action='store_true',
        help='serve the run to Foxglove while it runs (ros2 run vsfuzzy_experiments live_view)',
    )
    parser.add_argument('--live-host', default='127.0.0.1', help='live view address')
    parser.add_argument(
        '--live-port', type=number(1, 65535, integer=True), default=8765, help='live view port'
    )
    if rate:
        parser.add_argument(
            '--live-rate',
            type=number(0.0, 1000.0),
            default=0.0,
            metavar='R',
            help='lock-step runs at most R times real time (1: watch it live; 0: full speed)',
        )
    parser.add_argument(
        '--live-wait',
        type=number(0.0, 3600.0),
        default=0.0,
        metavar='S',
        help='start once a Foxglove client watches the arm, or after S s without one '
        '(default 0: at once)',
    )
