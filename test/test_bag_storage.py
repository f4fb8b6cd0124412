"""Bag writer and recovery without DDS: format, both readers, truncation at any byte."""

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bag_fake_publisher import headless_series, write_series_bag  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STEPS = 300


@pytest.fixture(scope="module")
def run():
    return headless_series(STEPS)


def _mcap_file(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def read_anyreader(bag: Path):
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for c, ts, raw in r.messages():
            out.append((c.topic, ts, r.deserialize(raw, c.msgtype)))
    return types, out


def read_mcap(bag: Path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with _mcap_file(bag).open("rb") as f:
        rd = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = rd.get_summary()
        types = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
        for schema, ch, msg, dec in rd.iter_decoded_messages(log_time_order=False):
            out.append((ch.topic, msg.log_time, dec))
    return types, out, summary


def key_values(topic: str, m) -> tuple:
    """Comparable values of a message, from either reader's objects."""
    if topic == "/clock":
        return (m.clock.sec, m.clock.nanosec)
    if topic == "/odom":
        p, o, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.angular
        return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.child_frame_id,
                p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z)
    if hasattr(m, "position") and hasattr(m, "name"):
        return (m.header.stamp.sec, m.header.stamp.nanosec, tuple(m.name), tuple(float(x) for x in m.position),
                tuple(float(x) for x in m.velocity))
    if hasattr(m, "data"):
        return (m.data,)
    if hasattr(m, "level") and hasattr(m, "msg"):                       # rcl_interfaces/Log
        return (m.stamp.sec, m.stamp.nanosec, m.level, m.name, m.msg)
    if hasattr(m, "poses"):                                             # nav_msgs/Path
        return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, tuple(
            (p.header.stamp.sec, p.header.stamp.nanosec, p.pose.position.x, p.pose.position.y, p.pose.position.z,
             p.pose.orientation.z, p.pose.orientation.w) for p in m.poses))
    if hasattr(m, "markers"):                                           # visualization_msgs/MarkerArray
        return tuple((k.header.stamp.sec, k.header.stamp.nanosec, k.header.frame_id, k.id, k.type,
                      k.pose.position.x, k.pose.position.y, k.pose.position.z, k.scale.x,
                      k.color.r, k.color.g, k.color.b, tuple((q.x, q.y, q.z) for q in k.points)) for k in m.markers)
    if hasattr(m, "transforms"):                                        # tf2_msgs/TFMessage
        return tuple((t.header.stamp.sec, t.header.stamp.nanosec, t.header.frame_id, t.child_frame_id,
                      t.transform.translation.x, t.transform.rotation.w) for t in m.transforms)
    if hasattr(m, "changed_parameters"):
        return (m.node, tuple(p.name for p in m.new_parameters), tuple(p.name for p in m.changed_parameters))
    return (repr(type(m)),)


def assert_same_in_both_readers(bag: Path) -> dict[str, int]:
    """Both readers: same topics, types, counts and values; metadata.yaml agrees.  Returns the counts."""
    import yaml

    t_any, m_any = read_anyreader(bag)
    t_mcap, m_mcap, summary = read_mcap(bag)
    assert t_any == t_mcap
    assert len(m_any) == len(m_mcap)
    for topic in t_any:
        a = [(ts, key_values(topic, m)) for tp, ts, m in m_any if tp == topic]
        b = [(ts, key_values(topic, m)) for tp, ts, m in m_mcap if tp == topic]
        # equal log times (e.g. parameter events before the first sample) may come in any order
        order = lambda x: (x[0], repr(x[1]))  # noqa: E731
        assert sorted(a, key=order) == sorted(b, key=order), topic
    counts = {t: sum(1 for tp, _, _ in m_any if tp == t) for t in t_any}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == len(m_any)
    assert {x["topic_metadata"]["name"]: x["message_count"] for x in meta["topics_with_message_count"]} == counts
    assert {x["topic_metadata"]["name"]: x["topic_metadata"]["type"] for x in meta["topics_with_message_count"]} \
        == t_any
    assert meta["files"][0]["message_count"] == len(m_any)
    assert meta["relative_file_paths"] == [_mcap_file(bag).name]
    # message definitions embedded, with dependencies
    for sch in summary.schemas.values():
        assert sch.encoding == "ros2msg" and sch.data
    odom = next(s for s in summary.schemas.values() if s.name == "nav_msgs/msg/Odometry")
    assert b"MSG: std_msgs/Header" in odom.data and b"MSG: geometry_msgs/PoseWithCovariance" in odom.data
    assert summary.statistics.message_count == len(m_any)
    return counts


def assert_readable_by_both(bag: Path) -> dict[str, int]:
    """Lighter check: both readers open the bag and agree on topics and counts (metadata too); the
    last message of every topic decodes in both.  Returns the counts."""
    import yaml
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    counts: dict[str, int] = {}
    last_any = {}
    with AnyReader([bag]) as r:
        for c, ts, raw in r.messages():
            counts[c.topic] = counts.get(c.topic, 0) + 1
            last_any[c.topic] = (c, raw)
        values_any = {t: key_values(t, r.deserialize(raw, c.msgtype)) for t, (c, raw) in last_any.items()}
    counts_mcap: dict[str, int] = {}
    last_mcap = {}
    with _mcap_file(bag).open("rb") as f:
        rd = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, ch, msg in rd.iter_messages():
            counts_mcap[ch.topic] = counts_mcap.get(ch.topic, 0) + 1
            last_mcap[ch.topic] = (schema, msg)
        dec = DecoderFactory()
        values_mcap = {t: key_values(t, dec.decoder_for("cdr", s)(m.data)) for t, (s, m) in last_mcap.items()}
    assert counts == counts_mcap
    assert values_any == values_mcap
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    meta_counts = {x["topic_metadata"]["name"]: x["message_count"] for x in meta["topics_with_message_count"]}
    assert {k: v for k, v in meta_counts.items() if v} == counts
    return {**meta_counts, **counts}


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_written_bag_reads_the_same_in_both_readers(tmp_path, run, compression):
    res, h = run
    bag = tmp_path / "bag"
    write_series_bag(bag, res.series, h, compression=compression, chunk_bytes=16 * 1024,
                     run_info={"controller": "proposed"})
    counts = assert_same_in_both_readers(bag)
    for t in ("/clock", "/odom", "/controller/reference", "/controller/internals", "/rotor_speeds"):
        assert counts[t] == STEPS
    # many small chunks, each indexed
    _, _, summary = read_mcap(bag)
    assert len(summary.chunk_indexes) > 5
    if compression == "zstd":
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)


def test_cdr_stamp_reads_header_and_clock():
    from sim_node.bag.storage import cdr_stamp_ns, first_field_is_stamp, typestore

    ts = typestore()
    T = ts.types
    clk = bytes(ts.serialize_cdr(T["rosgraph_msgs/msg/Clock"](clock=T["builtin_interfaces/msg/Time"](
        sec=12, nanosec=345)), "rosgraph_msgs/msg/Clock"))
    assert cdr_stamp_ns(clk) == 12_000_000_345
    assert first_field_is_stamp("nav_msgs/msg/Odometry")
    assert first_field_is_stamp("rcl_interfaces/msg/ParameterEvent")
    assert first_field_is_stamp("rcl_interfaces/msg/Log")
    assert not first_field_is_stamp("std_msgs/msg/String")


def _unclosed_copy(src_writer, tmp_path: Path, name: str) -> Path:
    """Copy of the bytes an unclosed writer has on disk (what a SIGKILL leaves)."""
    st = src_writer.storage
    st.bio.flush()
    bag = tmp_path / name
    bag.mkdir()
    shutil.copyfile(st.path, bag / f"{name}.mcap")
    return bag


def test_unclosed_writer_loses_only_the_open_chunk(tmp_path, run):
    from sim_node.bag.recover import needs_recovery, recover

    res, h = run
    w = write_series_bag(tmp_path / "live", res.series, h, chunk_bytes=16 * 1024, close=False)
    in_chunks = w.message_count - sum(len(v) for v in w.storage.chunk.msgs.values())
    bag = _unclosed_copy(w, tmp_path, "killed")
    w.close()
    assert needs_recovery(bag)
    from rosbags.highlevel import AnyReader

    with pytest.raises(Exception):
        with AnyReader([bag]):
            pass
    out = recover(bag)
    assert out.status == "recovered"
    assert needs_recovery(bag) is None
    counts = assert_same_in_both_readers(bag)
    assert sum(counts.values()) == in_chunks
    assert counts["/odom"] >= STEPS - 60        # a 16 KiB chunk holds < 60 steps
    meta = (bag / "metadata.yaml").read_text()
    assert "quadsil.recovered" in meta and "quadsil.run_info" in meta


@pytest.mark.slow
def test_recover_at_any_cut(tmp_path, run):
    """Cut the file at many byte offsets: recovery keeps every complete chunk, both readers open it."""
    from sim_node.bag.recover import recover, scan_mcap

    res, h = run
    full = tmp_path / "full"
    write_series_bag(full, res.series, h, chunk_bytes=16 * 1024)
    data = _mcap_file(full).read_bytes()
    n_total = len(scan_mcap(_mcap_file(full)).messages)
    prev_kept = -1
    rng = np.random.default_rng(1)
    cuts = sorted({int(x) for x in rng.integers(9, len(data), 6)} | {len(data) // 2, len(data) - 1, 200})
    for i, cut in enumerate(cuts):
        bag = tmp_path / f"cut{i}"
        bag.mkdir()
        (bag / f"cut{i}.mcap").write_bytes(data[:cut])
        try:
            out = recover(bag)
        except Exception as exc:  # only allowed when nothing but the header survived
            assert "no channel" in str(exc), exc
            continue
        kept = out.messages
        assert kept <= n_total
        assert kept >= prev_kept            # a longer prefix never keeps less
        prev_kept = kept
        (assert_same_in_both_readers if i % 3 == 0 else assert_readable_by_both)(bag)


def test_complete_bag_left_alone_and_metadata_rebuilt(tmp_path, run):
    from sim_node.bag.recover import recover

    res, h = run
    bag = tmp_path / "ok"
    write_series_bag(bag, res.series, h)
    before = _mcap_file(bag).read_bytes()
    assert recover(bag).status == "ok"
    (bag / "metadata.yaml").unlink()
    out = recover(bag)
    assert out.status == "reindexed"
    assert_same_in_both_readers(bag)
    assert len(_mcap_file(bag).read_bytes()) > 0 and before[:8] == _mcap_file(bag).read_bytes()[:8]


def _cli(argv) -> int:
    """`quadsil bag-recover ...` (parser built from the command module, registered in cli or not)."""
    import argparse

    from sim_node.commands import bag_recover

    p = argparse.ArgumentParser(prog="quadsil")
    bag_recover.register(p.add_subparsers())
    args = p.parse_args(argv)
    return args.func(args)


def test_bag_recover_cli(tmp_path, run):
    main = _cli
    res, h = run
    w = write_series_bag(tmp_path / "live", res.series, h, chunk_bytes=16 * 1024, close=False)
    bag = _unclosed_copy(w, tmp_path, "killed")
    w.close()
    assert main(["bag-recover", str(bag)]) == 0
    assert main(["bag-recover", str(bag)]) == 0          # idempotent: already complete
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["bag-recover", str(empty)]) == 1
