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


# ---- leases for every user of the machine ------------------------------------------------------

NOBODY = 65534


@pytest.fixture
def shared_dir(monkeypatch):
    """Return a lock folder another user can reach (tmp_path's parents are root's, 0700)."""
    import shutil
    import tempfile

    parent = tempfile.mkdtemp(prefix='vsfuzzy-leases-')
    os.chmod(parent, 0o755)
    monkeypatch.setenv('VSFUZZY_LOCK_DIR', os.path.join(parent, 'locks'))
    yield os.path.join(parent, 'locks')
    shutil.rmtree(parent, ignore_errors=True)


def _as_nobody(action: str) -> str:
    """
    Run ``action`` (Python source, its value printed) in a forked child with nobody's uid/gid.

    A fork, not a new interpreter: this machine's Python may live where nobody cannot read it;
    the lease code runs as the other user all the same (its files, its permissions).
    """
    if os.geteuid() != 0:
        pytest.skip('a second user needs root (setuid to nobody)')
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        os.close(read)
        try:
            os.setgroups([])
            os.setgid(NOBODY)
            os.setuid(NOBODY)
            namespace = {'DomainLease': DomainLease, 'lease_domain': lease_domain}
            out = str(eval(action, namespace))  # noqa: S307 - the test's own source
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            out = f'{type(exc).__name__}: {exc}'
        os.write(write, out.encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as f:
        out = f.read()
    os.waitpid(pid, 0)
    return out


def _mode(path) -> int:
    return os.stat(path).st_mode & 0o7777


def test_the_lease_folder_is_1777_and_lock_files_0666_whatever_the_umask(shared_dir):
    old = os.umask(0o077)
    try:
        DomainLease(17).release()
    finally:
        os.umask(old)
    assert _mode(shared_dir) == 0o1777
    assert _mode(os.path.join(shared_dir, 'domain-17.lock')) == 0o666


def test_a_folder_and_lock_files_of_an_older_version_are_made_usable_by_all(shared_dir):
    os.makedirs(shared_dir, mode=0o755)
    os.chmod(shared_dir, 0o755)
    lock = os.path.join(shared_dir, 'domain-17.lock')
    with open(lock, 'w') as f:
        f.write('1\n')
    os.chmod(lock, 0o644)
    DomainLease(17).release()
    assert _mode(shared_dir) == 0o1777 and _mode(lock) == 0o666


def test_a_second_user_leases_after_root_and_is_refused_while_root_holds_it(shared_dir):
    DomainLease(17).release()  # root first: folder and lock file made by root
    assert _as_nobody('DomainLease(17).id') == '17'
    held = DomainLease(17)
    try:
        out = _as_nobody('DomainLease(17).id')
        assert out == f'DomainBusy: ROS domain 17 is in use by another run (pid {os.getpid()})'
    finally:
        held.release()
    # The other user's new lock file is root's to use too, and a random lease works as nobody.
    assert _as_nobody('DomainLease(18).id') == '18'
    assert os.stat(os.path.join(shared_dir, 'domain-18.lock')).st_uid == NOBODY
    DomainLease(18).release()
    assert _as_nobody('lease_domain(seed=1).id').isdigit()


def test_another_users_read_only_lock_file_still_excludes(shared_dir):
    os.makedirs(shared_dir)
    os.chmod(shared_dir, 0o1777)
    lock = os.path.join(shared_dir, 'domain-19.lock')
    with open(lock, 'w') as f:
        f.write('1\n')
    os.chmod(lock, 0o644)  # root's, not writable by nobody (another user's older lock file)
    holder = subprocess.Popen(
        [
            sys.executable,
            '-c',
            'import time; from vsfuzzy_ros.domains import DomainLease; '
            'lease = DomainLease(19); print("held", flush=True); time.sleep(60)',
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=os.environ,
    )
    try:
        assert holder.stdout.readline().strip() == 'held'
        assert _as_nobody('DomainLease(19).id').startswith('DomainBusy: ROS domain 19 is in use')
    finally:
        holder.kill()
        holder.wait()
    os.chmod(lock, 0o644)
    assert _as_nobody('DomainLease(19).id') == '19'  # read-only: flock needs no write access


def test_a_lease_folder_the_user_cannot_write_is_one_line_naming_it(shared_dir):
    os.makedirs(shared_dir)
    os.chmod(shared_dir, 0o755)  # root's, an older version's mode
    out = _as_nobody('DomainLease(20).id')
    assert out.startswith(f'LeaseError: the domain lease folder {shared_dir} (mode 0755')
    assert f'chmod 1777 {shared_dir}' in out and '\n' not in out
