"""
Start the project's nodes as separate OS processes and stop them cleanly.

Used by the experiment runner, the end-to-end tests and the benchmarks: each node runs exactly as
``ros2 run PACKAGE EXECUTABLE --ros-args --params-file FILE`` would run it, on a private
ROS_DOMAIN_ID, with its output in a log file.  Stopping sends SIGINT (the nodes close cleanly),
then SIGTERM, then SIGKILL, each after a timeout, so no test leaves a process behind.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import tempfile
import time
from typing import Any, Iterable, Mapping

import yaml

__all__ = [
    'NodeSpec',
    'NodeProcess',
    'NodeGroup',
    'executable_path',
    'write_params',
    'apply_network_defaults',
    'DISCOVERY',
]

DISCOVERY = ('localhost', 'subnet')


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
            cmd, stdout=self._log, stderr=subprocess.STDOUT, env=dict(env), start_new_session=True
        )

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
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
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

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
        codes = {name: proc.stop() for name, proc in reversed(list(self.procs.items()))}
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        return codes
