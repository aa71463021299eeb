"""ros2msg schemas and type hashes, checked against rosbags' independent
implementation of the .msg grammar and of RIHS01 hashing."""

from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from svea_control.recording.schema import SEPARATOR, SchemaError, dependencies, ros2msg_schema, type_hash

TYPES = ["sensor_msgs/msg/JointState", "diagnostic_msgs/msg/DiagnosticArray", "rcl_interfaces/msg/ParameterEvent",
         "rosgraph_msgs/msg/Clock"]


def _store_from_schema(type_name: str):
    """Register every definition in our schema text with an empty rosbags typestore."""
    text = ros2msg_schema(type_name)
    parts = text.split(SEPARATOR + "\n")
    store = get_typestore(Stores.EMPTY)
    types = get_types_from_msg(parts[0], type_name)
    for part in parts[1:]:
        head, body = part.split("\n", 1)
        assert head.startswith("MSG: ")
        pkg, name = head[5:].split("/")
        types.update(get_types_from_msg(body, f"{pkg}/msg/{name}"))
    store.register(types)
    return store


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_is_complete_and_hashes_match_rosbags(type_name: str) -> None:
    store = _store_from_schema(type_name)  # fails if a dependency is missing from the text
    assert store.hash_rihs01(type_name) == type_hash(type_name)


def test_dependencies_once_each_depth_first() -> None:
    text = ros2msg_schema("diagnostic_msgs/msg/DiagnosticArray")
    heads = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert heads == ["MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue",
                     "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert dependencies("sensor_msgs/msg/JointState") == ["std_msgs/Header"]


def test_unknown_type_names_the_type() -> None:
    with pytest.raises(SchemaError, match="no_such_pkg/msg/Nope"):
        ros2msg_schema("no_such_pkg/msg/Nope")
    with pytest.raises(SchemaError, match="expected pkg/msg/Type"):
        type_hash("JointState")


def test_the_environments_own_share_is_searched_without_ament_prefix_path(monkeypatch, tmp_path) -> None:
    # a venv with ROS from PyPI holds share/<pkg>/msg under sys.prefix; a run started without
    # a sourced setup (AMENT_PREFIX_PATH unset) must still find the schemas it records with
    import sys

    from svea_control.recording import schema

    share = tmp_path / "share" / "demo_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Ping.msg").write_text("int32 seq\n")
    schema.msg_text.cache_clear()
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    try:
        assert schema.msg_text("demo_msgs/msg/Ping") == "int32 seq\n"
        with pytest.raises(SchemaError, match=f"nor in {tmp_path}"):
            schema.msg_text("demo_msgs/msg/Pong")
    finally:
        schema.msg_text.cache_clear()
