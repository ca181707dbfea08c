"""Domain leases: one run per ROS domain id on a machine, released however the owner ends."""

import os
import signal
import subprocess
import sys

import pytest
from vsfuzzy_ros.domains import DomainBusy, DomainLease, lease_domain


@pytest.fixture(autouse=True)
def private_lock_dir(tmp_path, monkeypatch):
    monkeypatch.setenv('VSFUZZY_LOCK_DIR', str(tmp_path / 'locks'))


def test_a_leased_domain_is_refused_naming_its_owner_until_released():
    first = DomainLease(17)
    with pytest.raises(
        DomainBusy, match=rf'ROS domain 17 is in use by another run \(pid {os.getpid()}\)'
    ):
        DomainLease(17)
    first.release()
    DomainLease(17).release()


def test_random_leases_never_repeat_and_avoid_the_users_domain():
    leases = [lease_domain(avoid=[5], seed=k) for k in range(100)]
    ids = [lease.id for lease in leases]
    assert len(set(ids)) == 100 and 5 not in ids and set(ids) <= set(range(1, 102))
    with pytest.raises(DomainBusy, match='every ROS domain id'):
        lease_domain(avoid=[5])
    for lease in leases:
        lease.release()


def test_a_killed_owner_frees_its_domain():
    holder = subprocess.Popen(
        [
            sys.executable,
            '-c',
            'import sys, time; from vsfuzzy_ros.domains import DomainLease; '
            'lease = DomainLease(23); print("held", flush=True); time.sleep(60)',
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=os.environ,
    )
    try:
        assert holder.stdout.readline().strip() == 'held'
        with pytest.raises(DomainBusy, match=f'pid {holder.pid}'):
            DomainLease(23)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    DomainLease(23).release()


def test_an_invalid_domain_id_is_refused():
    with pytest.raises(ValueError, match=r'not in \[1, 101\]'):
        DomainLease(0)
