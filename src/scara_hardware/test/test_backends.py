"""The registry of backends: installed ones load as Backend classes, an unknown one is refused."""

import os
import subprocess

import pytest
from scara_hardware import backends
from scara_hardware.interface import Backend
from vsfuzzy_ros.processes import executable_path
from vsfuzzy_ros.testing import fresh_domain_ids


@pytest.mark.parametrize('name', backends.available())
def test_every_installed_backend_is_a_backend_class(name):
    cls = backends.load(name)
    assert issubclass(cls, Backend) and not getattr(cls, '__abstractmethods__', None)


def test_an_unknown_backend_is_refused_naming_the_installed_ones():
    with pytest.raises(backends.UnknownBackend) as info:
        backends.load('no_such_bus')
    installed = ', '.join(backends.available()) or 'none'
    assert f"backend 'no_such_bus' is not installed (installed: {installed};" in str(info.value)


def test_the_bridge_with_an_unknown_backend_exits_2_with_one_line():
    res = subprocess.run(
        [str(executable_path('scara_hardware', 'hardware_bridge')), '--ros-args',
         '-p', 'backend:=no_such_bus'],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, 'ROS_DOMAIN_ID': str(next(fresh_domain_ids()))},
    )
    out = (res.stderr + res.stdout).strip()
    assert res.returncode == 2, out
    assert "backend 'no_such_bus' is not installed" in out and len(out.splitlines()) == 1, out
