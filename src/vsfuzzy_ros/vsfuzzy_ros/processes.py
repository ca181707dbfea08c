"""
Start the project's nodes as separate OS processes and stop them cleanly.

Used by the experiment runner, the end-to-end tests and the benchmarks: each node runs exactly as
``ros2 run PACKAGE EXECUTABLE --ros-args --params-file FILE`` would run it, on a private
ROS_DOMAIN_ID, with its output in a log file.  Stopping sends SIGTERM (the nodes close cleanly, as
on Ctrl-C; a node still importing its modules ends silently, where a SIGINT would print a
KeyboardInterrupt Traceback), then SIGKILL after a timeout, so no test leaves a process behind.

A run ends whole however its runner ends:

* each node is started with ``PR_SET_PDEATHSIG`` = SIGTERM (Linux): when the runner dies, even by
  SIGKILL or the OOM killer, the kernel sends its nodes SIGTERM and they close as on Ctrl-C (the
  recorder closes its bag).  The signal follows the *thread* that started the node, so a group is
  started and stopped by one thread (the ``with`` block);
* :func:`exit_on_signals` (from ``vsfuzzy_ros.entry``) turns SIGINT, SIGTERM and SIGHUP into
  :class:`Interrupted` (a KeyboardInterrupt) in the runner, once: the ``with NodeGroup`` block
  then stops every node within :data:`INTERRUPT_STOP_S` (SIGTERM to all at once, SIGKILL to what
  is left) and the runner exits with :func:`signal_exit_code` (128 + the signal's number, the
  shell's convention).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import os
from pathlib import Path
import signal
import subprocess
import tempfile
import time
from typing import Any, Iterable, Mapping

import yaml

from .entry import exit_on_signals, Interrupted, RUNNER_SIGNALS, signal_exit_code

__all__ = [
    'NodeSpec',
    'NodeProcess',
    'NodeGroup',
    'executable_path',
    'write_params',
    'apply_network_defaults',
    'parent_death_signal',
    'DISCOVERY',
    'Interrupted',
    'exit_on_signals',
    'signal_exit_code',
    'INTERRUPT_STOP_S',
    'RUNNER_SIGNALS',
]

DISCOVERY = ('localhost', 'subnet')
# s an interrupted group takes at most to stop: SIGTERM to every node, SIGKILL after
# INTERRUPT_STOP_S - KILL_WAIT_S (a node closes in well under a second: its spin loop notices the
# signal within 0.1 s, then the recorder flushes and closes its bag), then the reaping.
INTERRUPT_STOP_S = 4.0
KILL_WAIT_S = 0.5


@functools.lru_cache(maxsize=1)
def _prctl():
    """Return libc's prctl (None where there is none: not Linux)."""
    import ctypes

    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def parent_death_signal():
    """Return a ``preexec_fn`` that asks for SIGTERM when the runner dies (None off Linux)."""
    prctl = _prctl()
    if prctl is None:
        return None
    pr_set_pdeathsig = 1  # <sys/prctl.h>
    parent = os.getpid()

    def preexec() -> None:
        # Runs in the child between fork and exec: no imports, no locks taken.
        prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent:  # the runner died before the request took effect
            os._exit(1)

    return preexec


def fastdds_profile() -> str | None:
    """Return the installed Fast DDS profile (vsfuzzy_ros/config/fastdds_profiles.xml) or None."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory('vsfuzzy_ros')) / 'config' / 'fastdds_profiles.xml'
    except (ImportError, LookupError, ValueError):
        return None
    return str(path) if path.exists() else None


def apply_network_defaults(env: dict, discovery: str | None = None) -> dict:
    """
    Set the discovery range and DDS profile of the processes an experiment starts.

    The user's ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_STATIC_PEERS are kept; LOCALHOST only when
    the user set neither (``discovery`` = 'localhost' | 'subnet' overrides).  A graph that may
    span hosts gets the project's Fast DDS profile (fast loss repair) unless the user named one;
    on one host nothing is lost (shared memory) and its heartbeats would only cost time (about
    15 % of the lock-step speed here).
    """
    if discovery is not None:
        if discovery not in DISCOVERY:
            raise ValueError(f"discovery must be one of {DISCOVERY}, got '{discovery}'")
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery.upper()
    elif not env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') and not env.get('ROS_STATIC_PEERS'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    across = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').upper() != 'LOCALHOST' or env.get(
        'ROS_STATIC_PEERS'
    )
    profile = fastdds_profile()
    if across and profile and not env.get('FASTRTPS_DEFAULT_PROFILES_FILE'):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    return env


def executable_path(package: str, executable: str) -> Path:
    """<prefix>/lib/<package>/<executable> from the ament index, as ``ros2 run`` looks it up."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / 'lib' / package / executable
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable '{executable}' in package '{package}' ({path})")
    return path


def write_params(params: Mapping[str, Any], path: Path) -> Path:
    """Return a ROS 2 parameter file for any node name (``/**``) with exact YAML types."""
    tree: dict[str, Any] = {}
    for name, value in params.items():
        node = tree
        parts = name.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        if isinstance(value, tuple):
            value = list(value)
        node[parts[-1]] = value
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': tree}}, sort_keys=False))
    return path


@dataclass
class NodeSpec:
    name: str  # label for logs and errors
    package: str
    executable: str
    params: Mapping[str, Any] = field(default_factory=dict)
    args: tuple[str, ...] = ()  # extra arguments before --ros-args
    prefix: tuple[
        str, ...
    ] = ()  # a command to run it under, e.g. ('ip', 'netns', 'exec', 'hostA')


class NodeProcess:
    """One running node."""

    def __init__(self, spec: NodeSpec, env: Mapping[str, str], log_dir: Path) -> None:
        self.spec = spec
        self.log_path = log_dir / f'{spec.name}.log'
        cmd = [*spec.prefix, str(executable_path(spec.package, spec.executable)), *spec.args]
        if spec.params:
            params_file = write_params(spec.params, log_dir / f'{spec.name}.params.yaml')
            cmd += ['--ros-args', '--params-file', str(params_file)]
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(
            cmd,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=dict(env),
            start_new_session=True,
            preexec_fn=parent_death_signal(),
        )

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout=timeout)

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the node's process group (nothing when it has ended)."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float = 10.0) -> int:
        """SIGTERM, then SIGKILL after ``timeout`` s; returns the exit code."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def tail(self, lines: int = 15) -> str:
        return '\n'.join(self.log().splitlines()[-lines:])


class NodeGroup:
    """Several nodes on one private domain; a context manager that always stops them all."""

    def __init__(
        self,
        specs: Iterable[NodeSpec],
        *,
        domain_id: int,
        log_dir: Path | None = None,
        env: Mapping[str, str] | None = None,
        discovery: str | None = None,
    ) -> None:
        self.specs = list(specs)
        self.domain_id = domain_id
        self._tmp = None
        if log_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix='vsfuzzy-nodes-')
            log_dir = Path(self._tmp.name)
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.env['ROS_DOMAIN_ID'] = str(domain_id)
        apply_network_defaults(self.env, discovery)
        self.env['ROS_LOG_DIR'] = str(self.log_dir / 'ros')
        self.env['PYTHONUNBUFFERED'] = '1'
        self.procs: dict[str, NodeProcess] = {}

    def __enter__(self) -> 'NodeGroup':
        try:
            for spec in self.specs:
                self.procs[spec.name] = NodeProcess(spec, self.env, self.log_dir)
        except KeyboardInterrupt:
            self.stop_now()
            raise
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self.stop_now()
            return
        try:
            self.stop()
        except KeyboardInterrupt:  # interrupted while stopping: the rest at once
            self.stop_now()
            raise

    def __getitem__(self, name: str) -> NodeProcess:
        return self.procs[name]

    def wait_for(self, name: str, timeout: float, *, poll: float = 0.05) -> int:
        """Wait for ``name`` to exit; raises RuntimeError naming any other node that dies first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            code = self.procs[name].returncode
            if code is not None:
                return code
            for other, proc in self.procs.items():
                if other != name and proc.returncode not in (None, 0):
                    raise RuntimeError(
                        f'node {other} failed with exit code {proc.returncode}:\n{proc.tail()}'
                    )
            time.sleep(poll)
        raise TimeoutError(
            f'node {name} did not finish within {timeout} s:\n{self.procs[name].tail()}'
        )

    def stop(self) -> dict[str, int]:
        """Stop the nodes one after the other (the last started first); returns the exit codes."""
        codes = {name: proc.stop() for name, proc in reversed(list(self.procs.items()))}
        self._cleanup()
        return codes

    def stop_now(self, bound: float = INTERRUPT_STOP_S) -> dict[str, int]:
        """
        Stop every node within ``bound`` seconds: SIGTERM to all at once, SIGKILL to the rest.

        For an interrupted run: the nodes close in parallel (the recorder its bag), and one that
        hangs on the way out is killed instead of holding the runner up.
        """
        procs = list(self.procs.values())
        for proc in reversed(procs):
            proc.signal(signal.SIGTERM)
        deadline = time.monotonic() + max(bound - KILL_WAIT_S, 0.0)
        for proc in procs:
            try:
                proc.proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                proc.signal(signal.SIGKILL)
        codes = {name: proc.stop(timeout=KILL_WAIT_S) for name, proc in self.procs.items()}
        self._cleanup()
        return codes

    def _cleanup(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
