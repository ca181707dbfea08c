"""
The tuner tests' shared helpers: a private PostgreSQL server in a namespace, a tune command.

``pg`` (a fixture) is a throwaway server (its own data and socket folders, fsync off, trust auth)
run as the postgres user in host A of two network namespaces, database ``tune``; it can be stopped
(``pg_ctl stop -m immediate``), its postmaster SIGKILLed, and started again on the same data.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path
import shutil
import signal
import subprocess
import tempfile
import time

import pytest
from vsfuzzy_bringup.netns import namespaces_available, TwoHosts
from vsfuzzy_ros.processes import executable_path

PORT = 55432


def postgres_bin() -> Path:
    found = sorted(glob.glob('/usr/lib/postgresql/*/bin/initdb'))
    assert found, 'PostgreSQL is not installed (scripts/setup installs it as root)'
    return Path(found[-1]).parent


class PrivatePostgres:
    """One PostgreSQL server of a test, in a namespace host; ``url``: its ``tune`` database."""

    def __init__(self, hosts: TwoHosts, base: Path) -> None:
        self.hosts, self.bin = hosts, postgres_bin()
        self.data, self.sockets = base / 'data', base / 'sockets'
        self.log = self.sockets / 'server.log'  # a folder the postgres user owns
        self.url = f'postgresql://postgres@{hosts.a.address}:{PORT}/tune'

    def run(self, *cmd: str, check: bool = True) -> subprocess.CompletedProcess:
        """Run a PostgreSQL tool as the postgres user inside host A."""
        res = subprocess.run(
            [*self.hosts.a.prefix, 'runuser', '-u', 'postgres', '--', *cmd],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert res.returncode == 0 or not check, res.stderr + res.stdout
        return res

    def init(self) -> None:
        """Make the cluster (trust auth, the two hosts' addresses allowed)."""
        self.run(str(self.bin / 'initdb'), '-D', str(self.data), '--auth=trust', '-U', 'postgres')
        with open(self.data / 'pg_hba.conf', 'a') as hba:
            hba.write('host all all 10.231.0.0/16 trust\n')

    def start(self, timeout: float = 60.0) -> None:
        """
        Start the server (waits until it accepts connections).

        After a SIGKILLed postmaster its backends may still hold the shared memory for a moment:
        the start is retried until ``timeout`` s.
        """
        options = (
            f"-c listen_addresses='{self.hosts.a.address}' -p {PORT} -k {self.sockets} "
            '-c fsync=off -c full_page_writes=off -c synchronous_commit=off'
        )
        command = [str(self.bin / 'pg_ctl'), '-D', str(self.data), '-o', options]
        deadline = time.monotonic() + timeout
        while True:
            res = self.run(*command, '-l', str(self.log), '-w', 'start', check=False)
            if res.returncode == 0:
                return
            assert time.monotonic() < deadline, res.stderr + res.stdout + self.log.read_text()
            time.sleep(0.5)

    def create_database(self) -> None:
        self.run(
            str(self.bin / 'createdb'), '-h', str(self.sockets), '-p', str(PORT), 'tune'
        )

    def stop_immediately(self) -> None:
        """``pg_ctl stop -m immediate``: every server process ends, no shutdown checkpoint."""
        self.run(str(self.bin / 'pg_ctl'), '-D', str(self.data), '-m', 'immediate', 'stop')

    def kill_postmaster(self) -> None:
        """SIGKILL the postmaster (its pid: the first line of postmaster.pid)."""
        pid = int((self.data / 'postmaster.pid').read_text().splitlines()[0])
        os.kill(pid, signal.SIGKILL)


@pytest.fixture
def pg(tmp_path):
    """Yield a private PostgreSQL server with a ``tune`` database, in host A of two hosts."""
    why = namespaces_available()
    if why:
        pytest.skip(why)  # network namespaces and a server of our own need root
    # The server runs as the postgres user: its folders must not be under pytest's (owner-only)
    # temporary folders.
    base = Path(tempfile.mkdtemp(prefix='vsfuzzy-pg-'))
    os.chmod(base, 0o755)
    for folder in (base / 'data', base / 'sockets'):
        folder.mkdir()
        shutil.chown(folder, 'postgres', 'postgres')
    try:
        with TwoHosts(tag=f'pg{os.getpid() % 10000}') as hosts:
            server = PrivatePostgres(hosts, base)
            server.init()
            server.start()
            try:
                server.create_database()
                yield server
            finally:
                server.run(
                    str(server.bin / 'pg_ctl'), '-D', str(server.data), '-m', 'immediate', 'stop',
                    check=False,
                )
    finally:
        shutil.rmtree(base, ignore_errors=True)


def _tune_command(out: Path, *args: str, prefix=(), jobs: int = 1) -> list[str]:
    return [
        *prefix,
        str(executable_path('vsfuzzy_tuning', 'tune')),
        '--law',
        'pid',
        '--jobs',
        str(jobs),
        '--no-robust',
        '--no-report',
        '--out',
        str(out),
        *args,
    ]


@pytest.fixture
def tune_command():
    """Return the tests' tune command (out, *args, prefix=(), jobs=1): PID, nominal, no report."""
    return _tune_command


class Processes:
    """A process's children, and a wait until processes have ended (a zombie has ended)."""

    @staticmethod
    def children(pid: int) -> list[tuple[int, str]]:
        """Return (pid, start) of every child of ``pid``, the start to tell a reused pid."""
        found = []
        for entry in Path('/proc').iterdir():
            if entry.name.isdigit():
                fields = Processes._stat(int(entry.name))
                if fields and int(fields[1]) == pid:
                    found.append((int(entry.name), fields[19]))
        return found

    @staticmethod
    def _stat(pid: int) -> list[str] | None:
        """Return /proc/PID/stat after the command (state, ppid, ...), None when there is none."""
        try:
            return (Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1]).split()
        except OSError:
            return None

    @staticmethod
    def start(pid: int) -> str:
        """Return when a process started (clock ticks after boot), to tell a reused pid."""
        fields = Processes._stat(pid)
        assert fields, f'no process {pid}'
        return fields[19]

    @staticmethod
    def alive(procs: list[tuple[int, str]]) -> list[int]:
        """Return the pids of ``procs`` (from :meth:`children`) still running (not zombies)."""
        left = []
        for pid, start in procs:
            fields = Processes._stat(pid)
            if fields and fields[19] == start and fields[0] != 'Z':
                left.append(pid)
        return left

    @staticmethod
    def wait_gone(procs: list[tuple[int, str]], timeout: float) -> float:
        """Return the s until every one of ``procs`` ended; AssertionError after ``timeout``."""
        t0 = time.monotonic()
        while Processes.alive(procs):
            assert time.monotonic() - t0 < timeout, f'still running: {Processes.alive(procs)}'
            time.sleep(0.05)
        return time.monotonic() - t0


@pytest.fixture
def processes():
    """Return the :class:`Processes` helpers."""
    return Processes


def error_lines(stderr: str) -> list[str]:
    """Return a tune command's stderr lines besides its header and progress bar."""
    lines = [line.split('\r')[-1].strip() for line in stderr.split('\n')]
    return [
        line
        for line in lines
        if line and not line.startswith(('tune ', '[')) and 'trials/min' not in line
    ]


@pytest.fixture
def stderr_lines():
    """Return a function giving a tune command's stderr lines besides header and progress."""
    return error_lines
