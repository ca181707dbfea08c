"""
ROS domain ids owned by one run at a time (pure Python, no rclpy).

Two runs on one DDS domain hear each other's samples: both "succeed" with nonsense.  So a run
leases its domain id for its lifetime: an exclusive ``flock`` on ``<lock dir>/domain-<id>.lock``
(default ``vsfuzzy-domains`` in the system's temporary folder, shared by every user of the
machine; ``VSFUZZY_LOCK_DIR`` overrides it, e.g. for runs whose ``TMPDIR`` differ).  The kernel
releases the lock when the process ends, however it ends, so a killed
run never leaves a domain taken.  The lock file holds the owner's pid, for the error message.

Every user of the machine leases from the same folder: it is made sticky and writable by all
(1777, whatever the umask; an existing folder of the user's with other modes is set to 1777), its
lock files are 0666, and a lock file another user made is opened without ``O_CREAT`` (which a
sticky folder refuses under ``fs.protected_regular``), read-only when it is not writable (``flock``
needs no write access).  A folder the user cannot write is a :class:`LeaseError`: one line naming
the path and what to do.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path
import random
import stat
import tempfile

__all__ = ['DomainBusy', 'DomainLease', 'LeaseError', 'lease_domain', 'VALID_DOMAINS', 'lock_dir']

VALID_DOMAINS = range(1, 102)  # the ids Fast DDS accepts on Linux (0 is the users' default)


class DomainBusy(RuntimeError):
    """The domain id asked for is leased by another process (the message names its pid)."""


class LeaseError(RuntimeError):
    """The lease folder or a lock file cannot be used by this user; the message says what to do."""


SHARED_DIR_MODE = 0o1777  # sticky, writable by every user
LOCK_FILE_MODE = 0o666


def lock_dir() -> Path:
    """Return the lease folder, made (or set, when it is the user's) sticky and writable by all."""
    path = Path(
        os.environ.get('VSFUZZY_LOCK_DIR') or Path(tempfile.gettempdir(), 'vsfuzzy-domains')
    )
    try:
        path.mkdir(parents=True, exist_ok=True)
        info = path.stat()
        if stat.S_IMODE(info.st_mode) != SHARED_DIR_MODE and info.st_uid == os.geteuid():
            os.chmod(path, SHARED_DIR_MODE)  # mkdir's mode is masked by the umask
    except OSError as exc:
        raise LeaseError(_advice(path, exc)) from None
    if not os.access(path, os.W_OK | os.X_OK):
        mode = stat.S_IMODE(path.stat().st_mode)
        raise LeaseError(
            f'the domain lease folder {path} (mode {mode:04o}, owner uid {path.stat().st_uid}) is '
            f'not writable by you: its owner (or root) runs `chmod 1777 {path}`; or every user '
            'sets VSFUZZY_LOCK_DIR to one shared folder of mode 1777'
        )
    return path


def _advice(path: Path, exc: OSError) -> str:
    return (
        f'cannot use the domain lease folder {path}: {exc.strerror}; set VSFUZZY_LOCK_DIR to a '
        'folder of mode 1777 shared by every user of the machine'
    )


def _open_lock(path: Path) -> int:
    """Open a lock file for flock: created 0666 when missing, read-only when not writable."""
    for _ in range(3):
        try:
            return os.open(path, os.O_RDWR)
        except FileNotFoundError:
            pass
        except PermissionError:
            try:
                return os.open(path, os.O_RDONLY)  # another user's lock file, not writable
            except OSError as exc:
                raise LeaseError(_advice(path, exc)) from None
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, LOCK_FILE_MODE)
        except FileExistsError:
            continue  # another run made it meanwhile: open it as it is
        except OSError as exc:
            raise LeaseError(_advice(path, exc)) from None
        os.fchmod(fd, LOCK_FILE_MODE)  # the umask masked the mode
        return fd
    raise LeaseError(f'cannot open the lock file {path}: it keeps appearing and vanishing')


class DomainLease:
    """One leased domain id; :meth:`release` (or the end of the process) frees it."""

    def __init__(self, domain_id: int) -> None:
        if domain_id not in VALID_DOMAINS:
            raise ValueError(f'ROS domain id {domain_id} is not in [1, 101]')
        self.id = domain_id
        self.path = lock_dir() / f'domain-{domain_id}.lock'
        fd = _open_lock(self.path)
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
        if os.fstat(fd).st_uid == os.geteuid():
            os.fchmod(fd, LOCK_FILE_MODE)  # a lock file of an older version: usable by all
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
        except OSError:
            pass  # read-only (another user's file): the lock holds, the pid is not written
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
