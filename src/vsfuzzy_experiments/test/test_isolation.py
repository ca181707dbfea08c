"""
Runs that cannot collide: their own output folder, their own domain, strangers stop them.

Each case is one of the ways two runs, or a stranger, corrupted a run without a word.
"""

import os
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest
from scara_model import load_model
from vsfuzzy_analysis.runs import load_bag
from vsfuzzy_bringup.runner import run_over_dds
from vsfuzzy_experiments.cli import new_run_dir, verdict
from vsfuzzy_ros.domains import DomainLease, lease_domain
from vsfuzzy_ros.processes import executable_path
from vsfuzzy_ros.testing import fresh_domain_ids
from vsfuzzy_scenarios.scenario import Scenario

SAMPLE = Path(__file__).resolve().parents[3] / 'bags' / 'sample' / 'square_200_vsfuzzy'


def test_two_runs_in_the_same_second_get_two_folders(tmp_path):
    a, b = new_run_dir(tmp_path, 'square_200'), new_run_dir(tmp_path, 'square_200')
    assert a != b and a.is_dir() and b.is_dir()
    assert b.name.startswith(a.name)  # ...-2 when the second is taken


def test_experiment_on_a_domain_another_run_holds_stops_before_anything_starts(tmp_path):
    domain = next(fresh_domain_ids())  # leased by this test process: "another run"
    env = {**os.environ, 'VSFUZZY_DOMAIN': str(domain), 'VSFUZZY_BAGS': str(tmp_path)}
    res = subprocess.run(
        [str(executable_path('vsfuzzy_experiments', 'experiment')), 'square_200'],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 1, res.stderr
    assert f'ROS domain {domain} is in use by another run (pid {os.getpid()})' in res.stderr
    assert 'Traceback' not in res.stderr
    assert not list(tmp_path.iterdir())  # no output folder, no process started


# A node that is not part of the run, on the run's domain: a second run's sim, publishing.
STRANGER = textwrap.dedent("""
    import time, rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('sim')
    pub = node.create_publisher(JointState, 'joint_states', 10)
    print('up', flush=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        pub.publish(JointState(name=['base_joint', 'upper_joint'], position=[0.0, 0.0]))
        time.sleep(0.05)
""")


def test_a_node_the_run_did_not_start_stops_it_with_an_error(tmp_path):
    domain = next(fresh_domain_ids())
    stranger = subprocess.Popen(
        [sys.executable, '-c', STRANGER],
        env={
            **os.environ,
            'ROS_DOMAIN_ID': str(domain),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        },
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert stranger.stdout.readline().strip() == 'up'
        with pytest.raises(
            RuntimeError,
            # Whichever the graph shows first: a second /sim, or a second joint_states writer.
            match=rf'(node\(s\) /sim|publishers this run did not start) on ROS domain {domain}',
        ):
            run_over_dds(
                Scenario.load('square_200'), load_model(), tmp_path / 'bag', domain_id=domain
            )
    finally:
        stranger.kill()
        stranger.wait()


def test_experiment_exits_3_when_its_bag_is_not_clean(tmp_path):
    import shutil

    assert verdict([load_bag(SAMPLE)]) == 0
    bag = tmp_path / 'bag'
    shutil.copytree(SAMPLE, bag)
    mcap = next(bag.glob('*.mcap'))
    with open(mcap, 'r+b') as f:
        f.truncate(mcap.stat().st_size // 2)
    assert verdict([load_bag(bag)]) == 3


def test_a_domain_is_leased_while_the_experiment_runs_and_free_the_moment_it_ends(tmp_path):
    """
    Held by the runner for its whole run over DDS, and by no node it started.

    A node that inherited the lock's descriptor would keep the domain leased after the runner
    (and would keep it for as long as an orphan lives): the lease must be free at once.
    """
    import time

    from vsfuzzy_ros.domains import DomainBusy, lock_dir

    env = {**os.environ, 'VSFUZZY_BAGS': str(tmp_path)}
    probe = lease_domain()  # a free domain, given away again
    wanted = probe.id
    probe.release()
    env['VSFUZZY_DOMAIN'] = str(wanted)
    proc = subprocess.Popen(
        [str(executable_path('vsfuzzy_experiments', 'experiment')), 'joint_move'],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # The lease writes its holder's pid into the lock file: wait for the runner's (reading the
    # file, not locking it, so the runner's own lease never meets the test's).
    lock = lock_dir() / f'domain-{wanted}.lock'
    while proc.poll() is None and not _holder_is(lock, proc.pid):
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()[1]
    with pytest.raises(DomainBusy):
        DomainLease(wanted)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    DomainLease(wanted).release()  # raises DomainBusy if a node still holds it


def _holder_is(lock: Path, pid: int) -> bool:
    try:
        return lock.read_text().strip() == str(pid)
    except OSError:
        return False


@pytest.mark.parametrize('size', ['256k', '1m'])
def test_a_full_disk_under_out_is_one_line_naming_the_path_and_exit_1(tmp_path, size):
    """
    Fill the disk: at 256 kB the recorder runs out of room, at 1 MB the report does.

    (The square's bag, lz4, is 0.69 MB; the report as much again.)

    Either way one line says where, no Traceback, and no cut report is left looking whole.
    """
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    disk = tmp_path / 'disk'
    disk.mkdir()
    subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(disk)], check=True)
    try:
        res = subprocess.run(
            [
                str(executable_path('vsfuzzy_experiments', 'experiment')),
                'square_200',
                '--out',
                str(disk),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
        out = res.stdout + res.stderr
        assert res.returncode == 1, out
        assert 'Traceback' not in out, out
        errors = [line for line in res.stderr.splitlines() if line.startswith('error:')]
        assert len(errors) == 1 and 'No space left on device' in out, out
        assert str(disk) in errors[0], errors
        for html in disk.glob('*/report/report.html'):
            assert html.read_text().endswith('</html>')  # whole, or not there at all
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)
