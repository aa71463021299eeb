"""The shipped Foxglove layout is valid JSON, every panel in the layout tree is
configured, and every message path names a topic the recorder records and a
field the message type has (Foxglove itself is not run here)."""

from __future__ import annotations

import json
import re

from rosbags.typesys import Stores, get_typestore

from svea_control.core.config import config_dir
from svea_control.nodes.recorder import STACK_TOPICS
from svea_msgs_py import topics


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_layout_refers_to_recorded_topics_and_real_fields() -> None:
    layout = json.loads((config_dir() / "foxglove" / "svea_run.json").read_text())
    panels = layout["configById"]
    assert set(_leaves(layout["layout"])) == set(panels)
    recorded = {topics.fqn(t): STACK_TOPICS[t][0] for t in STACK_TOPICS}
    store = get_typestore(Stores.ROS2_JAZZY)
    paths = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    paths += [c[k] for c in panels.values() for k in ("topicToRender", "topicPath") if k in c]
    assert len(paths) >= 10
    for path in paths:
        m = re.match(r"^(/[\w/]+?)(?:\.(\w+)(?:\[\d+\])?)?$", path)
        assert m, path
        topic, field = m.groups()
        assert topic in recorded, f"{path}: {topic} is not recorded"
        if field:
            fields = [f[0] for f in store.fielddefs[recorded[topic]][1]]
            assert field in fields, f"{path}: {recorded[topic]} has no field {field}"
