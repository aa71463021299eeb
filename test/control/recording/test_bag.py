"""rosbag2 bag directories: metadata.yaml as rosbag2 (Jazzy) writes it; an independent
reader (rosbags.rosbag2.Reader) opens the directory as one bag whose counts and time range
are the parts' (read with the mcap library: the truth); a killed writer leaves a bag that
opens up to its last finished part and, after reindex, with every recovered message."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import parse_qos

from svea_control.cli.mcap_tool import main as mcap_main
from svea_control.recording import bag
from svea_control.recording.qos_yaml import OfferedQos, offered_qos_yaml
from svea_control.recording.reader import RunFileError, read_raw
from svea_control.recording.schema import type_hash
from svea_control.recording.writer import McapRunWriter, Topic, WriterOptions

from conftest import JS, joint_state_bytes

T0 = 1_765_800_000_000_000_000   # [ns] log times near December 2025
QOS = offered_qos_yaml([OfferedQos(), OfferedQos(depth=1000, reliability="best_effort")])
TOPICS = [Topic("/svea/joint_states", JS, QOS), Topic("/svea/tau_d", JS, offered_qos_yaml([OfferedQos()])),
          Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "[]")]


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def diag_bytes() -> bytes:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import serialize_message
    return serialize_message(DiagnosticArray())


def record(path: Path, n: int, options: WriterOptions, close: bool = True) -> McapRunWriter:
    """joint_states every ms from k = 0, tau_d from k = 37 (0.2 ms later), diagnostics every 100 ms."""
    clock = FakeClock()
    w = McapRunWriter(path, options, clock=clock)
    d = diag_bytes()
    for k in range(n):
        clock.t = k * 0.001
        if k == 0:
            w.add_topic(TOPICS[0])
        w.write(TOPICS[0].name, joint_state_bytes(k), T0 + k * 1_000_000)
        if k >= 37:
            if k == 37:
                w.add_topic(TOPICS[1])
            w.write(TOPICS[1].name, joint_state_bytes(k), T0 + k * 1_000_000 + 200_000)
        if k % 100 == 50:
            w.add_topic(TOPICS[2])
            w.write(TOPICS[2].name, d, T0 + k * 1_000_000 + 500)
    if close:
        w.close()
    return w


def truth(paths: list[Path]) -> dict:
    """Per-topic counts, time range and every (topic, log time) of MCAP files, read with mcap."""
    counts: dict[str, int] = {}
    stamps: list[tuple[str, int]] = []
    for p in paths:
        with open(p, "rb") as f:
            for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
                counts[ch.topic] = counts.get(ch.topic, 0) + 1
                stamps.append((ch.topic, m.log_time))
    times = [t for _, t in stamps]
    return {"counts": counts, "start": min(times), "end": max(times), "n": len(stamps), "stamps": sorted(stamps)}


def rosbags_view(d: Path) -> dict:
    """What rosbags.rosbag2.Reader, opening the bag directory, says and reads."""
    with Reader(d) as r:
        stamps = sorted((c.topic, t) for c, t, _ in r.messages())
        return {"counts": {c.topic: c.msgcount for c in r.connections}, "n": r.message_count,
                "start": r.start_time, "end": r.end_time, "duration": r.duration, "stamps": stamps,
                "qos": {c.topic: c.ext.offered_qos_profiles for c in r.connections}, "distro": r.ros_distro,
                "files": [f["path"] for f in r.storage.files]}


def assert_one_bag(d: Path, parts: list[Path]) -> dict:
    """rosbags opens ``d`` as one bag equal to its parts."""
    t, v = truth(parts), rosbags_view(d)
    assert v["counts"] == t["counts"]
    assert v["n"] == t["n"] == sum(t["counts"].values())
    assert v["start"] == t["start"]
    assert v["end"] == t["end"] + 1 and v["duration"] == t["end"] - t["start"] + 1   # rosbags: end exclusive
    assert v["stamps"] == t["stamps"]          # every message, each once (QoS and hash match the parts')
    assert v["files"] == [p.name for p in parts]
    return v


# -- the format ------------------------------------------------------------------------------------
def test_metadata_yaml_is_what_rosbag2_jazzy_writes(tmp_path) -> None:
    clock = FakeClock()
    w = McapRunWriter(tmp_path / "run", WriterOptions(), clock=clock)
    w.add_topic(Topic("/a", JS, offered_qos_yaml([OfferedQos()])))
    w.write("/a", joint_state_bytes(0), T0)
    w.write("/a", joint_state_bytes(1), T0 + 5)
    w.rotate()
    w.add_topic(Topic("/b", JS, "[]"))
    w.write("/b", joint_state_bytes(2), T0 + 20)
    w.close()
    inf = "\n".join(["              sec: 9223372036", "              nsec: 854775807"])
    h = type_hash(JS)
    expected = f"""rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 20
  starting_time:
    nanoseconds_since_epoch: {T0}
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /a
        type: sensor_msgs/msg/JointState
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
{inf}
            lifespan:
{inf}
            liveliness: automatic
            liveliness_lease_duration:
{inf}
            avoid_ros_namespace_conventions: false
        type_description_hash: {h}
      message_count: 2
    - topic_metadata:
        name: /b
        type: sensor_msgs/msg/JointState
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: {h}
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - run_0.mcap
    - run_1.mcap
  files:
    - path: run_0.mcap
      starting_time:
        nanoseconds_since_epoch: {T0}
      duration:
        nanoseconds: 5
      message_count: 2
    - path: run_1.mcap
      starting_time:
        nanoseconds_since_epoch: {T0 + 20}
      duration:
        nanoseconds: 0
      message_count: 1
  custom_data: ~
  ros_distro: jazzy
"""
    assert (tmp_path / "run" / "metadata.yaml").read_text() == expected
    # rosbag2's mcap plugin reads its own record in each part: the same document, without the top key
    with open(tmp_path / "run" / "run_1.mcap", "rb") as f:
        rec = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"][-1]
    assert yaml.safe_load(rec.metadata["serialized_metadata"]) == yaml.safe_load(expected)[
        "rosbag2_bagfile_information"]


def test_qos_in_metadata_yaml_equals_the_channels(tmp_path) -> None:
    """Version 9 writes the QoS as YAML nodes; rosbags matches a part's connections to the bag's
    by it (a mismatch would yield no message), so both must parse to the same profiles."""
    w = record(tmp_path / "q", 300, WriterOptions())
    v = rosbags_view(tmp_path / "q")
    for t in TOPICS:
        assert v["qos"][t.name] == parse_qos(t.offered_qos_profiles)
    assert len(v["qos"]["/svea/joint_states"]) == 2 and v["distro"] == "jazzy"
    assert w.files == [tmp_path / "q" / "q_0.mcap"]


# -- one bag from many parts -------------------------------------------------------------------------
def test_rosbags_opens_a_rotated_bag_as_one_equal_to_its_parts(tmp_path) -> None:
    d = tmp_path / "rot"
    w = record(d, 4000, WriterOptions(flush_period=0.01, rotate_bytes=30_000))
    assert len(w.files) >= 4
    assert_one_bag(d, w.files)
    info = yaml.safe_load((d / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [p.name for p in w.files]
    for entry, p in zip(info["files"], w.files):    # each part's own entry is that part's
        t = truth([p])
        assert entry == {"path": p.name, "starting_time": {"nanoseconds_since_epoch": t["start"]},
                         "duration": {"nanoseconds": t["end"] - t["start"]}, "message_count": t["n"]}
    assert {x["topic_metadata"]["name"]: x["message_count"] for x in info["topics_with_message_count"]} == \
        truth(w.files)["counts"]
    # our own reader: the directory, the parts in order, and the truth agree
    run, parts = read_raw(d), read_raw(w.files)
    assert run.path == d
    assert {t: run.count(t) for t in run.types} == {t: parts.count(t) for t in parts.types} == truth(w.files)["counts"]
    assert run.log_times == parts.log_times


def test_rotation_by_duration_names_and_lists_every_part(tmp_path) -> None:
    d = tmp_path / "dur"
    w = record(d, 3000, WriterOptions(flush_period=0.05, rotate_seconds=0.5))
    assert [p.name for p in w.files] == [f"dur_{k}.mcap" for k in range(6)]
    assert_one_bag(d, w.files)


# -- a killed writer ----------------------------------------------------------------------------------
def killed_copy(w: McapRunWriter, dst: Path) -> Path:
    """The bag directory as a SIGKILL leaves it: the files as they are while the writer is open."""
    shutil.copytree(w.bag, dst)
    return dst


def test_a_killed_writer_leaves_a_bag_that_reindex_completes(tmp_path) -> None:
    w = record(tmp_path / "live", 5000, WriterOptions(flush_period=0.1, rotate_bytes=40_000), close=False)
    flushed, written = w.messages_flushed, w.messages
    d = killed_copy(w, tmp_path / "killed")
    w.close()
    parts = sorted(d.glob("live_*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))   # their names kept
    assert len(parts) >= 3
    # metadata.yaml lists the finished parts: rosbags opens the bag as those
    assert_one_bag(d, parts[:-1])
    with pytest.raises(RunFileError, match=r"parts not in metadata.yaml: live_\d+\.mcap .*svea-mcap reindex"):
        read_raw(d)
    rep = bag.reindex(d)
    assert rep.recovered == [parts[-1].name] and rep.dropped == []
    assert (d / (parts[-1].name + ".truncated")).is_file()
    v = assert_one_bag(d, parts)      # every message of the recovered parts
    assert flushed <= v["n"] <= written and v["n"] > truth(parts[:-1])["n"]
    assert v["distro"] == "jazzy"
    # the joint states are contiguous from the first to the last recovered one
    js = [t for topic, t in v["stamps"] if topic == "/svea/joint_states"]
    assert js == [T0 + k * 1_000_000 for k in range(len(js))]
    text = (d / "metadata.yaml").read_text()
    assert bag.reindex(d).recovered == [] and (d / "metadata.yaml").read_text() == text   # idempotent
    assert read_raw(d).count("/svea/joint_states") == len(js)


def test_reindex_of_a_bag_killed_before_its_first_part_was_finished(tmp_path) -> None:
    w = record(tmp_path / "live", 800, WriterOptions(flush_period=0.1), close=False)
    d = killed_copy(w, tmp_path / "early")
    w.close()
    assert not (d / "metadata.yaml").exists()
    with pytest.raises(RunFileError, match=r"no metadata.yaml .*svea-mcap reindex"):
        read_raw(d)
    assert mcap_main(["reindex", str(d)]) == 0
    v = assert_one_bag(d, [d / "live_0.mcap"])
    assert 700 <= v["counts"]["/svea/joint_states"] < 800
    assert v["distro"] == "jazzy"      # from rosbag2's record, written when the part was opened


def test_reindex_leaves_out_a_part_with_nothing_recoverable(tmp_path) -> None:
    w = record(tmp_path / "z", 3000, WriterOptions(flush_period=0.01, rotate_bytes=30_000))
    (tmp_path / "z" / f"z_{len(w.files)}.mcap").write_bytes(b"")   # opened, never written
    (tmp_path / "z" / "metadata.yaml").unlink()
    rep = bag.reindex(tmp_path / "z")
    assert rep.dropped == [f"z_{len(w.files)}.mcap"] and rep.recovered == []
    assert (tmp_path / "z" / f"z_{len(w.files)}.mcap.truncated").exists()
    assert_one_bag(tmp_path / "z", w.files)


def test_reindex_and_info_refuse_what_is_not_a_bag(tmp_path, capsys) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "f.txt").write_text("x")
    for path in (tmp_path / "empty", tmp_path / "f.txt", tmp_path / "missing"):
        assert mcap_main(["reindex", str(path)]) == 2
        assert mcap_main(["info", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no MCAP parts" in err and "not a directory" in err and "no metadata.yaml" in err


def test_info_and_recover_take_a_bag_directory(tmp_path, capsys) -> None:
    import json
    w = record(tmp_path / "live", 3000, WriterOptions(flush_period=0.05, rotate_bytes=30_000), close=False)
    src = killed_copy(w, tmp_path / "src")
    w.close()
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    capsys.readouterr()
    assert mcap_main(["recover", str(src), "-o", str(tmp_path / "fixed")]) == 0
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before      # the input is left as it is
    fixed = sorted((tmp_path / "fixed").glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    # every part, renamed; the newest one only if any of it had reached the file (a part
    # opened by a rotation just before the kill may still be wholly in the writer's buffer,
    # and then the report says it was left out)
    parts = sorted((p for p in src.glob("live_*.mcap")), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    left_out = [ln for ln in capsys.readouterr().out.splitlines() if "left out" in ln]
    newest = parts[-1].name
    assert left_out in ([], [f"  left out {newest}: nothing recoverable (kept as {newest}.truncated)"]), left_out
    assert [p.name for p in fixed] == [f"fixed_{k}.mcap" for k in range(len(parts) - len(left_out))]
    v = assert_one_bag(tmp_path / "fixed", fixed)
    assert mcap_main(["recover", str(src), "-o", str(tmp_path / "fixed")]) == 2    # never over a bag
    capsys.readouterr()
    assert mcap_main(["info", str(tmp_path / "fixed"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["messages"] == v["n"] and out["bag"] == str(tmp_path / "fixed")
    assert [p["path"] for p in out["parts"]] == [p.name for p in fixed]
    assert sum(p["messages"] for p in out["parts"]) == v["n"]
    assert out["topics"]["/svea/joint_states"]["messages"] == v["counts"]["/svea/joint_states"]


# -- paths ---------------------------------------------------------------------------------------------
def test_output_names_a_new_bag_directory(tmp_path) -> None:
    a = bag.resolve_output("", default_parent=tmp_path / "record")
    assert a.parent == tmp_path / "record" and a.name.startswith("svea_") and a.name.endswith("Z")
    a.mkdir(parents=True)
    b = bag.resolve_output(str(tmp_path / "record") + "/")   # a trailing /: a new bag inside it
    assert b.parent == tmp_path / "record" and b != a
    assert bag.resolve_output(str(tmp_path / "new")) == tmp_path / "new"
    (tmp_path / "empty").mkdir()
    assert bag.resolve_output(str(tmp_path / "empty")) == tmp_path / "empty"
    with pytest.raises(bag.BagError, match=r"ends in \.mcap.*give '.*/run' for run/run_0\.mcap"):
        bag.resolve_output(str(tmp_path / "run.mcap"))
    w = record(tmp_path / "old", 10, WriterOptions())
    with pytest.raises(bag.BagError, match=r"old exists and holds a previous bag: a bag is never overwritten"):
        bag.resolve_output(str(tmp_path / "old"))
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "x").write_text("x")
    with pytest.raises(bag.BagError, match=r"stuff exists and holds files"):
        bag.resolve_output(str(tmp_path / "stuff"))
    with pytest.raises(bag.BagError, match="not a directory"):
        bag.resolve_output(str(tmp_path / "stuff" / "x"))


def test_replace_bag_removes_a_bag_and_nothing_else(tmp_path) -> None:
    assert not bag.replace_bag(tmp_path / "none")
    w = record(tmp_path / "run", 2000, WriterOptions(flush_period=0.01, rotate_bytes=30_000), close=False)
    d = killed_copy(w, tmp_path / "k")
    w.close()
    bag.reindex(d)
    assert bag.replace_bag(tmp_path / "run") and bag.replace_bag(d)
    assert not (tmp_path / "run").exists() and not d.exists()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "mine_0.mcap").write_bytes(b"")
    (tmp_path / "mine" / "notes.md").write_text("keep")
    with pytest.raises(bag.BagError, match=r"holds more than a bag \(notes.md\)"):
        bag.replace_bag(tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.md").exists()


def test_read_raw_refuses_a_bag_whose_listed_part_is_missing(tmp_path) -> None:
    w = record(tmp_path / "m", 3000, WriterOptions(flush_period=0.01, rotate_bytes=30_000))
    w.files[1].unlink()
    with pytest.raises(RunFileError, match=r"lists parts that are not there: .*m_1\.mcap"):
        read_raw(tmp_path / "m")
