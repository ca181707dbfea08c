"""Helpers for the project's tests (pure Python)."""

from __future__ import annotations

import itertools
import os
from typing import Iterator

__all__ = ['fresh_domain_ids', 'parameters', 'rclpy_on_fresh_domain']

_domains: Iterator[int] | None = None


def fresh_domain_ids() -> Iterator[int]:
    """
    Fresh ROS_DOMAIN_IDs for one test run.

    VSFUZZY_TEST_DOMAIN_BASE (set per run by scripts/test) upwards, wrapping inside 1..101 (the ids
    Fast DDS accepts on Linux), so tests that start nodes never hear a leftover of another test or
    run.
    """
    global _domains
    if _domains is None:
        base = int(os.environ.get('VSFUZZY_TEST_DOMAIN_BASE', '60'))
        _domains = (1 + (base - 1 + i) % 101 for i in itertools.count())
    return _domains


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
