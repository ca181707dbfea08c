"""
A real-time loop, opt-in, as ``ros2_control_node`` offers one.

SCHED_FIFO, mlockall, CPU affinity and a frozen garbage collector, each refused with the reason
when the process may not have it (pure: no ROS).

The settings are the ``realtime.*`` parameters of the nodes that run a cycle (the hardware bridge's
loop, the controller in real-time timing).  They apply to the calling thread (scheduling and
affinity are per thread on Linux; memory locking and the collector are per process):

* ``realtime.priority`` 1..99: SCHED_FIFO at that priority (0: the default scheduler).  Needs
  CAP_SYS_NICE or an rtprio limit of at least the priority (``ulimit -r``, limits.conf);
* ``realtime.lock_memory``: mlockall(MCL_CURRENT | MCL_FUTURE), no page faults in the loop.
  Needs CAP_IPC_LOCK or a memlock limit above the process's size (``ulimit -l``);
* ``realtime.cpus``: the CPUs the thread may run on, as ``taskset -c`` writes them ("2", "0,2-3");
* ``realtime.freeze_gc``: every object alive at start moved out of the collector's reach
  (gc.freeze) and the automatic collector off: no collection pause in the loop.  Cyclic garbage
  made while running is not reclaimed, so this suits loops that make none (these do not).

Nothing is silently ignored: a setting that cannot be applied raises RealtimeError naming it, the
reason and the fix; the node stops at start-up with that line.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from dataclasses import dataclass
import errno
import gc
import os
import resource

from .spec import ParamSpec

__all__ = [
    'RealtimeError',
    'RealtimeSettings',
    'SPECS',
    'DEFAULTS',
    'apply_realtime',
    'apply_thread_settings',
    'apply_process_settings',
    'check_thread_settings',
    'parse_cpus',
    'LatenessCounter',
]

MCL_CURRENT, MCL_FUTURE = 1, 2
CYCLE_WORK = 20_000  # loop iterations of work per cycle in measure_loop

SPECS = (
    ParamSpec(
        'realtime.priority',
        'int',
        'SCHED_FIFO priority of the loop thread, 1..99 (0: the default scheduler); needs '
        'CAP_SYS_NICE or an rtprio limit',
        lo=0,
        hi=99,
        read_only=True,
    ),
    ParamSpec(
        'realtime.lock_memory',
        'bool',
        'mlockall the process (no page faults in the loop); needs CAP_IPC_LOCK or a memlock limit',
        read_only=True,
    ),
    ParamSpec(
        'realtime.cpus',
        'string',
        'CPUs of the loop thread as taskset -c writes them ("2", "0,2-3"; empty: any)',
        read_only=True,
    ),
    ParamSpec(
        'realtime.freeze_gc',
        'bool',
        "Freeze the garbage collector's objects and turn automatic collection off",
        read_only=True,
    ),
)
DEFAULTS = {
    'realtime.priority': 0,
    'realtime.lock_memory': False,
    'realtime.cpus': '',
    'realtime.freeze_gc': False,
}


class RealtimeError(RuntimeError):
    """A real-time setting this process may not have; the message says why and how to allow it."""


def parse_cpus(text: str) -> tuple[int, ...]:
    """Return the CPUs of a taskset-style list ("0,2-3"); ValueError naming the bad part."""
    cpus: set[int] = set()
    for part in (p.strip() for p in text.split(',') if p.strip()):
        lo, dash, hi = part.partition('-')
        try:
            a, b = int(lo), int(hi if dash else lo)
        except ValueError:
            raise ValueError(f"realtime.cpus: '{part}' is not a CPU number or range") from None
        if a < 0 or b < a or b > 4095:
            raise ValueError(f"realtime.cpus: '{part}' is not a valid range")
        cpus.update(range(a, b + 1))
    return tuple(sorted(cpus))


@dataclass(frozen=True)
class RealtimeSettings:
    priority: int = 0
    lock_memory: bool = False
    cpus: tuple[int, ...] = ()
    freeze_gc: bool = False

    @classmethod
    def from_parameters(cls, values) -> 'RealtimeSettings':
        return cls(
            int(values.get('realtime.priority', 0)),
            bool(values.get('realtime.lock_memory', False)),
            parse_cpus(values.get('realtime.cpus', '')),
            bool(values.get('realtime.freeze_gc', False)),
        )

    @property
    def active(self) -> bool:
        return bool(self.priority or self.lock_memory or self.cpus or self.freeze_gc)


def _libc():
    return ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)


def apply_realtime(settings: RealtimeSettings) -> list[str]:
    """
    Apply the settings to the calling thread and the process; return what was applied, in words.

    RealtimeError on the first one that cannot be had, nothing else changed after it.
    """
    return apply_thread_settings(settings) + apply_process_settings(settings)


def apply_thread_settings(settings: RealtimeSettings) -> list[str]:
    """Apply CPU affinity and SCHED_FIFO to the calling thread (RealtimeError when refused)."""
    done: list[str] = []
    if settings.cpus:
        available = os.sched_getaffinity(0)
        missing = sorted(set(settings.cpus) - available)
        if missing:
            raise RealtimeError(
                f'realtime.cpus: CPU(s) {missing} are not available to this process (it may run '
                f'on {sorted(available)})'
            )
        os.sched_setaffinity(0, settings.cpus)
        done.append(f'CPUs {list(settings.cpus)}')
    if settings.priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(settings.priority))
        except PermissionError:
            soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
            raise RealtimeError(
                f'realtime.priority: SCHED_FIFO {settings.priority} not permitted: needs '
                f'CAP_SYS_NICE or an rtprio limit >= {settings.priority} (now {soft}; ulimit '
                '-r, limits.conf rtprio)'
            ) from None
        except OSError as exc:
            if exc.errno == errno.EINVAL:
                raise RealtimeError(
                    f'realtime.priority: {settings.priority} is not a SCHED_FIFO priority here'
                ) from None
            raise RealtimeError(f'realtime.priority: {exc.strerror}') from None
        done.append(f'SCHED_FIFO {settings.priority}')
    return done


def apply_process_settings(settings: RealtimeSettings) -> list[str]:
    """Lock the process's memory and freeze the garbage collector (RealtimeError when refused)."""
    done: list[str] = []
    if settings.lock_memory:
        if _libc().mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
            limit = 'unlimited' if soft == resource.RLIM_INFINITY else f'{soft // 1024} KiB'
            raise RealtimeError(
                f'realtime.lock_memory: mlockall failed ({os.strerror(err)}): needs CAP_IPC_LOCK '
                f'or a memlock limit above the process size (now {limit}; ulimit -l, '
                'limits.conf memlock)'
            )
        done.append('memory locked')
    if settings.freeze_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
        done.append('garbage collector frozen')
    return done


def check_thread_settings(settings: RealtimeSettings) -> None:
    """
    Raise RealtimeError now if a thread could not get the settings (tried on a throwaway thread).

    What a node calls at start-up, before the loop thread that applies them exists.
    """
    import threading

    problem: list[BaseException] = []

    def probe() -> None:
        try:
            apply_thread_settings(settings)
        except RealtimeError as exc:
            problem.append(exc)

    t = threading.Thread(target=probe, name='realtime-probe')
    t.start()
    t.join()
    if problem:
        raise problem[0]


class LatenessCounter:
    """
    The lateness of a loop's cycles: how many, how many late, the largest.

    A cycle is late when it starts more than ``threshold`` s after its deadline.
    """

    def __init__(self, threshold: float) -> None:
        self.threshold = threshold
        self.cycles = 0
        self.late = 0
        self.max = 0.0

    def record(self, lateness: float) -> None:
        self.cycles += 1
        if lateness > self.threshold:
            self.late += 1
        if lateness > self.max:
            self.max = lateness

    def figures(self) -> dict:
        return {
            'cycles': self.cycles,
            'late_cycles': self.late,
            'max_lateness_ms': round(self.max * 1e3, 3),
        }


def measure_loop(period: float, seconds: float, settings: RealtimeSettings) -> dict:
    """
    Run a loop of absolute deadlines (clock_nanosleep-style sleeps to each) for ``seconds``.

    With ``settings`` applied first; return its lateness [s] per cycle and the involuntary
    context switches of the thread.  What ``scripts/bench --only rt`` measures.
    """
    import time

    applied = apply_realtime(settings)
    n = int(seconds / period)
    late = [0.0] * n
    before = resource.getrusage(resource.RUSAGE_THREAD).ru_nivcsw
    clock = time.monotonic
    deadline = clock() + period
    for k in range(n):
        now = clock()
        if deadline > now:
            time.sleep(deadline - now)
        late[k] = clock() - deadline
        deadline += period
        work = 0  # a cycle's work: about 0.7 ms of Python here, as a bridge's or a controller's
        for i in range(CYCLE_WORK):
            work += i
    switches = resource.getrusage(resource.RUSAGE_THREAD).ru_nivcsw - before
    return {'applied': applied, 'lateness': late, 'involuntary_switches': switches}


def probe_main() -> int:
    """Print a measured loop as JSON (what scripts/bench --only rt runs in a process)."""
    import json
    import sys

    seconds = float(sys.argv[1])
    rt = len(sys.argv) > 2 and sys.argv[2] == 'rt'
    settings = RealtimeSettings(80, True, (), True) if rt else RealtimeSettings()
    try:
        result = measure_loop(0.005, seconds, settings)
    except RealtimeError as exc:
        print(json.dumps({'error': str(exc)}))
        return 1
    print(json.dumps(result))
    return 0
