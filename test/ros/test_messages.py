"""Message helpers of the ROS adapter that need no running node."""
from gear_modal_ros.ros.messages import SequenceGaps


def info(seq):
    return {'source_timestamp': 1, 'received_timestamp': 2,
            'publication_sequence_number': seq, 'reception_sequence_number': None}


def test_sequence_gaps_count_what_never_arrived():
    g = SequenceGaps()
    g.set_single(True)
    assert [g.gap(info(s)) for s in (5, 6, 9, 10, 20)] == [0, 0, 2, 0, 9]
    assert g.gap(info(1)) == 0 and g.gap(info(3)) == 1         # a restarted writer
    # unknown: no message info, an rmw without sequence numbers (0 or uint64 max)
    assert g.gap(None) == 0 and g.gap(info(None)) == 0
    assert g.gap(info(0)) == 0 and g.gap(info(2 ** 64 - 1)) == 0
    assert g.gap(info(7)) == 3                                   # 4..6 after 3


def test_sequence_gaps_are_not_judged_with_several_publishers():
    g = SequenceGaps()
    g.set_single(False)
    assert [g.gap(info(s)) for s in (100, 5000, 101, 5001)] == [0, 0, 0, 0]
    g.set_single(True)                        # the last number may be the other writer's
    assert g.gap(info(102)) == 0 and g.gap(info(104)) == 1
