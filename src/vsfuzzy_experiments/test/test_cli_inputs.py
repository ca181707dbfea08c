"""
Every command-line value is checked before anything starts.

One line naming the option or the parameter and its valid range, exit code 2, never a traceback
(the fault campaign's cases).
"""

from pathlib import Path
import subprocess
import sys

import pytest
from vsfuzzy_ros.processes import executable_path

SAMPLE = Path(__file__).resolve().parents[3] / 'bags' / 'sample' / 'square_200_vsfuzzy'


def params_file(tmp_path, content: bytes, name='params.yaml'):
    path = tmp_path / name
    path.write_bytes(content)
    return str(path)


def big_params(tmp_path, megabytes: int):
    """Return a parameter file of ``megabytes`` MB (a long list of gains)."""
    line = b'      - 1.0\n'
    head = b'/**:\n  ros__parameters:\n    pid:\n      kp:\n'
    return params_file(tmp_path, head + line * (megabytes * 1_000_000 // len(line)), 'big.yaml')


def fifo(tmp_path):
    import os

    path = tmp_path / 'params.fifo'
    os.mkfifo(path)
    return str(path)


def scenario(tmp_path, text):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    return str(path)


def cli(command, *args):
    """Return the installed console entry point, as ``ros2 run vsfuzzy_experiments`` runs it."""
    return [str(executable_path('vsfuzzy_experiments', command)), *args]


CASES = {
    'path: circle': (
        lambda t: cli('experiment', scenario(t, 'name: bad\nplanner: {path: circle}\n')),
        "'circle' is not one of",
    ),
    'payload_mass: -3': (
        lambda t: cli('experiment', scenario(t, 'name: bad\nsim: {payload_mass: -3}\n')),
        'payload_mass',
    ),
    '--speed 9000': (
        lambda t: cli('experiment', 'square_200', '--speed', '9000'),
        'above its limit',
    ),
    '--speed 1e6': (
        lambda t: cli('experiment', 'square_200', '--speed', '1e6'),
        'outside the valid range',
    ),
    '--payload nan': (lambda t: cli('experiment', 'square_200', '--payload', 'nan'), '--payload'),
    '--payload -3': (lambda t: cli('experiment', 'square_200', '--payload', '-3'), '--payload'),
    '--live-wait -1': (
        lambda t: cli('experiment', 'square_200', '--live', '--live-wait', '-1'),
        '--live-wait',
    ),
    '--board nonsense': (
        lambda t: cli('experiment', 'square_200', '--hardware', '--board', 'nonsense'),
        'HOST:PORT',
    ),
    '--board host:99999': (
        lambda t: cli('experiment', 'square_200', '--hardware', '--board', 'h:99999'),
        '[1, 65535]',
    ),
    '--controller-params 50 MB': (
        lambda t: cli('experiment', 'square_200', '--controller-params', big_params(t, 50)),
        'larger than 1024 KiB',
    ),
    '--controller-params 5 MB': (
        lambda t: cli('experiment', 'square_200', '--controller-params', big_params(t, 5)),
        'larger than 1024 KiB',
    ),
    '--controller-params not UTF-8': (
        lambda t: cli(
            'experiment',
            'square_200',
            '--controller-params',
            params_file(t, b'/**:\n  ros__parameters:\n    controller: vsfuzzy\xff\n'),
        ),
        'is not UTF-8 text (byte 47: 0xff)',
    ),
    '--controller-params nested 100 deep': (
        lambda t: cli(
            'experiment',
            'square_200',
            '--controller-params',
            params_file(t, b'/**:\n  ros__parameters:\n    ' + b'{a: ' * 100 + b'1' + b'}' * 100),
        ),
        'nested',
    ),
    '--controller-params a FIFO (would block)': (
        lambda t: cli('experiment', 'square_200', '--controller-params', fifo(t)),
        'is not a regular file',
    ),
    'scenario of 5 MB': (
        lambda t: cli('experiment', big_params(t, 5)),
        'larger than 1024 KiB',
    ),
    '--controller-params PID gains for vsfuzzy': (
        lambda t: cli(
            'experiment',
            'square_200',
            '--controller-params',
            params_file(
                t,
                b'/**:\n  ros__parameters:\n    controller: vsfuzzy\n'
                b'    pid: {kp: [1.0, 2.0], ki: [0.5, 0.5]}\n',
            ),
        ),
        'pid.ki, pid.kp not used by the vsfuzzy law',
    ),
    'play --start 1e300': (
        lambda t: [
            sys.executable,
            '-m',
            'vsfuzzy_bag.play',
            str(SAMPLE),
            '--start',
            '1e300',
        ],
        'outside the valid range',
    ),
    'play --rate nan': (
        lambda t: [sys.executable, '-m', 'vsfuzzy_bag.play', str(SAMPLE), '--rate', 'nan'],
        'outside the valid range',
    ),
    'analyse -o FILE': (
        lambda t: [
            sys.executable,
            '-m',
            'vsfuzzy_analysis.analyse_cli',
            str(SAMPLE),
            '-o',
            str(t / 'pytest-file'),
        ],
        'is not a directory',
    ),
    'pid.kp:=[1e400,1.0]': (
        lambda t: [
            str(executable_path('vsfuzzy_controller', 'controller')),
            '--ros-args',
            '-p',
            'pid.kp:=[1e400,1.0]',
        ],
        'invalid ROS arguments',
    ),
    'unknown -p': (
        lambda t: [
            str(executable_path('path_planner', 'planner')),
            '--ros-args',
            '-p',
            'v_maxx:=0.3',
        ],
        "did you mean 'v_max'",
    ),
    'record -p': (
        lambda t: [
            str(executable_path('vsfuzzy_experiments', 'record')),
            '-o',
            str(t / 'bag'),
            '--ros-args',
            '-p',
            'use_sim_tme:=true',
        ],
        "did you mean 'use_sim_time'",
    ),
    'sim -p payload_mass:=-3': (
        lambda t: [
            str(executable_path('scara_sim', 'sim')),
            '--ros-args',
            '-p',
            'payload_mass:=-3.0',
        ],
        'payload_mass',
    ),
}


@pytest.mark.parametrize('case', list(CASES))
def test_bad_values_are_one_clear_line_and_exit_2(tmp_path, case):
    (tmp_path / 'pytest-file').write_text('not a directory')
    make, expected = CASES[case]
    res = subprocess.run(make(tmp_path), capture_output=True, text=True, timeout=60, cwd=tmp_path)
    out = res.stdout + res.stderr
    assert res.returncode == 2, out
    assert 'Traceback' not in out and expected in out, out


EMULATOR = {
    '--payload-mass nan': ('--payload-mass', 'nan'),
    '--delay-ms -5': ('--delay-ms', '-5'),
    '--udp nonsense': ('--udp', 'nonsense'),
    '--board-watchdog 0': ('--board-watchdog', '0'),
    '--initial 1e300 0': ('--initial', '1e300', '0'),
    '--duration nan': ('--duration', 'nan'),
    '--drop 2': ('--drop', '2'),
}


@pytest.mark.parametrize('case', list(EMULATOR))
def test_the_emulator_checks_its_options_too(tmp_path, case):
    res = subprocess.run(
        [sys.executable, '-m', 'scara_fake_hardware.device_emulator', '--duration', '0.1',
         *EMULATOR[case]],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    out = res.stdout + res.stderr
    assert res.returncode == 2 and 'Traceback' not in out and 'error: argument' in out, out
