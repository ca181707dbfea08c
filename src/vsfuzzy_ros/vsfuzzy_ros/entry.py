"""
Console-script entry points that own the signals from the process's first instruction.

A node or a runner imports rclpy, numpy and its own modules before its ``main`` runs: half a
second or more on a loaded host, and a Ctrl-C (or the runner's SIGINT when a run stops during
start-up) in that window raised ``KeyboardInterrupt`` inside an import — a Traceback in the
node's log.  So each console script names one of these light functions (this module imports only
the standard library), which installs the signal handling first and imports the real ``main``
after:

* :func:`node_entry`: SIGINT, SIGTERM and SIGHUP are only noted until the node's main loop
  (:func:`vsfuzzy_ros.node.run`) takes them over; a node signalled before it ran ends at once,
  with exit code 0, as one signalled while it runs.
* :func:`runner_entry`: a runner (experiment, demo, reproduce-paper) gets :class:`Interrupted` on
  the first of SIGINT, SIGTERM and SIGHUP (:func:`exit_on_signals`) and exits with
  :func:`signal_exit_code` (128 + the signal's number).
"""

from __future__ import annotations

import contextlib
import importlib
import signal
import sys
from typing import Callable

__all__ = [
    'Interrupted',
    'RUNNER_SIGNALS',
    'early_signals',
    'exit_on_signals',
    'node_entry',
    'runner_entry',
    'signal_exit_code',
]

RUNNER_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_early: list[int] = []  # signals that came before the node's main loop took them over


class Interrupted(KeyboardInterrupt):
    """A runner got SIGINT, SIGTERM or SIGHUP (``signum``): stop everything, then exit."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_exit_code(exc: BaseException) -> int:
    """Return the exit code of a run ended by ``exc``: 128 + the signal (130 for a Ctrl-C)."""
    return 128 + int(getattr(exc, 'signum', signal.SIGINT))


def early_signals() -> list[int]:
    """Return the signals a node got before its main loop ran (see :func:`node_entry`)."""
    return list(_early)


@contextlib.contextmanager
def exit_on_signals(signals=RUNNER_SIGNALS):
    """
    Raise :class:`Interrupted` in the main thread on the first of ``signals``, for the block.

    Later signals are ignored: they must not break off the stop the first one started (a second
    Ctrl-C in the middle of it would leave nodes behind).  Outside the main thread (a test calling
    a runner's ``main``) nothing is installed.
    """
    hit: list[int] = []

    def handler(signum, _frame):
        if not hit:
            hit.append(signum)
            raise Interrupted(signum)

    try:
        previous = {sig: signal.signal(sig, handler) for sig in signals}
    except ValueError:  # not the main thread
        previous = {}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _note(signum, _frame) -> None:
    _early.append(signum)


def node_entry(module: str, function: str = 'main') -> Callable[[], int]:
    """Return a console script's function: signals noted, then ``module.function()`` run."""

    def main() -> int:
        for sig in RUNNER_SIGNALS:
            signal.signal(sig, _note)
        return getattr(importlib.import_module(module), function)()

    main.__doc__ = f'Run {module}.{function} with the signals handled from the start.'
    main.target = (module, function)  # what it runs (tests import it)
    return main


def runner_entry(module: str, function: str) -> Callable[[], int]:
    """Return a runner's console script: :func:`exit_on_signals` around its import and run."""

    def main() -> int:
        try:
            with exit_on_signals():
                return getattr(importlib.import_module(module), function)()
        except Interrupted as exc:  # during the imports: nothing started yet
            print(f'\ninterrupted ({exc}): nothing was started', file=sys.stderr)
            return signal_exit_code(exc)

    main.__doc__ = f'Run {module}.{function} with SIGINT, SIGTERM and SIGHUP ending it whole.'
    return main
