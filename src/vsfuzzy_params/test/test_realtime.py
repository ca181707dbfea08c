"""The real-time settings: applied where permitted, refused with the reason where not."""

import os
import shutil
import subprocess
import sys
import threading

import pytest
from vsfuzzy_params.realtime import (
    apply_thread_settings,
    check_thread_settings,
    LatenessCounter,
    parse_cpus,
    RealtimeError,
    RealtimeSettings,
)


def test_cpu_lists_parse_as_taskset_writes_them():
    assert parse_cpus('') == ()
    assert parse_cpus('0,2-3, 5') == (0, 2, 3, 5)
    for bad in ('x', '3-1', '-1', '1-'):
        with pytest.raises(ValueError, match='realtime.cpus'):
            parse_cpus(bad)


def test_a_cpu_the_process_may_not_use_is_refused_naming_it():
    with pytest.raises(RealtimeError, match=r'CPU\(s\) \[4000\]'):
        check_thread_settings(RealtimeSettings(cpus=(4000,)))


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root or an rtprio limit here')
def test_sched_fifo_and_affinity_apply_to_the_calling_thread_only():
    cpu = min(os.sched_getaffinity(0))
    seen = {}

    def loop():
        seen['applied'] = apply_thread_settings(RealtimeSettings(priority=10, cpus=(cpu,)))
        seen['policy'] = os.sched_getscheduler(0)
        seen['cpus'] = os.sched_getaffinity(0)

    t = threading.Thread(target=loop)
    t.start()
    t.join()
    assert seen['policy'] == os.SCHED_FIFO and seen['cpus'] == {cpu}
    assert seen['applied'] == [f'CPUs [{cpu}]', 'SCHED_FIFO 10']
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # this thread untouched


PROBE = """
from vsfuzzy_params.realtime import apply_realtime, RealtimeError, RealtimeSettings
import sys
settings = RealtimeSettings(priority=80) if sys.argv[1] == 'fifo' else RealtimeSettings(
    lock_memory=True)
try:
    apply_realtime(settings)
except RealtimeError as exc:
    print(exc)
    raise SystemExit(3)
"""


@pytest.mark.skipif(
    not shutil.which('setpriv') or not shutil.which('prlimit'), reason='util-linux'
)
@pytest.mark.parametrize(
    'kind, expected',
    [
        ('fifo', 'needs CAP_SYS_NICE or an rtprio limit >= 80 (now 0'),
        ('mlock', 'needs CAP_IPC_LOCK or a memlock limit above the process size (now 64 KiB'),
    ],
)
def test_a_process_without_the_capability_or_the_limit_is_refused_with_the_fix(kind, expected):
    """A process as an unprivileged user has it: no CAP_SYS_NICE / CAP_IPC_LOCK, limits at 0."""
    res = subprocess.run(
        [
            'prlimit',
            '--rtprio=0',
            '--memlock=65536',
            'setpriv',
            '--bounding-set=-sys_nice,-ipc_lock',
            '--inh-caps=-sys_nice,-ipc_lock',
            sys.executable,
            '-c',
            PROBE,
            kind,
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 3, res.stderr
    assert expected in res.stdout, res.stdout


def test_the_lateness_counter_counts_cycles_beyond_its_threshold():
    c = LatenessCounter(threshold=0.001)
    for late in (0.0, 0.0005, 0.002, 0.010):
        c.record(late)
    assert c.figures() == {'cycles': 4, 'late_cycles': 2, 'max_lateness_ms': 10.0}
