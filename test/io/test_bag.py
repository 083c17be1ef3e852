"""rosbag2 MCAP writer and reader: independent read-back, rotation, real rosbag2 files."""
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from conftest import ROOT
from gear_modal_ros.errors import BagError
from gear_modal_ros.io.bag import BagWriter, read_bag
from rosbag_check import mcap_summary, rosbags_messages

SAMPLES = next((p for p in (ROOT.parent / 'shared' / 'data' / 'rosbag2-samples',
                Path('/work/shared/data/rosbag2-samples')) if p.is_dir()),
               ROOT.parent / 'shared' / 'data' / 'rosbag2-samples')


def _write(dirpath, n=50, max_bytes=256 * 1024 * 1024):
    with BagWriter(dirpath, max_bytes=max_bytes, chunk_size=4096) as w:
        for i in range(n):
            t = 1_000_000_000 + i * 10_000_000
            w.write('/speed', 'std_msgs/msg/Float64', serialize_message(Float64(data=i * 0.5)),
                    t, reliable=False)
            js = JointState(name=['pinion_shaft'], position=[0.1 * i], velocity=[float(i)],
                            effort=[0.0])
            w.write('/js', 'sensor_msgs/msg/JointState', serialize_message(js), t + 1)
    return dirpath


def test_independent_readers_see_everything(tmp_path):
    bag = _write(tmp_path / 'b')
    header, chans, counts, meta = mcap_summary(bag / 'b_0.mcap')
    assert header.profile == 'ros2'
    sch, ch = chans['/js']
    assert sch.name == 'sensor_msgs/msg/JointState' and sch.encoding == 'ros2msg'
    assert 'MSG: std_msgs/Header' in sch.data.decode() and 'MSG: builtin_interfaces/Time' in \
        sch.data.decode()
    assert ch.message_encoding == 'cdr'
    assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
    qos = yaml.safe_load(chans['/speed'][1].metadata['offered_qos_profiles'])
    assert qos[0]['reliability'] == 'best_effort'
    assert counts == {'/speed': 50, '/js': 50}
    assert meta[0].name == 'rosbag2' and 'serialized_metadata' in meta[0].metadata
    msgs, types = rosbags_messages(bag)
    assert types == {'/speed': 'std_msgs/msg/Float64', '/js': 'sensor_msgs/msg/JointState'}
    np.testing.assert_allclose([m.data for _, m in msgs['/speed']], np.arange(50) * 0.5)
    np.testing.assert_allclose([m.velocity[0] for _, m in msgs['/js']], np.arange(50))
    assert [t for t, _ in msgs['/speed']][:2] == [1_000_000_000, 1_010_000_000]


def test_rotation_keeps_every_message(tmp_path):
    bag = _write(tmp_path / 'r', n=3000, max_bytes=30_000)
    files = sorted(bag.glob('*.mcap'))
    assert len(files) >= 2
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == [f.name for f in files]
    assert info['message_count'] == 6000
    msgs, _ = rosbags_messages(bag)
    assert len(msgs['/speed']) == 3000 and len(msgs['/js']) == 3000
    total = sum(mcap_summary(f)[2].get('/speed', 0) for f in files)
    assert total == 3000
    assert len(read_bag(bag).messages) == 6000


def test_batched_writes_rotate_and_keep_order_and_times(tmp_path):
    """write_many (a replay's recorded inputs) across file rotations: every message, in order,
    with its log time, in each file's metadata range, and the per-file counts add up."""
    times = [2_000_000_000 + i * 10_000_000 for i in range(4000)]
    with BagWriter(tmp_path / 'm', max_bytes=20_000, chunk_size=4096) as w:
        for a in range(0, 4000, 700):
            w.write_many('/speed', 'std_msgs/msg/Float64',
                         [(serialize_message(Float64(data=float(i))), times[i], None)
                          for i in range(a, min(a + 700, 4000))], reliable=False)
    bag = tmp_path / 'm'
    files = sorted(bag.glob('*.mcap'))
    assert len(files) >= 3
    msgs, _ = rosbags_messages(bag)
    assert [t for t, _ in msgs['/speed']] == times
    np.testing.assert_array_equal([m.data for _, m in msgs['/speed']], np.arange(4000.0))
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert [f['message_count'] for f in info['files']] == [mcap_summary(f)[2]['/speed']
                                                          for f in files]
    assert info['message_count'] == 4000


def test_writer_refuses_existing_bag(tmp_path):
    bag = _write(tmp_path / 'x', n=2)
    with pytest.raises(BagError, match='already there'):
        BagWriter(bag)


@pytest.mark.parametrize('name', ['talker.mcap', 'only_topics.mcap', 'cdr_test_0.mcap',
                                  'bag_with_topics_and_service_events.mcap'])
def test_real_rosbag2_files_read_and_have_no_speed(name):
    from gear_modal_ros.monitor.settings import MonitorSettings
    from gear_modal_ros.ros.replay import ReplayError, choose_source
    path = SAMPLES / name
    if not path.is_file():
        pytest.skip(f'{path} not on this machine')
    c = read_bag(path)
    assert c.topics and not c.problems
    with pytest.raises(ReplayError) as exc:
        choose_source(c.topics, MonitorSettings())
    msg = str(exc.value)
    assert 'no speed topic' in msg
    for t in c.topics:
        assert t in msg                         # lists what the bag holds
