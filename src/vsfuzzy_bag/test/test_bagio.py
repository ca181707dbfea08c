"""The bag writer and the checked reader round-trip every message, with each chunk compression."""

import pytest
from vsfuzzy_bag.bagio import (
    BagError,
    BagWriter,
    COMPRESSIONS,
    iter_intact_messages,
    project_typestore,
    StreamCheck,
)


@pytest.mark.parametrize('compression', COMPRESSIONS)
def test_written_messages_read_back_whole_and_in_order(tmp_path, compression):
    store = project_typestore()
    string = store.types['std_msgs/msg/String']
    writer = BagWriter(tmp_path / 'bag', compression=compression)
    writer.add_topic('/a', 'std_msgs/msg/String')
    writer.add_topic('/b', 'std_msgs/msg/String')
    sent = []
    for k in range(3000):  # several 1 MiB chunks
        topic = '/a' if k % 3 else '/b'
        raw = bytes(store.serialize_cdr(string(data=f'{k:06d}' * 100), 'std_msgs/msg/String'))
        writer.write(topic, 1_000_000 * k, raw)
        sent.append((topic, 1_000_000 * k, raw))
    writer.close()
    (mcap,) = (tmp_path / 'bag').glob('*.mcap')
    check = StreamCheck()
    got = [(topic, t, bytes(data)) for topic, _, t, data in iter_intact_messages(mcap, check)]
    assert got == sent
    assert check.problems() == []
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()


def test_a_type_without_a_definition_is_refused_by_name(tmp_path):
    missing = '/'.join(('no_such_pkg', 'msg', 'Nothing'))  # joined: not an interface we import
    writer = BagWriter(tmp_path / 'bag')
    with pytest.raises(BagError, match=missing):
        writer.add_topic('/x', missing)
