"""
The live view over Foxglove's WebSocket protocol, checked with Foxglove's own client library.

A lock-step square runs with the live view beside it while a Node.js client built on
``@foxglove/ws-protocol`` (pinned in ``js/package-lock.json``) connects, subscribes and decodes:
``joint_states`` from CDR with ``@foxglove/rosmsg2-serialization`` and the advertised ros2msg
schema, ``/tf`` from protobuf with the advertised descriptors.  The tool frame it receives must be
the model's forward kinematics of the joint angles it receives, and the run must be the run
without a live view: the same ISE.  What the view costs in speed is a timing, which the host's load
changes: ``scripts/bench --only live`` measures it (pairs in alternating order, medians), and the
test only prints it.
"""

import json
import math
import os
from pathlib import Path
import shutil
import socket
import subprocess
import threading
import time

import numpy as np
import pytest
from scara_model import forward_kinematics, load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_bringup.runner import run_over_dds
from vsfuzzy_ros.testing import fresh_domain_ids
from vsfuzzy_scenarios.scenario import Scenario

JS = Path(__file__).resolve().parent / 'js'
MODEL = load_model()
TOPICS = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/joint_reference': 'sensor_msgs/msg/JointState',
    '/joint_commands': 'sensor_msgs/msg/JointState',
    '/controller_state': 'vsfuzzy_msgs/msg/ControllerState',
    '/cartesian_reference': 'geometry_msgs/msg/PointStamped',
    '/tool_position': 'geometry_msgs/msg/PointStamped',
    '/planned_path': 'nav_msgs/msg/Path',
    '/tf': 'foxglove.FrameTransforms',
    '/paths': 'foxglove.SceneUpdate',
    '/robot_description': 'std_msgs/msg/String',
}


def node_client() -> list[str]:
    node = shutil.which('node')
    assert node, 'Node.js is needed for the Foxglove client (scripts/setup names how to get it)'
    assert (JS / 'node_modules' / '@foxglove' / 'ws-protocol').exists(), (
        f'run scripts/setup: it installs {JS}/package-lock.json with npm ci'
    )
    return [node, str(JS / 'live_client.mjs')]


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def angle(q: dict) -> float:
    """Return the rotation about z of a quaternion that only has z and w."""
    assert abs(q['x']) < 1e-15 and abs(q['y']) < 1e-15
    return 2.0 * math.atan2(q['z'], q['w'])


def tool_from_frames(transforms: list[dict]) -> tuple[float, float]:
    """Compose base_link -> link1 -> link2 -> tool as the 3-D panel does (planar here)."""
    by_child = {t['childFrameId']: t for t in transforms}
    x = y = heading = 0.0
    for child in ('link1', 'link2', 'tool'):
        t = by_child[child]
        tx, ty = t['translation']['x'], t['translation']['y']
        x += math.cos(heading) * tx - math.sin(heading) * ty
        y += math.sin(heading) * tx + math.cos(heading) * ty
        heading += angle(t['rotation'])
    return x, y


def run_watched(scenario, out_dir, domain_id: int, client_cmd) -> tuple:
    """Run ``scenario`` over DDS with the live view and a Foxglove client; return (run, seen)."""
    port = free_tcp_port()
    client = subprocess.Popen(
        [*client_cmd, f'ws://127.0.0.1:{port}', '120'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        run = run_over_dds(
            scenario,
            MODEL,
            out_dir,
            domain_id=domain_id,
            live=('127.0.0.1', port),
            # Sample 0 waits for the client (a loaded host may start the live view after a
            # whole lock-step square): the run is watched from its start.
            live_wait=60.0,
        )
        out, err = client.communicate(timeout=60)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    assert client.returncode == 0, err
    return run, json.loads(out)


def check_channels(seen: dict) -> None:
    """Check every channel is advertised with its schema and the URDF is served whole."""
    advertised = {c['topic']: c for c in seen['channels']}
    for topic, schema in TOPICS.items():
        assert advertised[topic]['schemaName'] == schema, advertised.get(topic)
    assert advertised['/joint_states']['encoding'] == 'cdr'
    assert advertised['/joint_states']['schemaEncoding'] == 'ros2msg'
    assert advertised['/tf']['encoding'] == 'protobuf'
    urdf = (
        Path(__file__).resolve().parents[2] / 'scara_model' / 'urdf' / 'scara.urdf'
    ).read_text()
    assert seen['robot_description'] == len(urdf)


def check_frames_are_the_kinematics(seen: dict) -> None:
    """Check that each tool frame is the forward kinematics of its stamp's joint angles."""
    states = {(s['sec'], s['nsec']): s['position'] for s in seen['joint_states']}
    assert len(states) > 50, len(states)
    worst, matched = 0.0, 0
    for transforms in seen['frames']:
        stamps = {(t['timestamp']['seconds'], t['timestamp']['nanos']) for t in transforms}
        assert len(stamps) == 1
        stamp = stamps.pop()
        if stamp not in states:
            continue
        theta1, theta2 = states[stamp]
        fx, fy = (float(v) for v in forward_kinematics(MODEL, theta1, theta2))
        tx, ty = tool_from_frames(transforms)
        worst = max(worst, math.hypot(tx - fx, ty - fy))
        matched += 1
    print(f'{matched} frames matched to joint_states; worst |tool - FK| {worst:.2e} m')
    assert matched > 50 and worst <= 1e-9, (matched, worst)


def test_live_view_serves_the_run_to_foxglove_without_changing_it(tmp_path):
    client_cmd = node_client()
    scenario = Scenario.load('square_200')
    domains = fresh_domain_ids()
    base, live = [], []

    def watched(k: int) -> dict:
        run, seen = run_watched(scenario, tmp_path / f'live{k}', next(domains), client_cmd)
        live.append(run)
        return seen

    # Pairs back to back, in alternating order (the speed ratio printed below is side by side).
    for k in range(2):
        if k % 2:
            seen = watched(k)
        base.append(run_over_dds(scenario, MODEL, tmp_path / f'base{k}', domain_id=next(domains)))
        if not k % 2:
            seen = watched(k)
        assert not seen['errors'], seen['errors']

    # The run is the run without a live view.
    ise = {compute_metrics(r, MODEL).ise_mm2s for r in base + live}
    assert len(ise) == 1, ise
    ratios = [b.real_time_factor / a.real_time_factor for a, b in zip(base, live)]
    print(
        f'real-time factor without the live view {[round(r.real_time_factor, 2) for r in base]}, '
        f'with it {[round(r.real_time_factor, 2) for r in live]}: ratios {np.round(ratios, 2)} '
        '(not asserted: a timing; scripts/bench --only live measures it)'
    )
    check_channels(seen)
    check_frames_are_the_kinematics(seen)


def test_live_view_refuses_a_busy_port_and_unknown_parameters():
    from vsfuzzy_ros.processes import executable_path

    exe = str(executable_path('vsfuzzy_experiments', 'live_view'))
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        out = subprocess.run(
            [exe, '--port', str(port)], capture_output=True, text=True, timeout=60
        )
    assert out.returncode == 2 and 'cannot serve' in out.stderr, out.stderr
    out = subprocess.run(
        [exe, '--port', '0', '--ros-args', '-p', 'prot:=1'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and 'unknown parameter' in out.stderr + out.stdout
    out = subprocess.run([exe, '--port', '70000'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and '--port' in out.stderr


@pytest.mark.parametrize('rate', [2.0])
def test_live_rate_paces_a_lockstep_run_and_changes_no_result(tmp_path, rate):
    """
    ``live_rate`` holds a run to at most that many times real time; the results are the same.

    Pacing shows only below the speed the host gives the graph: a loaded host (two CPU hogs: the
    graph at about 0.6 x real time here) is slower than 2 x unpaced.  So the pace asked for is
    ``rate``, or half the unpaced run's own real-time factor when that is lower (printed), and the
    check is that the paced run is well below the unpaced speed (at most 3/4 of it).  The bound:
    the bag's real-time factor is the stamps' span over the recorder's reception span, and a first
    message received d late shortens that span by d; pacing at half speed stays below 3/4 of the
    unpaced speed for any d below a third of the paced run (seconds: far above a loaded host's
    delivery delays).
    """
    scenario = Scenario.load('joint_move')
    fast = run_over_dds(scenario, MODEL, tmp_path / 'fast', domain_id=next(fresh_domain_ids()))
    pace = min(rate, fast.real_time_factor / 2.0)
    t0 = time.monotonic()
    paced = run_over_dds(
        scenario,
        MODEL,
        tmp_path / 'paced',
        domain_id=next(fresh_domain_ids()),
        live=('127.0.0.1', free_tcp_port()),
        live_rate=pace,
    )
    wall = time.monotonic() - t0
    duration = paced.samples * MODEL.sample_time
    print(
        f'unpaced {fast.real_time_factor:.2f} x real time, paced at {pace:.2f}: '
        f'{paced.real_time_factor:.2f} x, {wall:.1f} s for {duration:.2f} s of path'
    )
    assert wall >= duration / pace, (wall, duration)
    assert paced.real_time_factor <= 0.75 * fast.real_time_factor, (
        paced.real_time_factor,
        fast.real_time_factor,
    )
    assert np.array_equal(paced.torque, fast.torque)
    assert np.array_equal(paced.theta_true, fast.theta_true)


def test_live_wait_without_a_client_starts_the_run_after_the_wait(tmp_path):
    scenario = Scenario.load('joint_move')
    said = []
    t0 = time.monotonic()
    run = run_over_dds(
        scenario,
        MODEL,
        tmp_path / 'waited',
        domain_id=next(fresh_domain_ids()),
        live=('127.0.0.1', free_tcp_port()),
        live_wait=2.0,
        progress=said.append,
    )
    assert time.monotonic() - t0 >= 2.0
    assert 'no live view client within 2 s: starting without' in said, said[:5]
    assert run.samples == scenario.plan(MODEL).samples


def test_play_live_replays_a_bag_into_the_live_view(tmp_path):
    from vsfuzzy_ros.processes import executable_path

    bag = Path(__file__).resolve().parents[3] / 'bags' / 'sample' / 'square_200_vsfuzzy'
    port = free_tcp_port()
    client = subprocess.Popen(
        [*node_client(), f'ws://127.0.0.1:{port}', '60'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    env = {**os.environ, 'ROS_DOMAIN_ID': str(next(fresh_domain_ids()))}
    play = subprocess.run(
        [
            str(executable_path('vsfuzzy_experiments', 'play')),
            str(bag),
            '--live',
            '--live-port',
            str(port),
            '--rate',
            '2',
            '--live-wait',
            '60',
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    out, err = client.communicate(timeout=60)
    assert play.returncode == 0, play.stderr[-2000:]
    seen = json.loads(out)
    told = (len(seen['channels']), seen['errors'], play.stderr[-1500:], err[-500:])
    assert not seen['errors'] and len(seen['joint_states']) > 20 and len(seen['frames']) > 20, told


def test_ctrl_c_while_play_waits_for_a_viewer_stops_player_and_view_at_once(tmp_path):
    """
    Ctrl-C (SIGINT to the process group) during --live-wait: both exit within seconds, cleanly.

    Before, the player kept waiting out the whole wait, and the view, sent a second SIGINT by the
    player, could abort inside rclpy's C++ (``terminate called after throwing``).
    """
    import signal

    from vsfuzzy_ros.processes import executable_path

    bag = Path(__file__).resolve().parents[3] / 'bags' / 'sample' / 'square_200_vsfuzzy'
    env = {**os.environ, 'ROS_DOMAIN_ID': str(next(fresh_domain_ids()))}
    command = [str(executable_path('vsfuzzy_experiments', 'play')), str(bag), '--live']
    play = subprocess.Popen(
        [*command, '--live-port', str(free_tcp_port()), '--live-wait', '60'],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as from a terminal
    )
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(play.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60.0
        while not any('for a client of the live view' in line for line in lines):
            assert play.poll() is None and time.monotonic() < deadline, ''.join(lines)[-2000:]
            time.sleep(0.05)
        os.killpg(play.pid, signal.SIGINT)  # while it waits for a viewer
        play.wait(timeout=15)
        reader.join(timeout=10)
        out = ''.join(lines)
    finally:
        if play.poll() is None:
            os.killpg(play.pid, signal.SIGKILL)
            play.wait()
    assert play.returncode == 0, out[-2000:]
    assert 'terminate called' not in out and 'Fatal Python error' not in out, out[-2000:]


def _websocket(port: int) -> socket.socket:
    """Open a WebSocket to the live view by hand (a client that then sends nonsense)."""
    import base64

    s = socket.create_connection(('127.0.0.1', port), timeout=10)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        (
            f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
            f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n'
            'Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n'
        ).encode()
    )
    assert s.recv(4096).startswith(b'HTTP/1.1 101')
    return s


def _frame(payload: bytes, opcode: int) -> bytes:
    import struct

    mask = os.urandom(4)
    data = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    size = len(payload)
    head = bytes([0x80 | opcode]) + (
        bytes([0x80 | size]) if size < 126 else bytes([0x80 | 126]) + struct.pack('>H', size)
    )
    return head + mask + data


def test_malformed_client_messages_are_counted_and_their_log_throttled():
    from vsfuzzy_live.live_view import MalformedMessages
    from vsfuzzy_ros.processes import executable_path

    port = free_tcp_port()
    view = subprocess.Popen(
        [str(executable_path('vsfuzzy_experiments', 'live_view')), '--port', str(port)],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, 'ROS_DOMAIN_ID': str(next(fresh_domain_ids()))},
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                clients = [_websocket(port), _websocket(port)]
                break
            except OSError:
                time.sleep(0.2)
        reset = 0
        for _ in range(150):
            for c in list(clients):
                try:
                    c.sendall(_frame(b'not json at all', 1) + _frame(b'\x07\x01\x02', 2))
                except (ConnectionResetError, BrokenPipeError):  # the view dropped this client
                    clients.remove(c)
                    reset += 1
        print(f'clients the view dropped mid-stream: {reset} of 2')
        time.sleep(1.0)
        for c in clients:
            c.close()
        view.send_signal(2)
        _, err = view.communicate(timeout=30)
    finally:
        if view.poll() is None:
            view.kill()
    lines = [line for line in err.splitlines() if 'Invalid message from' in line]
    assert 1 <= len(lines) <= 4, err  # at most one a client per 2 s (this took about 1 s)
    summary = [line for line in err.splitlines() if 'malformed client messages from 2' in line]
    assert summary and int(summary[0].split()[1]) > len(lines), err
    # The filter itself, on a clock of its own: one line per client per period, the rest counted.
    clock = [0.0]
    f = MalformedMessages(period=2.0, clock=lambda: clock[0])
    passed = []
    for k in range(100):
        clock[0] = k * 0.1
        record = __import__('logging').makeLogRecord({'msg': 'Invalid message from a:1: bad'})
        if f.filter(record):
            passed.append(record.getMessage())
    assert len(passed) == 5 and f.count['a:1'] == 100
    assert 'and 19 more malformed messages' in passed[1]
