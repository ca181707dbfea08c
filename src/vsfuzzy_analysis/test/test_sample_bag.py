"""The committed sample bag loads, analyses and replays with the project's tools and rosbags."""

from pathlib import Path

import pytest
from scara_model import load_model
from vsfuzzy_analysis.analyse_cli import analyse
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_analysis.runs import load_bag

SAMPLE = Path(__file__).resolve().parents[3] / 'bags' / 'sample' / 'square_200_vsfuzzy'


def test_sample_bag_is_complete_and_analysable(tmp_path):
    assert SAMPLE.is_dir(), SAMPLE
    run = load_bag(SAMPLE)
    assert run.samples == 1168 and run.controller == 'vsfuzzy'
    assert run.theta_true is not None and run.xy_ref is not None and run.mode is not None
    m = compute_metrics(run, load_model())
    # The figures of the bag as it was recorded (a bag does not change; the metrics must not):
    # the true-position ISE and the worst corner, to the last digits the bag's doubles carry.
    assert m.ise_mm2s == pytest.approx(26.127136665964, rel=1e-9)
    assert len(m.corner_errors_mm) == 4
    assert max(m.corner_errors_mm) == pytest.approx(1.395905970094, rel=1e-9)
    assert all(t.lost == 0 and t.gaps == 0 for t in run.timing)
    assert run.completeness.problems() == []
    assert analyse([SAMPLE], tmp_path / 'report', 'sample') == 0
    for name in (
        'report.html',
        'report.md',
        'metrics.csv',
        'metrics.json',
        'joint_errors.png',
        'xy.png',
        'torque.png',
    ):
        assert (tmp_path / 'report' / name).stat().st_size > 0
    assert 'data:image/png;base64,' in (tmp_path / 'report' / 'report.html').read_text()


@pytest.mark.parametrize('damage', ['truncated', 'killed'])
def test_a_truncated_or_killed_run_is_reported_incomplete_never_healthy(tmp_path, damage):
    import shutil

    bag = tmp_path / 'bag'
    shutil.copytree(SAMPLE, bag)
    mcap = next(bag.glob('*.mcap'))
    with open(mcap, 'r+b') as f:
        f.truncate(mcap.stat().st_size // 2)  # half of the file
    if damage == 'killed':
        (bag / 'metadata.yaml').unlink()  # a recorder that never closed
    run = load_bag(bag)
    problems = run.completeness.problems()
    assert any('never reported DONE' in p for p in problems), problems
    assert any(
        f'{run.samples} paired samples, the planned path has 1168' in p for p in problems
    ), problems
    assert any('not closed' in p for p in problems), problems
    assert analyse([bag], tmp_path / 'report', damage) == 3


def test_sample_bag_reads_with_rosbags():
    from rosbags.highlevel import AnyReader

    with AnyReader([SAMPLE]) as reader:
        topics = {c.topic for c in reader.connections}
        assert {'/joint_states', '/controller_state', '/planned_path', '/clock'} <= topics
        state = next(
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic == '/controller_state']
            )
        )
        assert state.joints[0].name == 'base_joint'


@pytest.mark.e2e
def test_replay_of_the_sample_bag_is_recorded_whole(tmp_path):
    import subprocess

    from vsfuzzy_ros.processes import executable_path, NodeGroup, NodeSpec
    from vsfuzzy_ros.testing import fresh_domain_ids

    bag = tmp_path / 'replayed'
    rec = NodeSpec(
        'recorder',
        'vsfuzzy_experiments',
        'record',
        {},
        ('-o', str(bag), 'joint_reference', 'cartesian_reference'),
    )
    with NodeGroup([rec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        play = subprocess.run(
            [
                str(executable_path('vsfuzzy_experiments', 'play')),
                str(SAMPLE),
                '--rate',
                '8',
                '--topics',
                'joint_reference',
                'cartesian_reference',
                '--start',
                '1.0',
                '--stop',
                '3.0',
            ],
            env=group.env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert play.returncode == 0, play.stderr
        assert 'played 802 messages' in play.stderr
    from collections import Counter

    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        counts = Counter(c.topic for c, _, _ in reader.messages())
    assert counts == {'/joint_reference': 401, '/cartesian_reference': 401}


def _compressed_copy(dst: Path) -> Path:
    """Return the sample bag rewritten with zstd-compressed chunks."""
    from rosbags.highlevel import AnyReader
    from vsfuzzy_bag.bagio import BagWriter

    writer = BagWriter(dst, compression='zstd')
    with AnyReader([SAMPLE]) as reader:
        for c in reader.connections:
            writer.add_topic(c.topic, c.msgtype)
        for c, t, raw in reader.messages():
            writer.write(c.topic, t, raw)
    writer.close()
    return dst


def _damage_a_chunk(bag: Path, nbytes: int, index: int = 1) -> None:
    """Flip ``nbytes`` bytes (one bit if 0) in the middle of the ``index``-th chunk's data."""
    from mcap.reader import make_reader

    mcap = next(bag.glob('*.mcap'))
    with mcap.open('rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    chunk = chunks[index]
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    with mcap.open('r+b') as f:
        f.seek(middle)
        data = bytearray(f.read(max(nbytes, 1)))
        if nbytes:
            data = bytearray(b ^ 0xFF for b in data)
        else:
            data[0] ^= 0x10
        f.seek(middle)
        f.write(data)


@pytest.mark.parametrize('damage', ['64 bytes in a zstd chunk', 'one bit in a chunk'])
def test_play_of_a_damaged_bag_names_what_it_could_not_read_and_exits_3(tmp_path, damage):
    import shutil
    import subprocess

    from vsfuzzy_ros.processes import executable_path, NodeGroup
    from vsfuzzy_ros.testing import fresh_domain_ids

    if damage.startswith('64'):
        bag = _compressed_copy(tmp_path / 'bag')
        _damage_a_chunk(bag, 64)
    else:
        bag = tmp_path / 'bag'
        shutil.copytree(SAMPLE, bag)
        _damage_a_chunk(bag, 0)
    with NodeGroup([], domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        play = subprocess.run(
            [
                str(executable_path('vsfuzzy_experiments', 'play')),
                str(bag),
                '--rate',
                '50',
                '--delay',
                '0',
            ],
            env=group.env,
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert play.returncode == 3, play.stderr
    assert 'Traceback' not in play.stderr, play.stderr
    assert 'a damaged chunk' in play.stderr, play.stderr
    assert 'messages could not be read (/' in play.stderr, play.stderr


def test_analyse_of_a_bag_with_one_flipped_bit_reports_the_damage_and_exits_3(tmp_path):
    import shutil

    bag = tmp_path / 'bag'
    shutil.copytree(SAMPLE, bag)
    _damage_a_chunk(bag, 0)
    run = load_bag(bag)
    problems = run.completeness.problems()
    assert any('damaged chunk' in p and 'could not be read' in p for p in problems), problems
    assert analyse([bag], tmp_path / 'report', 'damaged') == 3
