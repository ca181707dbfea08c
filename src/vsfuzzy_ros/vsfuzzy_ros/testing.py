"""Helpers for the project's tests (pure Python)."""

from __future__ import annotations

import itertools
import os
from typing import Iterator

__all__ = ['fresh_domain_ids', 'parameters', 'rclpy_on_fresh_domain']

_domains: Iterator[int] | None = None
_leases: list = []  # held until this test process ends
# Ids one test process leases at most, then uses again in turn (a test's nodes are stopped when
# it ends): a runner under test leases its own id from those left (a whole suite once held all
# 101, and every runner it started then failed with DomainBusy).
MAX_HELD = 40


def fresh_domain_ids() -> Iterator[int]:
    """
    Fresh ROS_DOMAIN_IDs for one test run.

    VSFUZZY_TEST_DOMAIN_BASE (set per run by scripts/test) upwards, wrapping inside 1..101 (the ids
    Fast DDS accepts on Linux), so tests that start nodes never hear a leftover of another test or
    run.  Each id is leased (``vsfuzzy_ros.domains``) for the rest of the test process; ids that
    another run holds — a second test run, a user's experiment — are skipped.  At most
    :data:`MAX_HELD` are leased; then they are used again in turn.
    """
    global _domains
    if _domains is None:
        _domains = _leased(int(os.environ.get('VSFUZZY_TEST_DOMAIN_BASE', '60')))
    return _domains


def _leased(base: int) -> Iterator[int]:
    from .domains import DomainBusy, DomainLease

    busy = 0
    for i in itertools.count():
        if len(_leases) >= MAX_HELD:  # ours in turn: the rest stay free for the runs under test
            yield _leases[i % MAX_HELD].id
            continue
        domain_id = 1 + (base - 1 + i) % 101
        if any(lease.id == domain_id for lease in _leases):
            yield domain_id  # ours already (wrapped around)
            continue
        try:
            _leases.append(DomainLease(domain_id))
        except DomainBusy:
            busy += 1
            if busy > 101:
                raise
            continue
        busy = 0
        yield domain_id


def parameters(**values):
    """Build ``parameter_overrides`` for a node under test, e.g. ``timing='realtime'``."""
    from rclpy.parameter import Parameter

    return [Parameter(name, value=value) for name, value in values.items()]


def rclpy_on_fresh_domain():
    """
    Return a pytest fixture body: rclpy initialised on a fresh domain for one test module.

    In a test module::

        ros = pytest.fixture(scope='module', autouse=True)(rclpy_on_fresh_domain)
    """
    import rclpy

    rclpy.init(domain_id=next(fresh_domain_ids()))
    yield
    rclpy.shutdown()
