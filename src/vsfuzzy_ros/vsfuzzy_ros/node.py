"""The main loop every node of the project uses.

``run(factory)`` initialises rclpy, builds the node, spins it on the chosen executor and shuts down
cleanly on Ctrl-C (SIGINT) and SIGTERM.  A node ends itself with an exit code by raising
:class:`NodeExit` from a callback (the planner when its path is done, the simulator on a timeout).
A :class:`StartupError` (bad parameters, invalid path, ...) prints one clear line and exits with 2.
"""

from __future__ import annotations

import os
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

__all__ = ['NodeExit', 'StartupError', 'run', 'make_executor', 'EXECUTOR_ENV']

EXECUTOR_ENV = 'VSFUZZY_EXECUTOR'


class NodeExit(Exception):
    """Raised from a callback to end the node with ``code``."""

    def __init__(self, code: int = 0, message: str = '') -> None:
        super().__init__(message)
        self.code = code


class StartupError(Exception):
    """The node cannot start (the message says why and what to change)."""


def make_executor(kind: str | None = None):
    """'events' (default): rclpy's EventsExecutor, about half the per-message latency of the
    SingleThreadedExecutor on a lock-step exchange (DESIGN.md §6); 'single': the classic one."""
    kind = kind or os.environ.get(EXECUTOR_ENV, 'events')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    raise ValueError(f"{EXECUTOR_ENV} must be 'events' or 'single', got '{kind}'")


def run(factory: Callable[[], Node], args: list[str] | None = None, name: str = 'node') -> int:
    """Build the node with ``factory`` and spin it; returns the process exit code."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except NodeExit as stop:
        code = stop.code
        if stop.args and stop.args[0] and node is not None:
            (node.get_logger().error if code else node.get_logger().info)(stop.args[0])
    except StartupError as exc:
        print(f'[{name}] cannot start: {exc}', file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            closer = getattr(node, 'close', None)
            if closer is not None:
                closer()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
