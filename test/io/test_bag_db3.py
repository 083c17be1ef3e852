"""rosbag2 sqlite3 bags (.db3, rosbag2's default storage before Jazzy): read like MCAP bags.

Every bag here is written by the independent ``rosbags`` library (its sqlite3 storage plugin)
and read back by it (AnyReader) as the reference; the older schema versions (1 to 3) are made
from such a bag by removing the tables and columns those versions did not have
(rosbag2_storage_sqlite3 ``sqlite_storage.cpp``). Damaged copies are cut short or overwritten
the way a killed copy or a bad disk leaves them.
"""
import hashlib
import os
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import ROOT
from gear_modal_ros.errors import BagError
from gear_modal_ros.io.bag import bag_files, read_bag, recover_bag

T0 = 1_700_000_000_000_000_000
DT = 10_000_000                                    # 100 Hz [ns]
N = 3000


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_HUMBLE)


def write_db3(bag, n=N, strings_every=100):
    """A rosbag2 sqlite3 bag by rosbags: /rotor_speed Float64 (n), /chatter String (n /
    strings_every, 3 kB each: overflow pages) and /joint JointState (n / 10)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = _typestore()
    f64, s, js = (ts.types[t] for t in ('std_msgs/msg/Float64', 'std_msgs/msg/String',
                                         'sensor_msgs/msg/JointState'))
    hdr, stamp = ts.types['std_msgs/msg/Header'], ts.types['builtin_interfaces/msg/Time']
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = {t: w.add_connection(t, ty, typestore=ts) for t, ty in (
            ('/rotor_speed', 'std_msgs/msg/Float64'), ('/chatter', 'std_msgs/msg/String'),
            ('/joint', 'sensor_msgs/msg/JointState'))}
        for i in range(n):
            t = T0 + i * DT
            w.write(c['/rotor_speed'], t, ts.serialize_cdr(f64(data=60.0 + 0.001 * i),
                                                          'std_msgs/msg/Float64'))
            if i % strings_every == 0:
                w.write(c['/chatter'], t + 1, ts.serialize_cdr(
                    s(data=f'{i:05d}' * 600), 'std_msgs/msg/String'))
            if i % 10 == 0:
                msg = js(header=hdr(stamp=stamp(sec=t // 10**9, nanosec=t % 10**9),
                                    frame_id='gearbox'), name=['pinion'],
                         position=np.array([0.1 * i]), velocity=np.array([2.0]),
                         effort=np.array([0.0]))
                w.write(c['/joint'], t + 2, ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
    return bag


def rosbags_read(bag):
    """[(topic, type, log time, bytes)] in rosbags' order, and topic -> (type, count)."""
    from rosbags.highlevel import AnyReader
    with AnyReader([bag], default_typestore=_typestore()) as r:
        msgs = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in r.messages()]
        topics = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
    return msgs, topics


def ours(contents):
    return [(m.topic, m.type, m.log_time_ns, m.data) for m in contents.messages]


def by_time(msgs):
    return sorted(msgs, key=lambda m: (m[2], m[0]))


@pytest.fixture(scope='module')
def db3_bag(tmp_path_factory):
    return write_db3(tmp_path_factory.mktemp('db3') / 'bag')


def test_db3_bag_reads_as_rosbags_reads_it(db3_bag):
    ref, topics = rosbags_read(db3_bag)
    c = read_bag(db3_bag)
    assert c.problems == []
    assert c.topics == topics                             # type and count of every topic
    assert ours(c) == by_time(ref)                        # every message, byte for byte
    assert all(m.publish_time_ns == m.log_time_ns for m in c.messages)   # none recorded
    # each message carries its own topic's type
    assert {m.topic: m.type for m in c.messages} == {t: ty for t, (ty, _) in topics.items()}
    single = read_bag(db3_bag / 'bag.db3')                # the .db3 file alone
    assert ours(single) == ours(c) and single.problems == []
    assert bag_files(db3_bag) == [db3_bag / 'bag.db3']
    assert read_bag(db3_bag, topics={'/joint'}).topics == topics
    assert {m.topic for m in read_bag(db3_bag, topics={'/joint'}).messages} == {'/joint'}


def test_reading_leaves_the_db3_file_untouched(db3_bag, tmp_path):
    before = hashlib.sha256((db3_bag / 'bag.db3').read_bytes()).hexdigest()
    listing = sorted(os.listdir(db3_bag))
    read_bag(db3_bag)
    assert hashlib.sha256((db3_bag / 'bag.db3').read_bytes()).hexdigest() == before
    assert sorted(os.listdir(db3_bag)) == listing          # no journal or lock file left


def _downgrade(bag, schema: int):
    """The bag as rosbag2 wrote it at ``schema`` (1: Dashing/Eloquent, 2: Foxy, 3: Humble);
    metadata.yaml as those versions wrote it (before version 4 the file paths start with the
    bag folder's name)."""
    db = bag / 'bag.db3'
    con = sqlite3.connect(db)
    con.execute('DROP TABLE message_definitions')
    con.execute('ALTER TABLE topics DROP COLUMN type_description_hash')
    if schema == 3:
        con.execute('UPDATE schema SET schema_version = 3')
    else:
        con.execute('DROP TABLE schema')
        con.execute('DROP TABLE metadata')
    if schema == 1:
        con.execute('ALTER TABLE topics DROP COLUMN offered_qos_profiles')
    con.commit()
    con.close()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    info['version'] = {1: 3, 2: 4, 3: 5}[schema]
    if schema == 1:
        info['relative_file_paths'] = ['renamed_since/bag.db3']   # the folder's old name
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))


@pytest.mark.parametrize('schema', [1, 2, 3])
def test_older_schema_versions_read_the_same(db3_bag, tmp_path, schema):
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(db3_bag, bag)
    _downgrade(bag, schema)
    cols = [r[1] for r in sqlite3.connect(bag / 'bag.db3').execute('PRAGMA table_info(topics)')]
    assert ('offered_qos_profiles' in cols) == (schema >= 2)
    ref, topics = rosbags_read(bag)
    c = read_bag(bag)
    assert c.problems == []                       # the v3 metadata path prefix is understood
    assert c.topics == topics and ours(c) == by_time(ref)
    assert ours(c) == ours(read_bag(db3_bag))


def _damaged(db3_bag, tmp_path, edit):
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(db3_bag, bag)
    db = bag / 'bag.db3'
    db.write_bytes(edit(db.read_bytes()))
    return bag


@pytest.mark.parametrize('size', [43_663, 167_936, 260_000])
def test_truncated_db3_keeps_what_it_can(db3_bag, tmp_path, size):
    """Cut short (inside a page, or at a page boundary: 167 936 = 41 pages): what its whole
    pages hold is read, nothing made up (a row straddling the cut would read as zeros after
    it), the loss said."""
    ref = set(ours(read_bag(db3_bag)))
    assert size < (db3_bag / 'bag.db3').stat().st_size
    bag = _damaged(db3_bag, tmp_path, lambda d: d[:size])
    c = read_bag(bag)
    got = ours(c)
    assert got and set(got) <= ref                         # nothing made up
    speeds = [m for m in got if m[0] == '/rotor_speed']
    assert 100 < len(speeds) < N
    text = ' | '.join(c.problems)
    assert ('ends inside page' in text) == (size % 4096 != 0) and 'unreadable' in text
    listed = sum(n for _, n in read_bag(db3_bag).topics.values())
    assert f'metadata.yaml lists {listed} messages in it, {len(got)} read' in text


@pytest.mark.parametrize('kind', ['noise', 'zeros'])
def test_overwritten_pages_are_skipped_and_the_rest_read(db3_bag, tmp_path, kind):
    """Three whole pages mid-file lost (a bad block): the rows around them read, nothing made
    up. (sqlite keeps no checksums: a damaged overflow page of a long message reads as other
    data; so only the short speed messages, in their leaf pages, are compared byte for
    byte.)"""
    ref = ours(read_bag(db3_bag))
    rng = np.random.default_rng(11)

    def edit(d):
        at, n = 4096 * 30, 3 * 4096
        return d[:at] + (rng.bytes(n) if kind == 'noise' else bytes(n)) + d[at + n:]
    c = read_bag(_damaged(db3_bag, tmp_path, edit))
    got = ours(c)
    assert {m[:3] for m in got} <= {m[:3] for m in ref}     # no topic, type or time made up
    speed = {m for m in got if m[0] == '/rotor_speed'}
    assert speed <= set(ref)
    assert 0.85 * len(ref) < len(got) < len(ref)            # only around the damage lost
    assert max(m[2] for m in speed) == T0 + (N - 1) * DT    # read on past the damage
    assert any('unreadable' in p and 'read on from rowid' in p for p in c.problems)


@pytest.mark.parametrize('kind, why', [
    ('empty', 'not a sqlite3 file (empty)'),
    ('noise', "not a sqlite3 file (no 'SQLite format 3' header)"),
    ('header', 'not a sqlite3 database (page size 0 in its header)'),
    ('schema', 'not a readable sqlite3 database'),
    ('other_db', 'no topics table (not a rosbag2 sqlite3 file)'),
])
def test_not_a_rosbag2_db3_is_refused_clearly(db3_bag, tmp_path, kind, why):
    f = tmp_path / 'x.db3'
    if kind == 'other_db':
        con = sqlite3.connect(f)
        con.execute('CREATE TABLE t(a)')
        con.commit()
        con.close()
    else:
        good = (db3_bag / 'bag.db3').read_bytes()
        f.write_bytes({'empty': b'', 'noise': np.random.default_rng(5).bytes(8192),
                       'header': good[:16] + bytes(84) + good[100:],
                       'schema': good[:100] + np.random.default_rng(6).bytes(3996)
                       + good[4096:]}[kind])                # page 1: the schema
    with pytest.raises(BagError, match=f'x.db3: {why}'.replace('(', r'\(').replace(')', r'\)')):
        read_bag(f)
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(db3_bag, bag)
    shutil.copy(f, bag / 'x.db3')                          # beside a good file: a note
    c = read_bag(bag)
    assert len(c.messages) == len(read_bag(db3_bag).messages)
    assert any(p.startswith(f'x.db3: {why}') for p in c.problems), c.problems
    assert 'x.db3: not listed in metadata.yaml; read anyway' in c.problems


def test_cli_replay_of_damaged_db3_names_the_problem(tmp_path):
    f = tmp_path / 'x.db3'
    f.write_bytes(b'SQLite format 3\x00' + bytes(200))
    r = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'replay', str(f), '--out',
                        str(tmp_path / 'o'), '--no-progress'], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert r.returncode == 2 and 'x.db3: not a sqlite3 database (page size 0' in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr and 'sqlite3.' not in r.stderr


def test_wal_journal_is_read(db3_bag, tmp_path):
    """A bag recorded with rosbag2's resilient preset (WAL journal) whose recorder died before
    a checkpoint: the messages only in its -wal file are read too."""
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(db3_bag, bag)
    code = ('import sqlite3, os, sys\n'
            'con = sqlite3.connect(sys.argv[1])\n'
            'con.execute("PRAGMA journal_mode=WAL")\n'
            'con.execute("PRAGMA wal_autocheckpoint=0")\n'
            'for i in range(50):\n'
            '    con.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?, ?)",'
            ' (%d + i, bytes(4) + bytes(8)))\n'
            'con.commit()\n'
            'os._exit(0)\n' % (T0 + N * DT))
    subprocess.run([sys.executable, '-c', code, str(bag / 'bag.db3')], check=True, timeout=60)
    assert (bag / 'bag.db3-wal').stat().st_size > 0
    c = read_bag(bag)
    speeds = [m for m in c.messages if m.topic == '/rotor_speed']
    assert len(speeds) == N + 50 and speeds[-1].log_time_ns == T0 + N * DT + 49


def test_recover_from_db3_writes_a_clean_mcap_bag(db3_bag, tmp_path):
    bag = _damaged(db3_bag, tmp_path, lambda d: d[:int(len(d) * 0.6)])
    contents, dst = recover_bag(bag, tmp_path / 'clean')
    files = sorted(p.name for p in dst.iterdir())
    assert files == ['clean_0.mcap', 'metadata.yaml']
    ref, topics = rosbags_read(dst)                        # read back independently
    assert by_time(ref) == ours(contents) and len(ref) > 0.5 * N
    assert ours(read_bag(dst)) == ours(contents)


@pytest.mark.parametrize('mode', ['message', 'file'])
def test_zstd_compressed_bags_read_as_rosbags_reads_them(tmp_path, mode):
    """rosbag2's compression (--compression-mode file or message, zstd), written by rosbags:
    the same messages as rosbags reads; a compressed file cut short is refused clearly."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    ts = _typestore()
    f64 = ts.types['std_msgs/msg/Float64']
    bag = tmp_path / 'bag'
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.set_compression(getattr(CompressionMode, mode.upper()), CompressionFormat.ZSTD)
    with w:
        c = w.add_connection('/rotor_speed', 'std_msgs/msg/Float64', typestore=ts)
        for i in range(500):
            w.write(c, T0 + i * DT, ts.serialize_cdr(f64(data=60.0 + i), 'std_msgs/msg/Float64'))
    assert (bag / 'bag.db3.zstd').exists() == (mode == 'file')
    ref, topics = rosbags_read(bag)
    c = read_bag(bag)
    assert c.problems == [] and c.topics == topics and ours(c) == by_time(ref)
    assert len(c.messages) == 500
    if mode == 'file':
        f = bag / 'bag.db3.zstd'
        f.write_bytes(f.read_bytes()[:100])
        with pytest.raises(BagError, match='bag.db3.zstd: zstd-compressed, and nothing of it '
                                           'decompresses'):
            read_bag(bag)
