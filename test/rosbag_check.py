"""Independent read-back helpers (mcap reader, rosbags reader) used by several tests."""
import numpy as np


def rosbags_messages(bag_dir):
    """topic -> list of (log_time_ns, decoded message) with the independent rosbags reader.

    rclpy (Fast-CDR 2) pads some payloads to 8 bytes (eProsima/Fast-CDR#299); rosbags accepts
    at most 3 bytes of trailing padding, so up to 4 extra zero bytes are trimmed first. (Fast-CDR
    also aligns an EMPTY float64 sequence, which rosbags does not: JointStates written here
    always fill position, velocity and effort.)
    """
    from rosbags.rosbag2 import Reader
    from rosbags.serde import SerdeError
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(bag_dir) as r:
        for c, t, raw in r.messages():
            try:
                msg = ts.deserialize_cdr(raw, c.msgtype)
            except SerdeError:
                assert bytes(raw[-4:]) == b'\0' * 4, 'not just Fast-CDR padding'
                msg = ts.deserialize_cdr(raw[:-4], c.msgtype)
            out.setdefault(c.topic, []).append((t, msg))
        types = {c.topic: c.msgtype for c in r.connections}
    return out, types


def mcap_summary(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as fh:
        r = make_reader(fh)
        header = r.get_header()
        s = r.get_summary()
        chans = {c.topic: (s.schemas[c.schema_id], c) for c in s.channels.values()}
        counts = {s.channels[cid].topic: n for cid, n in s.statistics.channel_message_counts.items()}
        meta = [m for m in r.iter_metadata()]
    return header, chans, counts, meta


def level_of(status):
    lv = status.level
    return lv if isinstance(lv, int) else (lv[0] if isinstance(lv, (bytes, bytearray)) else int(np.asarray(lv).ravel()[0]))
