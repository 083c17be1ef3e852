"""Hostile and damaged bags: what a standard reader keeps is kept, what is not a bag is refused.

Every bag here is written by BagWriter with small chunks (many chunks per file), then damaged
the way an attack run did: a corrupted chunk length field, a killed writer with a flipped byte
in its first chunk, a metadata.yaml that lists too little or points outside, files that are no
MCAP file or no regular file, symlinks planted where the writer creates its files.
"""
import os
import struct
import subprocess
import sys
import threading

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from conftest import ROOT
from gear_modal_ros.errors import BagError
from gear_modal_ros.io.bag import BagWriter, bag_files, read_bag, recover_bag
from rosbag_check import rosbags_messages

N = 5000
DT = 10**7
T0 = 10**18
MAGIC = b'\x89MCAP0\r\n'
CHUNK_HEAD = 9 + 8 + 8 + 8 + 4 + 4           # opcode, length, times, size, crc, compression len


def demo(bag, n=N, chunk=2048, max_bytes=256 * 1024 * 1024, t0=T0):
    with BagWriter(bag, chunk_size=chunk, max_bytes=max_bytes) as w:
        for i in range(n):
            w.write('/rotor_speed', 'std_msgs/msg/Float64',
                    serialize_message(Float64(data=60.0 + 0.001 * i)), t0 + i * DT,
                    reliable=False)
    return bag


def chunk_indexes(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as fh:
        return make_reader(fh).get_summary().chunk_indexes


def mcap_count(path):
    """Messages the indexed mcap reader yields."""
    from mcap.reader import make_reader
    with open(path, 'rb') as fh:
        return sum(1 for _ in make_reader(fh).iter_messages())


def values(contents):
    return np.array([float(np.frombuffer(m.data[4:12], '<f8')[0]) for m in contents.messages])


def in_chunk(ci):
    """Messages of one chunk of a demo bag (one every DT, so from its time range)."""
    return (ci.message_end_time - ci.message_start_time) // DT + 1


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'gear_modal_ros', *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def within(seconds, fn):
    """fn() in a thread; fails (instead of hanging the run) if it does not return in time."""
    box = {}

    def target():
        try:
            box['value'] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test thread
            box['error'] = exc
    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f'still blocked after {seconds} s'
    if 'error' in box:
        raise box['error']
    return box['value']


# --------------------------------------------------------------------------------------------
# (1) a corrupted chunk length field

@pytest.mark.parametrize('bad_length', [123_456_789, 5, 2**64 - 1])
def test_corrupt_chunk_length_field_loses_nothing(tmp_path, bad_length):
    bag = demo(tmp_path / 'bag')
    f = bag / 'bag_0.mcap'
    cis = chunk_indexes(f)
    assert len(cis) > 50
    ci = cis[len(cis) // 2]
    data = bytearray(f.read_bytes())
    assert data[ci.chunk_start_offset] == 0x06
    data[ci.chunk_start_offset + 1:ci.chunk_start_offset + 9] = struct.pack('<Q', bad_length)
    f.write_bytes(bytes(data))
    # the standard readers keep everything ...
    assert mcap_count(f) == N
    msgs, _ = rosbags_messages(bag)
    assert len(msgs['/rotor_speed']) == N
    # ... and so do read_bag and recover_bag
    c = read_bag(bag)
    assert len(c.messages) == N and c.topics == {'/rotor_speed': ('std_msgs/msg/Float64', N)}
    np.testing.assert_allclose(values(c), 60.0 + 0.001 * np.arange(N))
    assert [p for p in c.problems if 'damaged record length' in p] and \
        f'byte {ci.chunk_start_offset}' in c.problems[0]
    rc, dst = recover_bag(bag, tmp_path / 'clean')
    assert len(rc.messages) == N
    assert len(rosbags_messages(dst)[0]['/rotor_speed']) == N == mcap_count(dst / 'clean_0.mcap')


def test_corrupt_chunk_length_in_unfinished_file_loses_nothing(tmp_path):
    """No summary to consult: the chunk is read by its contents, the walk goes on after it."""
    bag = demo(tmp_path / 'bag')
    f = bag / 'bag_0.mcap'
    cis = chunk_indexes(f)
    data = f.read_bytes()
    cut = data[:int(len(data) * 0.9)]
    f.write_bytes(cut)
    baseline = len(read_bag(bag).messages)
    assert 0.8 * N < baseline < N
    damaged = bytearray(cut)
    ci = cis[len(cis) // 2]
    damaged[ci.chunk_start_offset + 1:ci.chunk_start_offset + 9] = struct.pack('<Q', 10**9)
    f.write_bytes(bytes(damaged))
    c = read_bag(bag)
    assert len(c.messages) == baseline
    np.testing.assert_allclose(values(c), 60.0 + 0.001 * np.arange(baseline))
    assert any('damaged record length' in p for p in c.problems)


# --------------------------------------------------------------------------------------------
# (2) a killed writer, one flipped byte in its first chunk

def killed_with(tmp_path, damage):
    """A demo bag cut at 70 % (no summary, no footer); ``damage(data, first_chunk_index)``
    edits it. Returns (bag, messages of the cut bag before the damage, first chunk index)."""
    bag = demo(tmp_path / 'bag')
    f = bag / 'bag_0.mcap'
    ci = chunk_indexes(f)[0]
    data = f.read_bytes()
    data = bytearray(data[:int(len(data) * 0.7)])
    f.write_bytes(bytes(data))
    baseline = read_bag(bag)
    assert any('stopped at a damaged or unfinished part' in p for p in baseline.problems)
    damage(data, ci)
    f.write_bytes(bytes(data))
    return bag, len(baseline.messages), ci


def test_killed_bag_with_flipped_byte_in_first_chunk(tmp_path):
    def flip(data, ci):
        at = ci.chunk_start_offset + CHUNK_HEAD + len('zstd') + 8 + ci.compressed_size // 2
        data[at] ^= 0x5A
    bag, baseline, ci = killed_with(tmp_path, flip)
    assert baseline > 0.65 * N
    c = read_bag(bag)
    n = len(c.messages)
    assert n > 3000
    assert n == baseline - in_chunk(ci)                   # exactly the first chunk lost
    assert in_chunk(ci) > 10
    assert any(f'skipped a corrupt chunk at byte {ci.chunk_start_offset}' in p
               for p in c.problems)
    t = np.array([m.log_time_ns for m in c.messages])
    assert t[0] == ci.message_end_time + DT               # right after the damaged chunk
    np.testing.assert_allclose(values(c), 60.0 + 0.001 * (np.arange(n) + in_chunk(ci)))
    rc, dst = recover_bag(bag, tmp_path / 'clean')
    assert len(rc.messages) == n
    assert len(rosbags_messages(dst)[0]['/rotor_speed']) == n


def test_killed_bag_with_damaged_chunk_header_resynchronises(tmp_path):
    """The first chunk's compression-length field is garbage: no length can be trusted, so the
    reader scans on to the next chunk that decodes and reads everything from there."""
    def smash(data, ci):
        data[ci.chunk_start_offset + CHUNK_HEAD - 4:ci.chunk_start_offset + CHUNK_HEAD] = \
            b'\xff\xff\xff\x7f'
    bag, baseline, ci = killed_with(tmp_path, smash)
    c = read_bag(bag)
    assert len(c.messages) == baseline - in_chunk(ci) > 3000
    assert any(f'skipped bytes {ci.chunk_start_offset}..' in p and 'resumed at the chunk' in p
               for p in c.problems)


def test_cli_recover_of_killed_damaged_bag(tmp_path):
    def flip(data, ci):
        data[ci.chunk_start_offset + CHUNK_HEAD + len('zstd') + 8 + 40] ^= 0x01
    bag, baseline, ci = killed_with(tmp_path, flip)
    r = run_cli('recover', str(bag), '--out', str(tmp_path / 'clean'))
    assert r.returncode == 0, r.stderr
    n = int(r.stdout.split('recovered ')[1].split()[0])
    assert n == baseline - in_chunk(ci) > 3000
    assert 'skipped a corrupt chunk' in r.stdout


# --------------------------------------------------------------------------------------------
# (3) (4) what metadata.yaml lists

def two_files(tmp_path):
    bag = demo(tmp_path / 'bag', max_bytes=100_000)
    files = sorted(bag.glob('*.mcap'))
    assert [f.name for f in files] == ['bag_0.mcap', 'bag_1.mcap']
    counts = [mcap_count(f) for f in files]
    assert sum(counts) == N and min(counts) > 1000
    return bag, files, counts


def edit_metadata(bag, **changes):
    meta = bag / 'metadata.yaml'
    doc = yaml.safe_load(meta.read_text())
    doc['rosbag2_bagfile_information'].update(changes)
    meta.write_text(yaml.safe_dump(doc, sort_keys=False))


def test_file_not_listed_in_metadata_is_read_and_reported(tmp_path):
    bag, files, counts = two_files(tmp_path)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    edit_metadata(bag, relative_file_paths=['bag_0.mcap'], files=info['files'][:1])
    assert bag_files(bag) == files
    c = read_bag(bag)
    assert len(c.messages) == N
    np.testing.assert_allclose(values(c), 60.0 + 0.001 * np.arange(N))
    assert c.problems == ['bag_1.mcap: not listed in metadata.yaml; read anyway']


def test_listed_file_missing_is_reported(tmp_path):
    bag, files, counts = two_files(tmp_path)
    files[1].unlink()
    edit_metadata(bag, relative_file_paths=['bag_0.mcap', 'bag_1.mcap', 'bag_2.mcap'])
    c = read_bag(bag)
    assert len(c.messages) == counts[0]
    assert 'bag_1.mcap: listed in metadata.yaml but missing' in c.problems
    assert 'bag_2.mcap: listed in metadata.yaml but missing' in c.problems


def test_relative_file_paths_cannot_leave_the_bag(tmp_path):
    bag = demo(tmp_path / 'bag')
    other = demo(tmp_path / 'other', n=7, t0=2 * T0)          # a readable bag outside
    edit_metadata(bag, relative_file_paths=['../../../../etc/passwd', '../other/other_0.mcap',
                                            str(other / 'other_0.mcap'), 'bag_0.mcap'])
    os.symlink(other / 'other_0.mcap', bag / 'link.mcap')      # and a link out of the bag
    c = read_bag(bag)
    assert len(c.messages) == N                               # the 7 outside are not read
    assert max(m.log_time_ns for m in c.messages) < 2 * T0
    outside = [p for p in c.problems if 'outside the bag directory' in p]
    assert len(outside) == 4, c.problems
    assert any("'../../../../etc/passwd' not read" in p for p in outside)
    assert bag / 'link.mcap' not in bag_files(bag)


def test_only_escaping_paths_is_an_error(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
        'relative_file_paths': ['../../../../etc/passwd']}}))
    with pytest.raises(BagError, match='no .mcap or .db3 files.*leads outside the bag directory'):
        read_bag(bag)


# --------------------------------------------------------------------------------------------
# (5) (6) not an MCAP file, not a regular file

def header_only():
    from mcap.data_stream import RecordBuilder
    from mcap.records import Header
    rb = RecordBuilder()
    Header('ros2', 'x').write(rb)
    return MAGIC + rb.end()


NOT_MCAP = {
    'empty': (b'', 'empty'),
    'random': (np.random.default_rng(7).bytes(1024), 'no magic'),
    'short': (MAGIC[:5], 'no magic'),
    'header_only': (header_only(), 'magic and header only'),
    'no_header': (MAGIC + b'\x06' + bytes(40), 'no header record'),
}


@pytest.mark.parametrize('kind', sorted(NOT_MCAP))
def test_not_an_mcap_file_is_refused(tmp_path, kind):
    data, why = NOT_MCAP[kind]
    f = tmp_path / 'x.mcap'
    f.write_bytes(data)
    with pytest.raises(BagError, match=f'x.mcap: not an MCAP file \\({why}'):
        read_bag(f)
    # in a bag beside a good file: a note, and the good file is read
    bag = demo(tmp_path / 'bag', n=100)
    (bag / 'x.mcap').write_bytes(data)
    c = read_bag(bag)
    assert len(c.messages) == 100
    assert f'x.mcap: not an MCAP file ({why}' in ' | '.join(c.problems)


def test_wrong_magic_is_refused(tmp_path):
    good = demo(tmp_path / 'bag', n=100) / 'bag_0.mcap'
    f = tmp_path / 'x.mcap'
    f.write_bytes(b'\x89MCAP1\r\n' + good.read_bytes()[8:])
    with pytest.raises(BagError, match=r'x.mcap: not an MCAP file \(no magic\)'):
        read_bag(f)


def test_cli_replay_says_not_an_mcap_file(tmp_path):
    f = tmp_path / 'x.mcap'
    f.write_bytes(b'')
    r = run_cli('replay', str(f), '--out', str(tmp_path / 'o'), '--no-progress')
    assert r.returncode == 2 and 'not an MCAP file (empty)' in r.stderr, r.stderr
    assert 'no speed topic' not in r.stderr and 'Traceback' not in r.stderr


def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / 'x.mcap'
    os.mkfifo(fifo)
    with pytest.raises(BagError, match='x.mcap: a FIFO, not a regular file'):
        within(5, lambda: read_bag(fifo))
    with pytest.raises(BagError, match='a FIFO, not a regular file'):
        within(5, lambda: bag_files(fifo))
    bag = demo(tmp_path / 'bag', n=100)
    os.mkfifo(bag / 'y.mcap')
    (bag / 'z.mcap').mkdir()
    c = within(5, lambda: read_bag(bag))
    assert len(c.messages) == 100
    assert 'y.mcap: a FIFO, not a regular file' in c.problems
    assert 'z.mcap: a directory, not a regular file' in c.problems
    os.unlink(bag / 'metadata.yaml')
    os.mkfifo(bag / 'metadata.yaml')                        # nor a FIFO as metadata.yaml
    c = within(5, lambda: read_bag(bag))
    assert len(c.messages) == 100
    assert any(p.startswith('metadata.yaml: a FIFO') for p in c.problems)


def test_cli_replay_of_fifo_fails_fast(tmp_path):
    fifo = tmp_path / 'x.mcap'
    os.mkfifo(fifo)
    r = run_cli('replay', str(fifo), '--out', str(tmp_path / 'o'), '--no-progress')
    assert r.returncode == 2 and 'a FIFO, not a regular file' in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr


# --------------------------------------------------------------------------------------------
# (7) the writer never writes through a planted symlink

def test_symlink_at_metadata_tmp_is_not_followed(tmp_path):
    target = tmp_path / 'precious.txt'
    target.write_text('keep me')
    bag = tmp_path / 'bag'
    bag.mkdir()
    os.symlink(target, bag / 'metadata.yaml.tmp')
    demo(bag, n=200)
    assert target.read_text() == 'keep me'
    assert not os.path.lexists(bag / 'metadata.yaml.tmp')
    assert not (bag / 'metadata.yaml').is_symlink()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 200
    assert len(read_bag(bag).messages) == 200


@pytest.mark.parametrize('planted', ['bag_0.mcap', 'metadata.yaml'])
def test_symlink_at_an_output_name_is_refused(tmp_path, planted):
    target = tmp_path / 'precious.txt'
    target.write_text('keep me')
    bag = tmp_path / 'bag'
    bag.mkdir()
    os.symlink(target, bag / planted)
    with pytest.raises(BagError, match='already there'):
        BagWriter(bag)
    assert target.read_text() == 'keep me'


def test_symlink_planted_at_the_next_rotation_file_is_refused(tmp_path):
    target = tmp_path / 'precious.txt'
    target.write_text('keep me')
    bag = tmp_path / 'bag'
    w = BagWriter(bag, max_bytes=20_000, chunk_size=2048)
    os.symlink(target, bag / 'bag_1.mcap')
    with pytest.raises(BagError, match='bag_1.mcap: cannot create it: something is already'):
        for i in range(N):
            w.write('/s', 'std_msgs/msg/Float64', serialize_message(Float64(data=i)), T0 + i)
    written = i + 1
    with pytest.raises(BagError, match='bag_1.mcap'):        # and every later write
        w.write('/s', 'std_msgs/msg/Float64', serialize_message(Float64(data=0.0)), T0 + N)
    w.close()
    assert target.read_text() == 'keep me'
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == ['bag_0.mcap'] and info['message_count'] == written
    c = read_bag(bag / 'bag_0.mcap')
    assert len(c.messages) == written and not c.problems


def test_symlinked_bag_directory_is_refused(tmp_path):
    real = tmp_path / 'elsewhere'
    real.mkdir()
    os.symlink(real, tmp_path / 'bag')
    with pytest.raises(BagError, match='it is a symlink'):
        BagWriter(tmp_path / 'bag')
    assert list(real.iterdir()) == []
