"""Bags as the field records them: a log time that goes back, a speed topic whose type
changes midway, conflicting samples at one time. Each ends in a clear state with its reason
counted, and the zone passages after it are still seen."""
import struct

import pytest
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from std_msgs.msg import Float32, String

from conftest import CONFIG
from gear_modal_ros.io.bag import read_bag, schema_text
from gear_modal_ros.io.params import load_params_file
from gear_modal_ros.monitor.levels import Level
from gear_modal_ros.ros.demo_bag import write_demo_bag
from gear_modal_ros.ros.replay import replay

SPEED = '/rotor_speed'
SWITCH_S = 120.0                    # where each bag below changes (the demo is 240 s long)


def write_mcap(path, records):
    """An MCAP written by the mcap library itself, as given: (topic, type, data, log_time_ns)
    in recorded order, one channel per (topic, type)."""
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        schemas, chans = {}, {}
        for topic, ty, data, t_ns in records:
            if ty not in schemas:
                schemas[ty] = w.register_schema(ty, 'ros2msg', schema_text(ty).encode())
            if (topic, ty) not in chans:
                chans[topic, ty] = w.register_channel(topic, 'cdr', schemas[ty])
            w.add_message(chans[topic, ty], log_time=t_ns, data=data, publish_time=t_ns)
        w.finish()
    return path


@pytest.fixture(scope='module')
def demo(tmp_path_factory, demo_cache_home):
    tmp = tmp_path_factory.mktemp('field')
    write_demo_bag(tmp / 'demo')
    msgs = [m for m in read_bag(tmp / 'demo', order='recorded').messages if m.topic == SPEED]
    cfg = load_params_file(CONFIG / 'monitor.yaml').replace(
        zone_cache_dir=str(demo_cache_home / 'gear_modal_ros'))
    base = replay(tmp / 'demo', cfg, tmp / 'out')
    return tmp, msgs, cfg, base


def _statuses(res):
    """Every DiagnosticStatus the replay recorded on /diagnostics, as recorded, with its
    log time: [(t_ns, status)]."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    msgs = read_bag(res.run_dir / 'bag', topics={'/diagnostics'}, order='recorded').messages
    return [(m.log_time_ns, st) for m in msgs
            for st in deserialize_message(m.data, DiagnosticArray).status]


def _passages(res):
    return [(e.mode, e.cause, e.event) for e in res.events]


def _after(msgs, t_s):
    t0 = msgs[0].log_time_ns
    return [m for m in msgs if m.log_time_ns - t0 >= t_s * 1e9]


def test_log_time_going_back_is_a_new_segment_and_the_zone_passages_are_still_seen(demo):
    tmp, msgs, cfg, base = demo
    assert base.time_reversals == [] and base.rejections == {}
    cut = msgs[0].log_time_ns + int(SWITCH_S * 1e9)
    back_ns = 30 * 10 ** 9
    recs = [(SPEED, m.type, m.data, m.log_time_ns - (back_ns if m.log_time_ns >= cut else 0))
            for m in msgs]
    res = replay(write_mcap(tmp / 'back.mcap', recs), cfg, tmp / 'out')
    assert res.samples == len(msgs)
    assert [back for _, back in res.time_reversals] == [pytest.approx(30.0 - 0.05, abs=1e-6)]
    assert any('went back 1 time(s) (29.950 s' in p for p in res.problems), res.problems
    assert 'jump' not in res.rejections, res.rejections
    # every zone entered and left before and after the reversal, as on the monotonic bag
    assert _passages(res) == _passages(base)
    # the speed input status in the replay's bag says so: WARN, with the count
    inputs = [(t, st) for t, st in _statuses(res) if st.name.endswith(': speed input')]
    t_back = res.time_reversals[0][0]
    said = [((t - t_back) * 1e-9, st.level) for t, st in inputs
            if 'time went back 30.0 s (1 time reversal' in st.message]
    # said at once, a WARN for RECENT_S (10 s), then OK with the count to the end
    assert said and said[0][0] < 0.1, said[:3]
    assert {lv for dt, lv in said if dt < 9.9} == {Level.WARN.to_bytes(1, 'little')}
    assert {lv for dt, lv in said if dt > 10.1} == {Level.OK.to_bytes(1, 'little')}
    assert {kv.key: kv.value for kv in inputs[-1][1].values}['time_reversals'] == '1'


def test_a_speed_topic_turning_string_is_never_read_as_a_speed_and_goes_stale(demo):
    tmp, msgs, cfg, _ = demo
    late = set(id(m) for m in _after(msgs, SWITCH_S))
    recs = []
    for m in msgs:
        if id(m) in late:       # the same speed, now as text on the same topic
            rpm = struct.unpack_from('<d', m.data, 4)[0]
            recs.append((SPEED, 'std_msgs/msg/String',
                         serialize_message(String(data=f'{rpm:.3f}')), m.log_time_ns))
        else:
            recs.append((SPEED, m.type, m.data, m.log_time_ns))
    res = replay(write_mcap(tmp / 'string.mcap', recs), cfg, tmp / 'out')
    assert res.samples == len(msgs) - len(late)
    assert res.rejections == {'wrong type std_msgs/msg/String': len(late)}
    assert any('holds messages of several types' in p for p in res.problems), res.problems
    t_switch = msgs[0].log_time_ns * 1e-9 + SWITCH_S
    overall = [c for c in res.changes if c.mode == 0 and c.t_s > t_switch]
    # STALE within stale_s of the switch, and never OK again
    assert overall and overall[-1].new == Level.STALE
    assert overall[0].t_s - t_switch < cfg.prediction.stale_s + 0.5
    assert all(c.new == Level.STALE for c in overall), [(c.t_s, c.new) for c in overall]


def test_a_speed_topic_turning_float32_is_decoded_by_its_own_type(demo):
    tmp, msgs, cfg, base = demo
    late = set(id(m) for m in _after(msgs, SWITCH_S))
    recs = []
    for m in msgs:
        if id(m) in late:
            rpm = struct.unpack_from('<d', m.data, 4)[0]
            recs.append((SPEED, 'std_msgs/msg/Float32', serialize_message(Float32(data=rpm)),
                         m.log_time_ns))
        else:
            recs.append((SPEED, m.type, m.data, m.log_time_ns))
    res = replay(write_mcap(tmp / 'float32.mcap', recs), cfg, tmp / 'out')
    assert res.samples == len(msgs) and res.rejections == {}
    assert any('std_msgs/msg/Float32 (%d)' % len(late) in p for p in res.problems)
    assert _passages(res) == _passages(base)


def test_conflicting_samples_at_one_time_keep_the_first_and_are_counted(demo):
    tmp, msgs, cfg, base = demo
    fakes = set(id(m) for m in _after(msgs, 100.0)[:800])        # 40 s of a second publisher
    recs = []
    for m in msgs:
        recs.append((SPEED, m.type, m.data, m.log_time_ns))
        if id(m) in fakes:
            rpm = struct.unpack_from('<d', m.data, 4)[0]
            recs.append((SPEED, m.type, m.data[:4] + struct.pack('<d', 0.6 * rpm),
                         m.log_time_ns))
    res = replay(write_mcap(tmp / 'dup.mcap', recs), cfg, tmp / 'out')
    assert res.rejections == {'duplicate time, other value': len(fakes)}
    assert _passages(res) == _passages(base)
    assert any(f'{len(fakes)} input messages not used: duplicate time, other value' in p
               for p in res.problems), res.problems
