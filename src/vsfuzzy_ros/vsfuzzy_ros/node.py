"""
The main loop every node of the project uses.

``run(factory)`` initialises rclpy, builds the node, spins it on the chosen executor and shuts down
cleanly on Ctrl-C (SIGINT), SIGTERM and SIGHUP, at any moment: a signal during start-up (the
imports before ``run``, when the console script is a :func:`vsfuzzy_ros.entry.node_entry`;
rclpy.init; the node's construction) ends the node with exit code 0 and no Traceback, as one while
it spins.  A node ends itself with an exit code by calling
:func:`request_exit` from a callback (the planner when its path is done, the simulator on a
timeout); the loop finishes the current callback, logs the message and returns the code. A
:class:`StartupError` (bad parameters, invalid path, ...) prints one clear line and exits with 2.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .entry import early_signals, RUNNER_SIGNALS

__all__ = [
    'StartupError',
    'request_exit',
    'run',
    'make_executor',
    'wait_for_acks',
    'matched_endpoints',
    'EXECUTOR_ENV',
]

EXECUTOR_ENV = 'VSFUZZY_EXECUTOR'
ACK_TIMEOUT_S = 5.0
SPIN_TIMEOUT_S = 0.1  # the longest an idle node takes to notice SIGINT / SIGTERM


def wait_for_acks(node: Node, timeout: float) -> bool:
    """Wait until every reliable subscriber acknowledged everything ``node`` published."""
    from rclpy.duration import Duration

    deadline = Duration(seconds=timeout)
    return all(pub.wait_for_all_acked(deadline) for pub in node.publishers)


# Topics every rclpy node has; nothing of a run travels on them.
INFRASTRUCTURE_TOPICS = ('/rosout', '/parameter_events')


def matched_endpoints(nodes) -> dict[str, dict[str, list[int]]]:
    """
    Return the matched peers of every endpoint of ``nodes``, by topic.

    ``{'publishers': {topic: [n, ...]}, 'subscriptions': {topic: [n, ...]}}``, one count per
    endpoint (a node may subscribe twice to a topic); services and :data:`INFRASTRUCTURE_TOPICS`
    left out.
    """
    out: dict[str, dict[str, list[int]]] = {'publishers': {}, 'subscriptions': {}}
    for node in nodes:
        for pub in node.publishers:
            if pub.topic_name not in INFRASTRUCTURE_TOPICS:
                out['publishers'].setdefault(pub.topic_name, []).append(
                    pub.get_subscription_count()
                )
        for sub in node.subscriptions:
            if sub.topic_name not in INFRASTRUCTURE_TOPICS:
                out['subscriptions'].setdefault(sub.topic_name, []).append(
                    sub.get_publisher_count()
                )
    return out


def serve_matched_endpoints(node: Node) -> None:
    """Serve ``~/matched_endpoints`` on ``node`` (see the module docstring)."""
    from std_srvs.srv import Trigger

    nodes = (node, *getattr(node, 'endpoint_nodes', ()))

    def answer(_request, response):
        response.success = True
        response.message = json.dumps(matched_endpoints(nodes), sort_keys=True)
        return response

    node.create_service(Trigger, '~/matched_endpoints', answer)


def request_exit(node: Node, code: int = 0, message: str = '') -> None:
    """
    Ask :func:`run` to end ``node`` with ``code`` once the current callback returns.

    (Not an exception: executors log an exception escaping a callback as FATAL with a traceback,
    which is wrong for a planned end.)
    """
    if getattr(node, '_vsfuzzy_exit', None) is None:
        node._vsfuzzy_exit = (code, message)


class StartupError(Exception):
    """The node cannot start (the message says why and what to change)."""


def make_executor(kind: str | None = None):
    """
    Return the executor of a node's main loop.

    'events' (default): rclpy's EventsExecutor, about half the per-message latency of the
    SingleThreadedExecutor on a lock-step exchange; 'single': the classic one.
    """
    kind = kind or os.environ.get(EXECUTOR_ENV, 'events')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    raise ValueError(f"{EXECUTOR_ENV} must be 'events' or 'single', got '{kind}'")


def node_help(name: str, command: str, specs, defaults=None) -> str:
    """Return the ``--help`` text of a node: how to run it and every parameter it declares."""
    lines = [
        f'usage: {command} [--ros-args -p NAME:=VALUE ... | --params-file FILE]',
        '',
        f'The {name} node.  Parameters (a runtime change is applied or refused; read-only ones '
        'are fixed at start):',
    ]
    for spec in specs:
        limits = []
        if spec.choices:
            limits.append(' | '.join(spec.choices))
        if spec.lo is not None or spec.hi is not None:
            lo = '(' if spec.lo_exclusive else '['
            limits.append(f'{lo}{spec.lo}, {spec.hi}]')
        if spec.length:
            limits.append(f'{spec.length} values')
        if spec.read_only:
            limits.append('read-only')
        default = (
            '' if not defaults or spec.name not in defaults else f' = {defaults[spec.name]!r}'
        )
        lines.append(
            f'  {spec.name} ({spec.kind}{default}){"; " if limits else ""}{", ".join(limits)}'
        )
        lines.append(f'      {spec.description}')
    return '\n'.join(lines)


def run(
    factory: Callable[[], Node],
    args: list[str] | None = None,
    name: str = 'node',
    *,
    specs=None,
    defaults: Callable[[], dict] | None = None,
    command: str | None = None,
) -> int:
    """
    Build the node with ``factory`` and spin it; returns the process exit code.

    With ``specs``, ``-h`` / ``--help`` before ``--ros-args`` prints the node's parameters and
    exits 0 (``defaults()`` gives their default values).
    """
    if specs is not None and _help_asked(list(sys.argv if args is None else args)):
        _print_help(name, command, specs, defaults)
        return 0
    signalled, previous = _catch_signals()
    if signalled:
        _restore(previous)
        return 0
    if not _init_rclpy(args, name, previous):
        return 2
    node = executor = None
    code = 0
    try:
        if signalled:  # during rclpy.init
            return 0
        node = factory()
        serve_matched_endpoints(node)
        executor = make_executor()
        executor.add_node(node)
        _spin_until_exit(node, executor, signalled)
        code, message = getattr(node, '_vsfuzzy_exit', None) or (0, '')
        if message:
            (node.get_logger().error if code else node.get_logger().info)(message)
        if rclpy.ok() and not signalled:
            # A planned end: what was published must reach its subscribers (a recorder that lags
            # behind) before the writers disappear with the process.
            wait_for_acks(node, ACK_TIMEOUT_S)
    except StartupError as exc:
        print(f'[{name}] cannot start: {exc}', file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            code = _close(node, code)
        rclpy.try_shutdown()
        # Freed while the flag still catches signals: a second Ctrl-C must not raise inside the
        # C++ destructors of the node's entities (that aborts the process).
        node = executor = None
        _restore(previous)
    return code


def _help_asked(argv: list[str]) -> bool:
    """Return whether ``-h`` or ``--help`` comes before ``--ros-args`` (argv[0] the program)."""
    before_ros = argv[1:]
    if '--ros-args' in argv:
        del before_ros[argv.index('--ros-args') - 1 :]  # noqa: E203 - ruff's slice spacing
    return bool({'-h', '--help'} & set(before_ros))


def _print_help(name: str, command: str | None, specs, defaults) -> None:
    """Print the node's parameters with their defaults (without them if ``defaults()`` fails)."""
    try:
        values = defaults() if defaults else None
    except Exception:  # noqa: BLE001 - help without defaults is still help
        values = None
    print(node_help(name, command or f'ros2 run ... {name}', specs, values))


def _catch_signals() -> tuple[list[int], dict]:
    """
    Record SIGINT / SIGTERM / SIGHUP in a list from now on; return it and the previous handlers.

    They end the loop through that flag, not by shutting the context down under a running
    callback (rclpy's own handlers): so no callback dies mid-publish with a traceback, and close()
    still runs with a valid context (it may publish, and log to /rosout).  The flag is set from
    before rclpy.init: a Ctrl-C during start-up raised KeyboardInterrupt inside rclpy's C++ (a
    callback of node creation), which aborts the process.  The list starts with the signals that
    came during the imports of the console script, before run().
    """
    signalled: list[int] = []
    previous = {
        sig: signal.signal(sig, lambda signum, _frame: signalled.append(signum))
        for sig in RUNNER_SIGNALS
    }
    signalled += early_signals()
    return signalled, previous


def _init_rclpy(args: list[str] | None, name: str, previous: dict) -> bool:
    """
    Initialise rclpy without its signal handlers; return whether it could.

    Unusable ROS arguments: the ``previous`` signal handlers back, one line on stderr, False.
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rclpy raises its RCLError for unusable --ros-args
        _restore(previous)
        reason = str(exc).split(', at /')[0]
        print(
            f'[{name}] cannot start: invalid ROS arguments: {reason}', file=sys.stderr, flush=True
        )
        return False
    return True


def _spin_until_exit(node: Node, executor, signalled: list[int]) -> None:
    """Spin until the context shuts down, the node requests its exit or a signal comes."""
    # spin_once in a loop, not spin(): the EventsExecutor's spin() swallows exceptions raised
    # in callbacks and never returns; spin_once propagates them.
    while rclpy.ok() and getattr(node, '_vsfuzzy_exit', None) is None and not signalled:
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)


def _close(node: Node, code: int) -> int:
    """Call the node's ``close()`` if it has one and destroy it; return the exit code."""
    closer = getattr(node, 'close', None)
    if closer is not None:
        closed = closer()  # a node may fail on the way out (e.g. a full disk): its code
        if isinstance(closed, int) and closed and not code:
            code = closed
    node.destroy_node()
    return code


def _restore(handlers: dict) -> None:
    for sig, handler in handlers.items():
        signal.signal(sig, handler)
