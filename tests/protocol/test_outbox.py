"""Store-and-forward: nothing leaves but by acknowledgement."""

from protocol.transport.outbox import Outbox


def test_resend_until_acked():
    box = Outbox(resend_interval_s=1.0)
    box.put("photo", "p1", "k/photo", "payload")
    assert box.due(0.0) == [("k/photo", "payload")]
    assert box.due(0.5) == []  # not yet due again
    assert box.due(1.0) == [("k/photo", "payload")]
    assert box.pending() == 1 and box.pending("photo") == 1 and box.pending("detections") == 0
    assert box.ack("photo", ["p1", "unknown"]) == 1
    assert box.due(5.0) == [] and box.pending() == 0


def test_ack_of_another_kind_does_not_drop():
    box = Outbox()
    box.put("photo", "x", "k", 1)
    assert box.ack("detections", ["x"]) == 0
    assert box.pending_ids("photo") == ["x"]
