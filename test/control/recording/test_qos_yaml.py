"""offered_qos_profiles strings parse in rosbags' reader to the values we wrote."""

from __future__ import annotations

from rosbags.rosbag2.metadata import parse_qos

from svea_control.recording.qos_yaml import INFINITE_NS, OfferedQos, offered_qos_yaml


def test_round_trip_through_rosbags() -> None:
    text = offered_qos_yaml([OfferedQos("KEEP_LAST", 100, "RELIABLE", "TRANSIENT_LOCAL", "AUTOMATIC",
                                        deadline_ns=1_500_000_000),
                             OfferedQos(reliability="best_effort")])
    a, b = parse_qos(text)
    assert a.history.name == "KEEP_LAST" and a.depth == 100
    assert a.reliability.name == "RELIABLE" and a.durability.name == "TRANSIENT_LOCAL"
    assert (a.deadline.sec, a.deadline.nsec) == (1, 500_000_000)
    assert (a.lifespan.sec, a.lifespan.nsec) == divmod(INFINITE_NS, 1_000_000_000)
    assert b.reliability.name == "BEST_EFFORT"


def test_no_publisher_gives_an_empty_list() -> None:
    assert parse_qos(offered_qos_yaml([])) == []
