"""Store-and-forward: nothing leaves but by acknowledgement, and only ACKED topics go in."""

import pytest

from protocol import topics
from protocol.messages import PhotoRecord, Traffic
from protocol.transport.outbox import Outbox

PHOTO = PhotoRecord(
    t_s=1.0,
    drone_id="photographer-1",
    photo_id="photographer-1/p0001",
    p_W=(0.0, 0.0, 5.0),
    v_W=(0.0, 0.0, 0.0),
    q_BW=(1.0, 0.0, 0.0, 0.0),
    pois=(),
)


def test_resend_until_acked():
    box = Outbox(resend_interval_s=1.0)
    box.put(topics.PHOTO, "p1", "k/photo", PHOTO)
    assert box.due(0.0) == [("k/photo", PHOTO)]
    assert box.due(0.5) == []  # not yet due again
    assert box.due(1.0) == [("k/photo", PHOTO)]
    assert box.pending() == 1 and box.pending("photo") == 1 and box.pending("detections") == 0
    assert box.ack("photo", ["p1", "unknown"]) == 1
    assert box.due(5.0) == [] and box.pending() == 0


def test_ack_of_another_kind_does_not_drop():
    box = Outbox()
    box.put(topics.PHOTO, "x", "k", PHOTO)
    assert box.ack("detections", ["x"]) == 0
    assert box.pending_ids("photo") == ["x"]


def test_a_topic_not_acked_or_a_message_off_its_topic_is_refused_in_one_line():
    box = Outbox()
    traffic = Traffic(t_s=1.0, drone_id="photographer-1", others=())
    with pytest.raises(ValueError, match=r"^topic traffic is latest, not acked: nothing acknowledges it$"):
        box.put(topics.TRAFFIC, "t1", "k", traffic)
    with pytest.raises(ValueError, match=r"^Traffic is not carried on topic photo \(PhotoRecord\)$"):
        box.put(topics.PHOTO, "t1", "k", traffic)
    assert box.pending() == 0
    box.put(topics.PHOTO, "p1", "k", PHOTO)  # the same box takes what belongs
    assert box.pending("photo") == 1
