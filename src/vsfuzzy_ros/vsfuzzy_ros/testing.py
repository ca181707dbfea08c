"""Helpers for the project's tests (pure Python)."""

from __future__ import annotations

import itertools
import os
from typing import Iterator

__all__ = ['fresh_domain_ids']

_domains: Iterator[int] | None = None


def fresh_domain_ids() -> Iterator[int]:
    """Fresh ROS_DOMAIN_IDs for one test run: VSFUZZY_TEST_DOMAIN_BASE (set per run by scripts/test)
    upwards, wrapping inside 1..101 (the ids Fast DDS accepts on Linux), so tests that start nodes
    never hear a leftover of another test or run."""
    global _domains
    if _domains is None:
        base = int(os.environ.get('VSFUZZY_TEST_DOMAIN_BASE', '60'))
        _domains = (1 + (base - 1 + i) % 101 for i in itertools.count())
    return _domains
