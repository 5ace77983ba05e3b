"""Key builders: one namespace per run, and the relay's parsing of link keys."""

import pytest
import zenoh

from protocol import keys
from protocol.errors import ConfigError
from protocol.keys import RunNamespace

NS = RunNamespace("test-run")


def test_keys_live_under_the_run():
    assert keys.up(NS, "explorer-1", keys.STATUS) == "flocksight/test-run/up/explorer-1/status"
    assert keys.gcs_in(NS, "explorer-1", "detections") == "flocksight/test-run/gcs/in/explorer-1/detections"
    assert keys.truth(NS, "photographer-2") == "flocksight/test-run/sim/truth/photographer-2"


def test_gcs_inbox_covers_every_drone_topic_and_no_other_run():
    inbox = zenoh.KeyExpr(keys.gcs_in(NS, "*", "*"))
    assert inbox.includes(zenoh.KeyExpr(keys.gcs_in(NS, "explorer-1", "detections")))
    assert not inbox.intersects(zenoh.KeyExpr(keys.gcs_in(RunNamespace("other"), "explorer-1", "detections")))
    assert not inbox.intersects(zenoh.KeyExpr(keys.up(NS, "explorer-1", "detections")))


def test_split_link_key():
    assert keys.split_link_key(NS, keys.up(NS, "explorer-1", "status")) == ("up", "explorer-1", "status")
    assert keys.split_link_key(NS, keys.gcs_out(NS, "photographer-1", "ack")) == ("gcs/out", "photographer-1", "ack")
    assert keys.split_link_key(NS, "flocksight/other/up/explorer-1/status") is None
    assert keys.split_link_key(NS, "flocksight/test-run/up/explorer-1") is None


def test_bad_run_names():
    with pytest.raises(ConfigError):
        RunNamespace("has space")
    with pytest.raises(ConfigError):
        RunNamespace("a/b")
