"""
The recorder over real DDS.

Nothing lost, QoS matched, clean close on signals, crash safety, and bags readable by independent
readers (rosbags, mcap + mcap-ros2-support).  Every byte of a bag checked: chunk, data-section and
summary CRCs the mcap package's reader validates; one flipped byte anywhere in a chunk (header,
compressed payload) found by the reader ``play`` and ``analyse`` share and named with its chunk's
offset; a ``metadata.yaml`` whose types disagree with the MCAP schemas refused by both (exit 3).
Publishers of nodes not in the run (``allowed_publishers``) refused, counted and named.
"""

import os
from pathlib import Path
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import zlib

import pytest
from vsfuzzy_analysis.analyse_cli import analyse
from vsfuzzy_bag.bagio import iter_intact_messages, StreamCheck
from vsfuzzy_ros.processes import executable_path, NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids
import yaml

pytestmark = pytest.mark.e2e

# A publisher process: N JointState on joint_states (reliable) and N PointStamped on
# cartesian_reference (best effort) at 400 Hz, plus one latched planned_path; it waits for the
# recorder's subscriptions first.  The stamps count the messages.
PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
    from sensor_msgs.msg import JointState
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Path
    n, rate, keep_alive = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('known_publisher')
    reliable = node.create_publisher(JointState, 'joint_states', QoSProfile(depth=100))
    best = node.create_publisher(PointStamped, 'cartesian_reference',
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    latched = node.create_publisher(
        Path, 'planned_path', QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(Path())
    deadline = time.monotonic() + 30
    while (reliable.get_subscription_count() == 0 or best.get_subscription_count() == 0) \\
            and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)
    t0 = time.monotonic()
    for k in range(n):
        js = JointState(name=['a', 'b'], position=[k * 1.0, 0.0], velocity=[0.0, 0.0])
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(k * 2_500_000, 1_000_000_000)
        reliable.publish(js)
        p = PointStamped()
        p.header.stamp = js.header.stamp
        p.point.x = float(k)
        best.publish(p)
        delay = t0 + (k + 1) / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    print('published', n, flush=True)
    time.sleep(keep_alive)
    node.destroy_node()
    rclpy.shutdown()
""")


def start_publisher(tmp_path: Path, env, n: int, rate: float, keep_alive: float = 2.0):
    script = tmp_path / 'pub.py'
    script.write_text(PUBLISHER)
    return subprocess.Popen(
        [sys.executable, str(script), str(n), str(rate), str(keep_alive)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def record(tmp_path, n=2000, rate=400.0, stop=signal.SIGINT, flush=1.0, args=(), params=None):
    """Record the publisher's topics; returns (bag path, recorder exit code, recorder log)."""
    bag = tmp_path / 'bag'
    spec = NodeSpec(
        'recorder',
        'vsfuzzy_experiments',
        'record',
        dict(params or {}),
        ('-o', str(bag), '--flush-interval', str(flush), *args),
    )
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        pub = start_publisher(tmp_path, group.env, n, rate)
        try:
            out, _ = pub.communicate(timeout=120)
        finally:
            if pub.poll() is None:
                pub.kill()
        assert f'published {n}' in out, out
        proc = group['recorder']
        if stop is signal.SIGKILL:
            time.sleep(flush * 2.5)  # a flush after the last message
        os.killpg(proc.proc.pid, stop)
        code = proc.wait(timeout=30)
        log = proc.log()
    return bag, code, log


def _stamps_rosbags(bag: Path):
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            value = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            out.setdefault(conn.topic, []).append(value)
    return out


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_records_everything_in_order_and_closes_on_signals(tmp_path, stop):
    n = 2000
    bag, code, log = record(tmp_path, n=n, rate=400.0, stop=stop)
    assert code == 0, log
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    counts = {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']
    }
    assert counts['/joint_states'] == n and counts['/cartesian_reference'] == n
    assert counts['/planned_path'] == 1  # latched, published before we subscribed
    stamps = _stamps_rosbags(bag)
    expected = [k * 2_500_000 for k in range(n)]
    assert stamps['/joint_states'] == expected  # all of them, in order
    assert stamps['/cartesian_reference'] == expected  # best effort publisher recorded
    qos = {
        t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]
        for t in meta['topics_with_message_count']
    }
    assert qos['/cartesian_reference']['reliability'] == 'best_effort'
    assert qos['/planned_path']['durability'] == 'transient_local'
    assert f'{n:8d}' in log  # per-topic counts printed at the end


def test_bag_is_readable_by_mcap_ros2_support(tmp_path):
    bag, code, _ = record(tmp_path, n=300, rate=400.0)
    assert code == 0
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    mcaps = list(bag.glob('*.mcap'))
    assert len(mcaps) == 1
    seen = {}
    with mcaps[0].open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        assert schemas['sensor_msgs/msg/JointState'] == 'ros2msg'
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append(decoded)
    assert len(seen['/joint_states']) == 300
    assert [m.position[0] for m in seen['/joint_states']] == [float(k) for k in range(300)]
    assert seen['/cartesian_reference'][-1].point.x == 299.0


def test_sigkill_keeps_what_was_flushed(tmp_path):
    from vsfuzzy_analysis.runs import _iter_messages, Completeness
    from vsfuzzy_bag.bagio import read_mcap_stream

    n = 600
    bag, code, _ = record(tmp_path, n=n, rate=400.0, stop=signal.SIGKILL, flush=0.5)
    assert code == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()  # it never closed
    mcap = next(bag.glob('*.mcap'))
    joint = [m for m in read_mcap_stream(mcap) if m[0] == '/joint_states']
    assert len(joint) == n  # everything had been flushed
    # The project's loader falls back to the stream as well.
    c = Completeness()
    msgs = [m for m in _iter_messages(bag, c) if m[0] == '/joint_states']
    assert not c.closed
    assert [int(m[3].position[0]) for m in msgs] == list(range(n))


def test_output_that_exists_is_refused(tmp_path):
    (tmp_path / 'bag').mkdir()
    spec = NodeSpec('recorder', 'vsfuzzy_experiments', 'record', {}, ('-o', str(tmp_path / 'bag')))
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        code = group['recorder'].wait(timeout=30)
        assert code == 2
        assert 'exists already' in group['recorder'].log()


FLOOD_TOPICS = [f'/flood/t{i}' for i in range(5)]


def record_flood(tmp_path, rate: int, seconds: float, during=None):
    """
    Record the flood (``vsfuzzy_bag.flood``, 5 topics) to a bag.

    ``during(recorder_pid)`` runs once the flood has started.  Returns (messages sent, per-topic
    counts, counted lost per topic, the recorder's log, the bag).
    """
    import json

    bag = tmp_path / 'bag'
    spec = NodeSpec(
        'recorder', 'vsfuzzy_experiments', 'record', {}, ('-o', str(bag), *FLOOD_TOPICS)
    )
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        command = [sys.executable, '-m', 'vsfuzzy_bag.flood', '--rate', str(rate)]
        flood = subprocess.Popen(
            [*command, '--seconds', str(seconds)], env=group.env, stdout=subprocess.PIPE, text=True
        )
        recorder = group['recorder'].proc.pid
        try:
            started = flood.stdout.readline()  # once every topic is subscribed
            assert started.startswith('flooding: '), started
            if during is not None:
                during(recorder)
            out, _ = flood.communicate(timeout=120)
        finally:
            if flood.poll() is None:
                flood.kill()
        assert out.startswith('sent ') and flood.returncode == 0, out
        time.sleep(1.0)
        os.killpg(recorder, signal.SIGINT)
        assert group['recorder'].wait(timeout=60) == 0
        log = group['recorder'].log()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    lost = json.loads(info['custom_data']['vsfuzzy.lost_messages'])
    counts = {
        t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']
    }
    return int(out.split()[1]), counts, lost, log, bag


def test_loss_is_detected_while_recording_counted_exactly_and_stored_with_the_bag(tmp_path):
    """
    An overload loses messages: the recorder warns while recording and counts them.

    The flood publishes several times what the recorder takes here.  Received + counted is exactly
    what was sent from each topic's first recorded message on.  Messages overwritten before the
    recorder's first take on a topic cannot be told from messages published before it subscribed
    (a sequence number of a stream seen for the first time says nothing), so they are not counted;
    the flood's stamps number its messages (message k on topic k mod 5), which tells the test how
    many came before.
    """
    sent, counts, lost, log, bag = record_flood(tmp_path, 200000, 1.5)
    received = sum(counts.values())
    assert sum(lost.values()) > 0 and 'LOST messages on /flood/' in log, log[-2000:]
    from rosbags.highlevel import AnyReader

    before_first = {}  # topic: messages published on it before its first recorded one
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            _, _, raw = next(reader.messages(connections=[conn]))
            k = reader.deserialize(raw, conn.msgtype).header.stamp.nanosec
            before_first[conn.topic] = (k - FLOOD_TOPICS.index(conn.topic)) // len(FLOOD_TOPICS)
    expected = sent - sum(before_first.values())
    assert received + sum(lost.values()) == expected, (received, lost, sent, before_first)
    assert expected > 0.5 * sent, before_first


def test_a_recorder_stalled_for_0_4_s_at_lock_step_rates_loses_nothing(tmp_path):
    """
    The recorder's process is stopped for 0.4 s (a loaded host) while 5 topics stream 800 Hz each.

    A lock-step run's rate.  The publishers (qos.STREAM, the nodes' profile) keep 1000
    unacknowledged samples, so all of them reach the recorder once it resumes: a history of 100
    lost ~700 of the 12 000 here.
    """

    def stall(recorder: int) -> None:
        time.sleep(1.0)  # 1 s into the flood (3 s long): the moment under test
        os.kill(recorder, signal.SIGSTOP)
        try:
            time.sleep(0.4)
        finally:
            os.kill(recorder, signal.SIGCONT)

    sent, counts, lost, _, _ = record_flood(tmp_path, 4000, 3, during=stall)
    assert sent == 12000 and list(counts.values()) == [2400] * 5 and not lost, (counts, lost)


# Strangers on two experiment topics, started before the recorder: a best-effort std_msgs/String on
# controller_state (it crashed the recorder) and a reliable one on planner_status (it was recorded
# in place of the real PlannerStatus).  The same script, as 'planner', publishes the real, latched
# PlannerStatus (another process: one process is one DDS participant, and a participant refuses
# two types on one topic).
STRANGERS = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
    from std_msgs.msg import String
    from vsfuzzy_msgs.msg import PlannerStatus
    role, seconds = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node(role)
    if role == 'stranger':
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        best = node.create_publisher(String, 'controller_state', best_effort)
        reliable = node.create_publisher(String, 'planner_status', QoSProfile(depth=10))
    else:
        real = node.create_publisher(PlannerStatus, 'planner_status', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < end:
        if role == 'stranger':
            best.publish(String(data='x' * 64))
            reliable.publish(String(data='not a status'))
        elif k % 20 == 0:
            status = PlannerStatus(state=PlannerStatus.STATE_DONE, sample=k, total_samples=k)
            status.header.stamp.sec = k
            real.publish(status)
        k += 1
        time.sleep(0.005)
    print(role, 'done', k, flush=True)
""")


def test_a_publisher_of_another_type_is_refused_counted_and_named(tmp_path):
    """Never a crash, never recorded in place of the real topic; the bag names it."""
    from vsfuzzy_analysis.runs import _iter_messages, Completeness

    script = tmp_path / 'strangers.py'
    script.write_text(STRANGERS)
    bag = tmp_path / 'bag'
    spec = NodeSpec('recorder', 'vsfuzzy_experiments', 'record', {}, ('-o', str(bag)))
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        procs = [
            subprocess.Popen(
                [sys.executable, str(script), role, '4'],
                env=group.env,
                stdout=subprocess.PIPE,
                text=True,
            )
            for role in ('stranger', 'planner')
        ]
        for p in procs:
            out, _ = p.communicate(timeout=60)
            assert ' done ' in out
        proc = group['recorder']
        assert proc.returncode is None, proc.log()  # still recording
        os.killpg(proc.proc.pid, signal.SIGINT)
        code = proc.wait(timeout=30)
        log = proc.log()
    assert code == 0, log
    assert 'refusing a publisher of std_msgs/msg/String on /controller_state' in log
    assert 'refusing a publisher of std_msgs/msg/String on /planner_status' in log
    completeness = Completeness()
    types = {}
    for topic, msgtype, _, _ in _iter_messages(bag, completeness):
        types.setdefault(topic, set()).add(msgtype)
    assert types['/planner_status'] == {'vsfuzzy_msgs/msg/PlannerStatus'}
    assert '/controller_state' not in types  # nothing of the stranger's recorded
    assert completeness.foreign == {
        '/controller_state': ['/stranger (std_msgs/msg/String)'],
        '/planner_status': ['/stranger (std_msgs/msg/String)'],
    }
    problems = completeness.problems()
    assert any('strangers published another type on /planner_status' in p for p in problems)


@pytest.fixture
def small_disk(tmp_path):
    """Return a 192 KiB tmpfs (a full disk), unmounted afterwards; needs root (CI has it)."""
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    where = tmp_path / 'small'
    where.mkdir()
    subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=192k', 'tmpfs', str(where)], check=True)
    try:
        yield where
    finally:
        subprocess.run(['umount', '-l', str(where)], check=False)


def test_a_full_disk_ends_the_recording_with_one_line_and_keeps_what_was_written(
    tmp_path, small_disk
):
    from vsfuzzy_analysis.runs import _iter_messages, Completeness

    bag = small_disk / 'bag'
    spec = NodeSpec(
        'recorder',
        'vsfuzzy_experiments',
        'record',
        {},
        ('-o', str(bag), '--flush-interval', '0.2'),
    )
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        pub = start_publisher(tmp_path, group.env, 20000, 2000.0, keep_alive=0.0)
        proc = group['recorder']
        code = proc.wait(timeout=60)  # it ends by itself
        pub.kill()
        pub.wait()
        log = proc.log()
    assert code == 1, log
    assert 'No space left on device' in log and str(bag) in log, log
    assert 'Traceback' not in log, log
    completeness = Completeness()
    read = [m for m in _iter_messages(bag, completeness) if m[0] == '/joint_states']
    assert read, 'nothing of what was flushed is readable'
    assert [int(m[3].position[0]) for m in read] == list(range(len(read)))  # in order, no hole
    assert not completeness.closed or completeness.read_error


# A publisher of a node the recorder's run does not list: JointState on joint_states, N messages
# each time a line comes on stdin, until stdin closes.
INTRUDER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    n = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('intruder')
    pub = node.create_publisher(JointState, 'joint_states', QoSProfile(depth=100))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    print('matched', flush=True)
    for line in sys.stdin:
        for k in range(n):
            pub.publish(JointState(name=['intruder'], position=[-1.0]))
            time.sleep(0.002)
        print('published', n, flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def _wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'no {what} within {timeout} s'
        time.sleep(0.02)


def test_a_publisher_not_of_the_run_is_refused_counted_and_named_in_the_bag(tmp_path):
    """
    allowed_publishers: a node not listed is refused; analyse reports the bag.

    Alone on joint_states its 50 messages are dropped, counted exactly; beside the run's own
    publisher (whose messages cannot be told apart from its by rclpy) the 200 of the run are
    written, counted as mixed, never lost.
    """
    from vsfuzzy_analysis.runs import _iter_messages, Completeness

    script = tmp_path / 'intruder.py'
    script.write_text(INTRUDER)
    bag = tmp_path / 'bag'
    params = {'allowed_publishers': ['/known_publisher', '/recorder']}
    spec = NodeSpec('recorder', 'vsfuzzy_experiments', 'record', params, ('-o', str(bag)))
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        proc = group['recorder']
        intruder = subprocess.Popen(
            [sys.executable, str(script), '50'],
            env=group.env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert intruder.stdout.readline().strip() == 'matched'
            _wait_for(lambda: 'node /intruder on /joint_states' in proc.log(), 20, 'refusal')
            intruder.stdin.write('go\n')
            intruder.stdin.flush()
            assert intruder.stdout.readline().strip() == 'published 50'
            pub = start_publisher(tmp_path, group.env, 200, 400.0, keep_alive=0.5)
            out, _ = pub.communicate(timeout=120)
            assert 'published 200' in out, out
        finally:
            intruder.stdin.close()
            intruder.wait(timeout=30)
        os.killpg(proc.proc.pid, signal.SIGINT)
        code = proc.wait(timeout=30)
        log = proc.log()
    assert code == 0, log
    assert 'UNLISTED publishers: /joint_states: /intruder' in log, log
    completeness = Completeness()
    positions = [
        m.position[0] for t, _, _, m in _iter_messages(bag, completeness) if t == '/joint_states'
    ]
    assert positions == [float(k) for k in range(200)]  # the run's, all; none of the intruder's
    assert completeness.unlisted == {
        '/joint_states': {
            'publishers': ['/intruder (sensor_msgs/msg/JointState)'],
            'dropped': 50,
            'mixed': 200,
        }
    }
    assert any(
        'publishers not of this run on /joint_states: /intruder' in p
        for p in completeness.problems()
    )


def test_allowed_publishers_that_are_not_node_names_are_refused_at_start(tmp_path):
    bag = tmp_path / 'bag'
    spec = NodeSpec(
        'recorder',
        'vsfuzzy_experiments',
        'record',
        {'allowed_publishers': ['sim']},
        ('-o', str(bag)),
    )
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        code = group['recorder'].wait(timeout=30)
        log = group['recorder'].log()
    assert code == 2, log
    assert "allowed_publishers': 'sim' is not a node name" in log, log
    assert 'Traceback' not in log


def test_the_run_description_is_stored_in_the_bag_and_bad_json_refused_at_start(tmp_path):
    from vsfuzzy_bag.bagio import RUN_DESCRIPTION_KEY
    from vsfuzzy_bag.record import EXPERIMENT_TOPICS
    import yaml

    assert EXPERIMENT_TOPICS['model_estimates'][0] == 'vsfuzzy_msgs/msg/ModelEstimates'
    assert EXPERIMENT_TOPICS['reference_interval'][0] == 'vsfuzzy_msgs/msg/ReferenceInterval'
    described = '{"name": "square_200", "planner": {"repeat": 2}}'
    bag, code, log = record(tmp_path, n=50, params={'run_description': described})
    assert code == 0, log
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data'][RUN_DESCRIPTION_KEY] == described
    spec = NodeSpec(
        'recorder',
        'vsfuzzy_experiments',
        'record',
        {'run_description': '[1, 2]'},
        ('-o', str(tmp_path / 'refused')),
    )
    logs = tmp_path / 'logs2'
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=logs) as group:
        code = group['recorder'].wait(timeout=30)
        log = group['recorder'].log()
    assert code == 2 and 'run_description' in log and 'must be a JSON object' in log, log
    assert 'Traceback' not in log


# ---- every byte of a bag checked ---------------------------------------------------------------

SAMPLE = Path(__file__).resolve().parents[3] / 'bags' / 'sample' / 'square_200_vsfuzzy'


def _chunks(mcap: Path) -> list[tuple[int, int, object]]:
    """(start, end, record) of every chunk record of an MCAP file, by the mcap package's reader."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    out = []
    with mcap.open('rb') as f:
        reader = StreamReader(f, emit_chunks=True)
        end = 8
        for record_ in reader.records:
            start, end = end, reader._stream.count
            if isinstance(record_, Chunk):
                out.append((start, end, record_))
    return out


@pytest.fixture(scope='module')
def lz4_bag(tmp_path_factory) -> Path:
    """Return a bag recorded by the recorder, lz4 chunks, flushed every 0.5 s (several chunks)."""
    tmp = tmp_path_factory.mktemp('lz4')
    bag, code, log = record(tmp, n=1200, rate=400.0, flush=0.5, args=('--compression', 'lz4'))
    assert code == 0, log
    return bag


@pytest.mark.parametrize('compression', ['none', 'lz4', 'zstd'])
def test_recorded_bags_are_valid_mcap_with_every_crc_for_an_independent_reader(
    tmp_path, compression
):
    from mcap.reader import make_reader
    from mcap.records import DataEnd, Footer
    from mcap.stream_reader import StreamReader

    args = ('--compression', compression)
    bag, code, log = record(tmp_path, n=400, rate=400.0, flush=0.5, args=args)
    assert code == 0, log
    mcap = next(bag.glob('*.mcap'))
    chunks = _chunks(mcap)
    assert len(chunks) >= 2  # flushed while recording
    for _, _, chunk in chunks:
        assert chunk.compression == ('' if compression == 'none' else compression)
        assert chunk.uncompressed_crc != 0
    with mcap.open('rb') as f:  # chunk and data-section CRCs validated by the mcap package
        records = list(StreamReader(f, validate_crcs=True).records)
    data_end = next(r for r in records if isinstance(r, DataEnd))
    footer = next(r for r in records if isinstance(r, Footer))
    assert data_end.data_section_crc != 0
    raw = mcap.read_bytes()
    footer_at = len(raw) - 8 - 29  # the footer record (1 + 8 + 20 bytes) before the magic
    assert footer.summary_crc == zlib.crc32(raw[footer.summary_start:footer_at + 25])
    with mcap.open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        topics = [channel.topic for _, channel, _ in reader.iter_messages()]
    assert topics.count('/joint_states') == 400


def _flip_positions(chunks, per_chunk: int, seed: int = 27) -> list[tuple[int, int]]:
    """
    (chunk start, byte position) to flip: each chunk's header fields and a sample of its payload.

    The header: opcode, length, start / end times, uncompressed size and CRC, compression name;
    the payload (compressed for lz4): first, last and ``per_chunk`` random bytes.
    """
    rng = random.Random(seed)
    out = []
    for start, end, chunk in chunks:
        payload = end - len(chunk.data)
        header = [start, start + 1, start + 9, start + 17, start + 25, start + 33, start + 37]
        header.append(start + 41)  # the compression string's first byte
        body = [payload, end - 1] + [rng.randrange(payload, end) for _ in range(per_chunk)]
        out += [(start, p) for p in header + body]
    return out


def _check_flipped(mcap: Path, position: int, dst: Path) -> StreamCheck:
    data = bytearray(mcap.read_bytes())
    data[position] ^= 0xFF
    dst.write_bytes(bytes(data))
    check = StreamCheck()
    for _ in iter_intact_messages(dst, check):
        pass
    return check


def test_one_flipped_byte_anywhere_in_a_recorded_chunk_is_found_and_named(lz4_bag, tmp_path):
    """
    Every flip of the sample is a problem naming a byte offset.

    A flip inside a chunk's (compressed) records fails that chunk's CRC (or its decompression),
    named by the chunk's offset; one that leaves the decompressed records as they were (a spare
    bit of the lz4 frame header, a match offset to identical bytes) fails the data-section CRC.
    """
    mcap = next(lz4_bag.glob('*.mcap'))
    chunks = _chunks(mcap)
    assert len(chunks) >= 3 and all(c.compression == 'lz4' for _, _, c in chunks)
    positions = _flip_positions(chunks, per_chunk=12)
    chunk_named = in_payload = 0
    for start, position in positions:
        check = _check_flipped(mcap, position, tmp_path / 'flipped.mcap')
        problems = check.problems()
        assert problems, f'a flipped byte at {position} (chunk at {start}) went unnoticed'
        assert all('Traceback' not in p for p in problems)
        assert any('byte' in p for p in problems), problems
        payload = [p for s, e, c in chunks if s == start for p in [e - len(c.data)]][0]
        if position >= payload:  # inside the chunk's (compressed) records
            named = (f'a damaged chunk at byte {start}', 'the data section (bytes 0-')
            assert any(n in p for p in problems for n in named), problems
            chunk_named += any(named[0] in p for p in problems)
            in_payload += 1
    print(f'{len(positions)} flips, {chunk_named} of {in_payload} in payloads named their chunk')


def _play(bag: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    with NodeGroup([], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        return subprocess.run(
            [str(executable_path('vsfuzzy_experiments', 'play')), str(bag), '--rate', '50',
             '--delay', '0'],
            env=group.env,
            capture_output=True,
            text=True,
            timeout=120,
        )


def test_play_exits_3_naming_the_chunk_of_a_flipped_payload_byte(lz4_bag, tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(lz4_bag, bag)
    mcap = next(bag.glob('*.mcap'))
    start, end, chunk = _chunks(mcap)[1]
    data = bytearray(mcap.read_bytes())
    data[(end - len(chunk.data) + end) // 2] ^= 0x01  # one bit, mid-payload of the second chunk
    mcap.write_bytes(bytes(data))
    play = _play(bag, tmp_path)
    assert play.returncode == 3, play.stderr
    assert f'a damaged chunk at byte {start}' in play.stderr, play.stderr
    assert 'Traceback' not in play.stderr


def _swap_type(bag: Path, topic: str, new_type: str) -> str:
    meta = bag / 'metadata.yaml'
    info = yaml.safe_load(meta.read_text())
    for t in info['rosbag2_bagfile_information']['topics_with_message_count']:
        if t['topic_metadata']['name'] == topic:
            old, t['topic_metadata']['type'] = t['topic_metadata']['type'], new_type
    meta.write_text(yaml.safe_dump(info, sort_keys=False))
    return old


def test_a_metadata_yaml_with_a_swapped_type_is_refused_by_play_and_analyse(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(SAMPLE, bag)
    old = _swap_type(bag, '/joint_states', 'geometry_msgs/msg/PointStamped')
    assert old == 'sensor_msgs/msg/JointState'
    expected = (
        '/joint_states: metadata.yaml says geometry_msgs/msg/PointStamped, the MCAP schema is '
        'sensor_msgs/msg/JointState'
    )
    play = _play(bag, tmp_path)
    assert play.returncode == 3, play.stderr
    assert expected in play.stderr and 'nothing played' in play.stderr, play.stderr
    assert 'Traceback' not in play.stderr
    assert analyse([bag], tmp_path / 'report', 'swapped') == 3


def test_the_sample_bag_carries_every_crc_and_analyse_names_a_flipped_chunk(tmp_path, capsys):
    bag = tmp_path / 'bag'
    shutil.copytree(SAMPLE, bag)
    mcap = next(bag.glob('*.mcap'))
    chunks = _chunks(mcap)
    assert all(c.uncompressed_crc and c.compression == 'zstd' for _, _, c in chunks)
    assert analyse([bag], tmp_path / 'clean', 'clean') == 0
    start, end, chunk = chunks[len(chunks) // 2]
    data = bytearray(mcap.read_bytes())
    data[end - len(chunk.data) + 100] ^= 0x10  # inside the zstd payload
    mcap.write_bytes(bytes(data))
    capsys.readouterr()
    assert analyse([bag], tmp_path / 'report', 'flipped') == 3
    assert f'a damaged chunk at byte {start}' in capsys.readouterr().out
