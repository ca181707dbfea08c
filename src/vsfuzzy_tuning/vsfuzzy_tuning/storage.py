"""
The tuner's Optuna storages: opened with bounded waits, checked, watched, and reclaimed.

A journal file (a path) takes a ``flock`` lock, which the kernel releases when its holder dies
(no stale lock file to wait out); a database URL (``postgresql://``, ``sqlite:///``) is an
``RDBStorage`` with Optuna's trial heartbeat and, for PostgreSQL, bounded connection waits (connect
5 s, TCP keep-alive and user timeout 10 s, statement 10 s, a connection tested before each use).

Every trial says who runs it (user attribute ``worker``: machine, process id, process start) and
beats while it runs (Optuna's heartbeat on a database, a ``heartbeat`` user attribute, wall-clock
s, on a journal, every HEARTBEAT_S).  :func:`reclaim` fails the RUNNING trials of a process that
is gone: at once when it ran on this machine, after GRACE_S without a beat when it ran elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import fcntl
import logging
import os
from pathlib import Path
import socket
import threading
import time
import warnings

__all__ = [
    'HEARTBEAT_S',
    'GRACE_S',
    'StorageError',
    'database_url',
    'storage_for',
    'check_storage',
    'failure_reason',
    'owner',
    'Heartbeat',
    'Reclaimed',
    'reclaim',
]

HEARTBEAT_S = 5  # s between two beats of a running trial (Optuna's heartbeat: an integer)
GRACE_S = 30  # s without a beat after which a trial of another machine is abandoned
PG_CONNECT_ARGS = {
    'connect_timeout': 5,  # s
    'keepalives': 1,
    'keepalives_idle': 5,  # s
    'keepalives_interval': 2,  # s
    'keepalives_count': 2,
    'tcp_user_timeout': 10000,  # ms: unacknowledged data on a dead link
    'options': '-c statement_timeout=10000',  # ms
}


class StorageError(ValueError):
    """A storage that cannot be used; the message is one line a user can act on."""


def database_url(url: str) -> str:
    """
    Return a storage URL with this project's PostgreSQL driver (psycopg2, pinned).

    ``postgresql://`` names no driver and SQLAlchemy 2.1 picks psycopg 3 for it, which is not
    installed; ``postgresql+DRIVER://`` is kept as given.
    """
    if url.startswith(('postgresql://', 'postgres://')):
        return 'postgresql+psycopg2://' + url.split('://', 1)[1]
    return url


def engine_kwargs(url: str) -> dict:
    """Return the SQLAlchemy engine options: a tested connection, bounded waits on PostgreSQL."""
    kwargs: dict = {'pool_pre_ping': True}
    if database_url(url).startswith('postgresql+psycopg2://'):
        kwargs['connect_args'] = dict(PG_CONNECT_ARGS)
    return kwargs


class FlockLock:
    """
    The journal's lock: ``flock`` on FILE.flock, released by the kernel when its holder ends.

    One holder per process at a time (a thread lock around it); blocking, as Optuna's own locks.
    """

    def __init__(self, journal: str) -> None:
        self._path = journal + '.flock'
        self._thread_lock = threading.Lock()
        self._fd: int | None = None

    def acquire(self) -> bool:
        """Take the lock (blocks while another process writes the journal)."""
        self._thread_lock.acquire()
        try:
            fd = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except BaseException:
                os.close(fd)
                raise
        except BaseException:
            self._thread_lock.release()
            raise
        self._fd = fd
        return True

    def release(self) -> None:
        """Give the lock back."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)
            self._thread_lock.release()


def _no_retry_notes(record) -> bool:
    """Drop Optuna's note that it retries a failed query: the failure is said once, after."""
    return not str(record.msg).startswith('Caught an error from sqlalchemy')


def storage_for(url: str, heartbeat: tuple[int, int] = (HEARTBEAT_S, GRACE_S)):
    """
    Return the Optuna storage: a journal file (a path), or a database URL (``sqlite:///...``).

    ``heartbeat``: (interval, grace period) in s of a database storage's trial heartbeat.
    """
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if '://' not in url:
        path = str(url)
        return optuna.storages.JournalStorage(JournalFileBackend(path, lock_obj=FlockLock(path)))
    rdb_log = logging.getLogger('optuna.storages._rdb.storage')
    if _no_retry_notes not in rdb_log.filters:
        rdb_log.addFilter(_no_retry_notes)
    from sqlalchemy.exc import IntegrityError

    for attempt in range(3):
        try:
            with warnings.catch_warnings():  # the heartbeat is an "experimental" argument
                warnings.simplefilter('ignore')
                return optuna.storages.RDBStorage(
                    database_url(url),
                    engine_kwargs=engine_kwargs(url),
                    heartbeat_interval=heartbeat[0],
                    grace_period=heartbeat[1],
                )
        except IntegrityError:  # another process made the tables at the same moment
            if attempt == 2:
                raise
            time.sleep(0.5)


def check_storage(url: str) -> None:
    """
    Raise StorageError (one line) unless ``url`` is a usable storage.

    A journal file path whose folder can be written, or a database URL with a known scheme, an
    installed driver and a server that answers (checked with one connection).
    """
    if '://' not in url:
        folder = Path(url).expanduser().resolve().parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise StorageError(
                f'storage {url}: the folder {folder} does not exist or is read-only'
            )
        return
    import sqlalchemy
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError, SQLAlchemyError

    try:
        engine = sqlalchemy.create_engine(database_url(url), **engine_kwargs(url))
    except NoSuchModuleError:
        raise StorageError(
            f"storage {url}: unknown database scheme '{url.split('://')[0]}' (a journal file "
            'path, sqlite:///FILE or postgresql://USER@HOST:PORT/DB)'
        ) from None
    except ArgumentError as exc:
        raise StorageError(f'storage {url}: not a database URL ({exc})') from None
    except ImportError as exc:
        raise StorageError(
            f'storage {url}: its database driver is not installed ({exc.name or exc}; for '
            'PostgreSQL: psycopg2-binary)'
        ) from None
    try:
        with engine.connect():
            pass
    except SQLAlchemyError as exc:
        raise StorageError(f'storage {url}: cannot connect: {first_line(exc)}') from None
    finally:
        engine.dispose()


def first_line(exc: BaseException) -> str:
    """Return the first line of what an exception (or the driver's error under it) says."""
    text = str(getattr(exc, 'orig', None) or exc).strip()
    return (text.splitlines() or [type(exc).__name__])[0].strip()


def failure_reason(exc: BaseException) -> str | None:
    """
    Return one line saying why the storage failed, or None for an error that is not its.

    A database error (Optuna's StorageInternalError, SQLAlchemy's errors: the driver's first
    line), or an OSError of a journal file.
    """
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    seen: BaseException | None = exc
    while seen is not None:
        if isinstance(seen, SQLAlchemyError):
            return first_line(seen)
        if isinstance(seen, OSError):
            return f'{seen.strerror or seen}' + (f': {seen.filename}' if seen.filename else '')
        seen = seen.__cause__
    if isinstance(exc, optuna.exceptions.StorageInternalError):
        return first_line(exc)
    return None


def _machine() -> str:
    try:
        boot = Path('/proc/sys/kernel/random/boot_id').read_text().strip()
    except OSError:
        boot = '?'
    return f'{socket.gethostname()}/{boot}'


def _started(pid: int) -> int | None:
    """Return a process's start (clock ticks after boot), None when there is none."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    return int(stat.rsplit(')', 1)[1].split()[19])


def owner() -> dict:
    """Return who this process is: machine (host name and boot), pid, start, and its command."""
    return {
        'machine': _machine(),
        'pid': os.getpid(),
        'start': _started(os.getpid()),
        'command': os.getppid(),  # the tune command that spawned this worker
    }


def _alive_here(who: dict) -> bool | None:
    """Return whether the owner's process lives (this machine), None when it ran elsewhere."""
    if who.get('machine') != _machine():
        return None
    return _started(int(who['pid'])) == who.get('start')


class Heartbeat:
    """
    Beats for one running trial every HEARTBEAT_S in a thread; ``failed`` says why it stopped.

    A beat that fails (the storage is gone) ends the thread quietly: the worker's next storage
    call reports the failure.
    """

    def __init__(self, study, trial) -> None:
        self.failed: str | None = None
        self._stop = threading.Event()
        storage = study._storage
        trial_id = trial._trial_id
        if is_database(study):
            self._beat = lambda: storage.record_heartbeat(trial_id)
        else:
            self._beat = lambda: storage.set_trial_user_attr(trial_id, 'heartbeat', time.time())
        self._beat()
        self._thread = threading.Thread(target=self._run, daemon=True, name='heartbeat')
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                self._beat()
            except Exception as exc:  # noqa: BLE001 - the storage failed: said by the worker
                self.failed = failure_reason(exc) or repr(exc)
                return

    def stop(self) -> None:
        """End the beats (before the trial is told)."""
        self._stop.set()
        self._thread.join(timeout=2.0)  # a beat stuck on a dead server is not waited for


@dataclass
class Reclaimed:
    """What :func:`reclaim` did: the trials failed, the ones left to live processes."""

    failed: list[int] = field(default_factory=list)
    running: dict[int, str] = field(default_factory=dict)  # number -> where it runs


def is_database(study) -> bool:
    """Return whether a study lives in a database (Optuna's RDBStorage, with its heartbeat)."""
    from optuna.storages import RDBStorage

    storage = study._storage
    return isinstance(getattr(storage, '_backend', storage), RDBStorage)


def _silent_for(trial, now: float) -> float:
    """Return s since a trial's last sign of life (its heartbeat attribute, else its start)."""
    beat = trial.user_attrs.get('heartbeat')
    if beat is None and trial.datetime_start is not None:
        beat = trial.datetime_start.timestamp()
    return now - beat if beat is not None else float('inf')


def reclaim(study, grace: float = GRACE_S) -> Reclaimed:
    """
    Fail the RUNNING trials whose process is gone; return them and the ones still under way.

    Gone: its process on this machine has ended (or it is of an earlier boot); a trial of another
    machine once its heartbeat is ``grace`` s old (a database: Optuna's ``fail_stale_trials``, the
    storage's own grace period); a trial that never said who runs it once it started ``grace`` s
    ago.
    """
    import optuna
    from optuna.exceptions import UpdateFinishedTrialError

    database = is_database(study)
    if database:
        with warnings.catch_warnings():  # "experimental"
            warnings.simplefilter('ignore')
            optuna.storages.fail_stale_trials(study)
    states = optuna.trial.TrialState
    result, now = Reclaimed(), time.time()
    for t in study.get_trials(deepcopy=False, states=(states.RUNNING,)):
        who = t.user_attrs.get('worker')
        alive = _alive_here(who) if who else None
        if who is None or (alive is None and not database):
            gone = _silent_for(t, now) > grace
        else:
            gone = alive is False
        if not gone:
            where = f"{who['machine'].split('/')[0]} pid {who['pid']}" if who else 'unknown'
            result.running[t.number] = where
            continue
        try:
            study.tell(t.number, state=states.FAIL)
            result.failed.append(t.number)
        except (UpdateFinishedTrialError, RuntimeError, ValueError):
            pass  # another process failed it first
    return result
