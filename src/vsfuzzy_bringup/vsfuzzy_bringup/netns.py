"""
Two "hosts" on one machine: network namespaces joined by a veth pair, optionally lossy.

    with TwoHosts(loss_percent=2.0) as hosts:
        NodeSpec(..., prefix=hosts.a.prefix)      # runs the node inside host A

Each host has its loopback and one end of the veth pair (addresses 10.231.N.1 and .2, N from the
process id so parallel runs do not collide), a multicast route for DDS discovery, and, with
``loss_percent``, an nftables rule that drops that share of the datagrams arriving over the veth
(``numgen random``; on input, so the sender sees no error, as with a lossy cable).  Needs root (or
CAP_NET_ADMIN), ``ip`` and, for loss, ``nft``.  Everything is removed on exit.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import shutil
import subprocess

__all__ = ['Host', 'TwoHosts', 'namespaces_available']


def _run(*cmd: str) -> str:
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=20)
    if res.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)}: {res.stderr.strip() or res.stdout.strip()}')
    return res.stdout


def namespaces_available(loss: bool = False) -> str:
    """'' when two hosts can be made here, else why not."""
    if os.geteuid() != 0:
        return 'network namespaces need root (CAP_NET_ADMIN)'
    for tool in ('ip',) + (('nft',) if loss else ()):
        if shutil.which(tool) is None:
            return f"'{tool}' is not installed"
    return ''


@dataclass
class Host:
    name: str
    address: str
    device: str

    @property
    def prefix(self) -> tuple[str, ...]:
        return ('ip', 'netns', 'exec', self.name)

    def dropped(self) -> int:
        """Datagrams the loss rule dropped so far."""
        out = _run(
            'ip', 'netns', 'exec', self.name, 'nft', 'list', 'table', 'inet', 'vsfuzzy_loss'
        )
        for line in out.splitlines():
            if 'counter packets' in line:
                return int(line.split('counter packets')[1].split()[0])
        return 0


class TwoHosts:
    def __init__(self, loss_percent: float = 0.0, tag: str | None = None) -> None:
        if not 0.0 <= loss_percent < 100.0:
            raise ValueError('loss_percent must be in [0, 100)')
        n = os.getpid() % 250 + 1
        tag = tag or f'{os.getpid()}'
        self.loss_percent = loss_percent
        self.a = Host(f'vsfz{tag}a', f'10.231.{n}.1', f'vz{tag}a')
        self.b = Host(f'vsfz{tag}b', f'10.231.{n}.2', f'vz{tag}b')

    def __enter__(self) -> 'TwoHosts':
        try:
            for h in (self.a, self.b):
                _run('ip', 'netns', 'add', h.name)
            _run('ip', 'link', 'add', self.a.device, 'type', 'veth', 'peer', 'name', self.b.device)
            for h in (self.a, self.b):
                ns = ('ip', '-n', h.name)
                _run('ip', 'link', 'set', h.device, 'netns', h.name)
                _run(*ns, 'addr', 'add', f'{h.address}/24', 'dev', h.device)
                _run(*ns, 'link', 'set', h.device, 'up')
                _run(*ns, 'link', 'set', 'lo', 'up')
                _run(*ns, 'route', 'add', '224.0.0.0/4', 'dev', h.device)
                if self.loss_percent > 0:
                    per_mille = int(round(self.loss_percent * 10))
                    nft = ('ip', 'netns', 'exec', h.name, 'nft')
                    _run(*nft, 'add', 'table', 'inet', 'vsfuzzy_loss')
                    _run(
                        *nft,
                        'add',
                        'chain',
                        'inet',
                        'vsfuzzy_loss',
                        'input',
                        '{ type filter hook input priority 0; }',
                    )
                    _run(
                        *nft,
                        'add',
                        'rule',
                        'inet',
                        'vsfuzzy_loss',
                        'input',
                        'iifname',
                        h.device,
                        'numgen',
                        'random',
                        'mod',
                        '1000',
                        '<',
                        str(per_mille),
                        'counter',
                        'drop',
                    )
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        for h in (self.a, self.b):
            subprocess.run(('ip', 'netns', 'del', h.name), capture_output=True, timeout=20)
