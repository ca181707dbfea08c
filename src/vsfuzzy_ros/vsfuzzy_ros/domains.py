"""
ROS domain ids owned by one run at a time (pure Python, no rclpy).

Two runs on one DDS domain hear each other's samples: both "succeed" with nonsense.  So a run
leases its domain id for its lifetime: an exclusive ``flock`` on ``<lock dir>/domain-<id>.lock``
(default ``vsfuzzy-domains`` in the system's temporary folder, shared by every user of the
machine; ``VSFUZZY_LOCK_DIR`` overrides it, e.g. for runs whose ``TMPDIR`` differ).  The kernel
releases the lock when the process ends, however it ends, so a killed
run never leaves a domain taken.  The lock file holds the owner's pid, for the error message.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path
import random
import tempfile

__all__ = ['DomainBusy', 'DomainLease', 'lease_domain', 'VALID_DOMAINS', 'lock_dir']

VALID_DOMAINS = range(1, 102)  # the ids Fast DDS accepts on Linux (0 is the users' default)


class DomainBusy(RuntimeError):
    """The domain id asked for is leased by another process (the message names its pid)."""


def lock_dir() -> Path:
    path = Path(
        os.environ.get('VSFUZZY_LOCK_DIR') or Path(tempfile.gettempdir(), 'vsfuzzy-domains')
    )
    path.mkdir(mode=0o1777, parents=True, exist_ok=True)
    return path


class DomainLease:
    """One leased domain id; :meth:`release` (or the end of the process) frees it."""

    def __init__(self, domain_id: int) -> None:
        if domain_id not in VALID_DOMAINS:
            raise ValueError(f'ROS domain id {domain_id} is not in [1, 101]')
        self.id = domain_id
        self.path = lock_dir() / f'domain-{domain_id}.lock'
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            owner = os.pread(fd, 32, 0).decode(errors='replace').strip() or 'unknown'
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                raise DomainBusy(
                    f'ROS domain {domain_id} is in use by another run (pid {owner})'
                ) from None
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
        self._fd: int | None = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the lock
            self._fd = None

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def lease_domain(preferred: int | None = None, *, avoid=(), seed=None) -> DomainLease:
    """
    Lease ``preferred`` (DomainBusy when another run holds it), else a free id at random.

    ``avoid``: ids never chosen at random (e.g. the user's own ROS_DOMAIN_ID).
    """
    if preferred is not None:
        return DomainLease(preferred)
    ids = [d for d in VALID_DOMAINS if d not in set(avoid)]
    random.Random(seed).shuffle(ids)
    for domain_id in ids:
        try:
            return DomainLease(domain_id)
        except DomainBusy:
            continue
    raise DomainBusy(f'every ROS domain id in [1, 101] is leased by another run ({lock_dir()})')
