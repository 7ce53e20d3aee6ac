"""bags: header stamps from CDR bytes, the gap detector, a recording in the way set aside."""

import pytest

from tentacle_bag import GapDetector, header_stamp_ns, typestore


def serialised_strain(sec: int, nanosec: int, *, big_endian: bool = False) -> bytes:
    store = typestore()
    Strain = store.types["tentacle_msgs/msg/Strain"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    message = Strain(header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id="bench"),
                     strain=1.2,
                     displacement_m=0.001)
    return bytes(store.serialize_cdr(message, "tentacle_msgs/msg/Strain",
                                     little_endian=not big_endian))


@pytest.mark.parametrize("big_endian", [False, True])
def test_header_stamp_is_read_from_the_cdr_bytes_in_either_byte_order(big_endian):
    data = serialised_strain(1_797_315_626, 518_675_000, big_endian=big_endian)
    assert header_stamp_ns(data) == 1_797_315_626_518_675_000


def test_a_silence_longer_than_the_threshold_is_one_gap_with_its_ends():
    gaps = GapDetector(threshold_s=0.5)
    stamps_ns = [0, 25_000_000, 50_000_000, 2_100_000_000,
                 2_125_000_000]  # 40 Hz, then 2.05 s of nothing
    found = [gaps.observe("/bench/strain", t) for t in stamps_ns]
    assert found[:3] == [None, None, None] and found[4] is None
    gap = found[3]
    assert (gap.topic, gap.last_s, gap.resumed_s) == ("/bench/strain", 0.05, 2.1)
    assert gap.length_s == pytest.approx(2.05)
    assert gaps.gaps == [gap]


def test_topics_are_watched_apart_and_late_or_repeated_stamps_are_not_gaps():
    gaps = GapDetector(threshold_s=0.5)
    assert gaps.observe("/bench/strain", 1_000_000_000) is None
    assert gaps.observe("/tentacle/joint_states",
                        3_000_000_000) is None  # another topic's first sample
    assert gaps.observe("/bench/strain", 1_000_000_000) is None  # a duplicate
    assert gaps.observe("/bench/strain", 900_000_000) is None  # out of order
    assert gaps.observe("/bench/strain", 1_400_000_000) is None  # 0.4 s: within the threshold
    assert gaps.gaps == []


def test_a_threshold_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="gap threshold"):
        GapDetector(0.0)


def test_a_recording_in_the_way_is_set_aside_not_deleted(tmp_path, capsys):
    from tentacle_bag import set_aside
    kept = []
    for n in range(2):
        stale = tmp_path / "run.partial"
        stale.mkdir()
        (stale / "bag.mcap").write_text(f"interrupted {n}")
        kept.append(set_aside(stale))
        assert not stale.exists()
    assert kept[0] != kept[1] and [(k / "bag.mcap").read_text()
                                   for k in kept] == ["interrupted 0", "interrupted 1"]
    assert "kept as" in capsys.readouterr().err


def write_strain_bag(path, topics):
    from tentacle_bag import BagWriter, rosbags_qos
    writer = BagWriter(path,
                       {t: ("tentacle_msgs/msg/Strain", rosbags_qos(reliable=False, depth=10))
                        for t in topics})
    for k in range(3):
        for topic in topics:
            writer.write(topic, 1_000_000_000 + k, serialised_strain(1, k))
    writer.close()


def test_a_bench_recorded_in_a_namespace_reads_by_the_stack_names(tmp_path):
    from tentacle_bag import bag_namespace, read_bag
    write_strain_bag(tmp_path / "bag",
                     ["/lab1/bench/strain", "/lab1/bench/strain_model", "/lab/notes"])
    assert bag_namespace(["/lab1/bench/strain", "/lab1/duty_cycle/applied",
                          "/lab/notes"]) == "/lab1"
    series = read_bag(tmp_path / "bag", ["/bench/strain"],
                      required=["/bench/strain", "/bench/strain_model"])
    assert list(series) == ["/bench/strain"] and len(series["/bench/strain"].messages) == 3
    # a topic outside the namespace keeps its name
    assert "/lab/notes" in read_bag(tmp_path / "bag")


def test_a_bag_of_two_benches_names_its_namespaces_and_reads_one_on_request(tmp_path):
    from tentacle_bag import BagError, read_bag
    write_strain_bag(tmp_path / "bag", ["/lab1/bench/strain", "/lab2/bench/strain"])
    with pytest.raises(BagError, match=r"2 namespaces \('/lab1', '/lab2'\).*namespace="):
        read_bag(tmp_path / "bag")
    series = read_bag(tmp_path / "bag", namespace="/lab2")
    assert set(series) == {"/bench/strain", "/lab1/bench/strain"}


def test_fixed_layout_columns_read_every_number_as_rosbags_does_and_anything_else_falls_back(
        tmp_path):
    """
    Fixed-layout columns equal rosbags' messages; anything else falls back.

    Strain, DutyCycle and BatteryState (float64, float32, int32, uint32, sequences, NaN,
    negatives) as numpy columns, equal bit for bit to rosbags' messages; a topic whose frame id
    changes mid-bag, or whose sequences change length, is deserialised message by message.
    """
    import numpy as np

    from tentacle_bag import BagWriter, field_value, read_bag, rosbags_qos

    store = typestore()
    T = store.types
    qos = rosbags_qos(reliable=False, depth=10)
    topics = {"/bench/strain": "tentacle_msgs/msg/Strain",
              "/duty_cycle/applied": "tentacle_msgs/msg/DutyCycle",
              "/bench/power": "sensor_msgs/msg/BatteryState",
              "/frames": "tentacle_msgs/msg/Strain",
              "/lengths": "tentacle_msgs/msg/DutyCycle"}
    writer = BagWriter(tmp_path / "bag", {t: (m, qos) for t, m in topics.items()})
    rng = np.random.default_rng(3)
    for k in range(50):
        stamp = T["builtin_interfaces/msg/Time"](sec=-5 + k, nanosec=999_999_000 - k)
        header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="bench")
        strain = np.nan if k == 7 else float(rng.normal())
        messages = {
            "/bench/strain": T["tentacle_msgs/msg/Strain"](header=header, strain=strain,
                                                           displacement_m=-1e-3 * k),
            "/duty_cycle/applied": T["tentacle_msgs/msg/DutyCycle"](
                header=header, channels=np.array([0, 1], dtype=np.uint8),
                duty=rng.random(2).astype(np.float32), sender="bench_pid"),
            "/bench/power": T["sensor_msgs/msg/BatteryState"](
                header=header, voltage=float(rng.random()), temperature=np.nan,
                current=-float(rng.random()),
                charge=np.nan, capacity=np.nan, design_capacity=np.nan, percentage=np.nan,
                power_supply_status=2,
                power_supply_health=0, power_supply_technology=3, present=True,
                cell_voltage=np.array([3.7, 3.6], dtype=np.float32),
                cell_temperature=np.array([], dtype=np.float32),
                location="pack", serial_number=""),
            "/frames": T["tentacle_msgs/msg/Strain"](
                header=T["std_msgs/msg/Header"](stamp=header.stamp,
                                                frame_id="bench" if k < 40 else "other"),
                strain=0.5, displacement_m=0.0),
            "/lengths": T["tentacle_msgs/msg/DutyCycle"](
                header=header, channels=np.array([0] * (1 + k % 2), dtype=np.uint8),
                duty=np.full(1 + k % 2, 0.25, dtype=np.float32), sender="x"),
        }
        for topic, message in messages.items():
            writer.write(topic, 2_000_000_000 + k * 25_000_000,
                         bytes(store.serialize_cdr(message, topics[topic])))
    writer.close()
    series = read_bag(tmp_path / "bag")
    for topic in ("/bench/strain", "/duty_cycle/applied", "/bench/power"):
        columns = series[topic].columns
        assert {"header.stamp.sec", "header.stamp.nanosec"} <= set(columns), topic
        for path, column in columns.items():
            expected = np.array([np.asarray(field_value(m, path),
                                            dtype=column.dtype) for m in series[topic].messages])
            assert column.tobytes() == expected.tobytes(), (topic, path)
    assert set(series["/duty_cycle/applied"].columns) >= {"duty"} \
        and "channels" not in series["/duty_cycle/applied"].columns
    assert np.isnan(series["/bench/strain"].values("strain")[7])
    assert series["/bench/strain"].stamp_s[0] == pytest.approx(-5 + 0.999999)
    for topic in ("/frames", "/lengths"):  # not one layout: rosbags read every message
        assert series[topic].columns == {} and len(series[topic].messages) == 50
    assert series["/frames"].values("header.frame_id")[-1] == "other"


def test_a_message_that_does_not_decode_is_named_even_among_fixed_layout_ones(tmp_path):
    from tentacle_bag import BagError, BagWriter, read_bag, rosbags_qos

    strain_qos = rosbags_qos(reliable=False, depth=10)
    writer = BagWriter(tmp_path / "bag",
                       {"/bench/strain": ("tentacle_msgs/msg/Strain", strain_qos)})
    for k in range(5):
        data = serialised_strain(1, k)
        writer.write("/bench/strain", 1_000_000_000 + k, data[:9] if k == 3 else data)
    writer.close()
    with pytest.raises(BagError, match="topic /bench/strain: a message does not decode"):
        read_bag(tmp_path / "bag")


def test_the_fast_write_path_writes_the_bytes_rosbags_own_write_does(tmp_path, monkeypatch):
    """
    The fast path of BagWriter writes the bytes rosbags' own Writer.write does.

    BagWriter.write puts MCAP records into rosbags' open chunk itself; the bag (every chunk,
    index and statistic, and metadata.yaml) is byte for byte what rosbags' Writer.write makes
    of the same messages, across chunk boundaries and out-of-order log times, but for the chunk
    CRCs, which BagWriter computes and rosbags leaves 0. (The periodic flush is BagWriter's own
    policy, not rosbags': off here, so the chunks close at rosbags' size.)
    """
    from tentacle_bag import BagWriter, rosbags_qos
    from tentacle_bag import writer as bag_writer

    monkeypatch.setattr(bag_writer, "FLUSH_PERIOD_S", 1e9)

    topics = {"/a": ("tentacle_msgs/msg/Strain", rosbags_qos(reliable=False, depth=10)),
              "/b": ("tentacle_msgs/msg/Strain", rosbags_qos(reliable=True, depth=1))}
    store = typestore()
    Strain, Header, Time = (store.types[f"{p}/msg/{n}"] for p, n in
                            (("tentacle_msgs", "Strain"), ("std_msgs", "Header"),
                             ("builtin_interfaces", "Time")))
    messages = [("/a" if k % 3 else "/b",
                 5_000_000_000 + 25_000_000 * k - (40_000_000 if k % 7 == 0 else 0),
                 bytes(store.serialize_cdr(Strain(header=Header(stamp=Time(sec=5 + k // 40,
                                                                           nanosec=k % 40),
                                                                frame_id="bench"),
                                                  strain=0.001 * k, displacement_m=0.0),
                                           "tentacle_msgs/msg/Strain")))
                for k in range(60_000)]
    for side in ("ours", "theirs"):
        (tmp_path / side).mkdir()
    ours, theirs = BagWriter(tmp_path / "ours" / "bag",
                             topics), BagWriter(tmp_path / "theirs" / "bag", topics)
    for topic, ns, data in messages:
        ours.write(topic, ns, data)
        theirs._writer.write(theirs.connections[topic], ns, data)  # rosbags' own path
    ours.close()
    theirs.close()
    assert ours.counts == {"/a": 40_000, "/b": 20_000}
    mine, reference = (bytearray((tmp_path / side / "bag" / "bag.mcap").read_bytes())
                       for side in ("ours", "theirs"))
    crcs = chunk_crcs(mine)
    assert len(crcs) >= 3 and all(stored == computed != 0 for stored, computed in crcs)
    for data in (mine, reference):
        for at in chunk_starts(data):
            data[at + bag_writer.CHUNK_CRC_OFFSET:at + bag_writer.CHUNK_CRC_OFFSET + 4] = bytes(4)
    identical = mine == reference  # a name, so that pytest does not diff megabytes on failure
    assert identical
    assert (tmp_path / "ours" / "bag" / "metadata.yaml").read_bytes() == \
        (tmp_path / "theirs" / "bag" / "metadata.yaml").read_bytes()
    assert (tmp_path / "ours" / "bag" / "bag.mcap").stat().st_size > 3 * 2**20  # several chunks


def chunk_starts(data: bytes) -> list[int]:
    """Return the file offsets of an MCAP file's Chunk records, walking its top-level records."""
    at, starts = 8, []
    while at < len(data):
        opcode, length = data[at], int.from_bytes(data[at + 1:at + 9], "little")
        if opcode == 0x06:
            starts.append(at)
        if opcode == 0x02:  # footer
            break
        at += 9 + length
    return starts


def chunk_crcs(data: bytes) -> list[tuple[int, int]]:
    """Return (stored CRC, CRC-32 of the records) of every chunk of an uncompressed MCAP file."""
    from binascii import crc32

    out = []
    for at in chunk_starts(data):
        stored = int.from_bytes(data[at + 33:at + 37], "little")
        compression_length = int.from_bytes(data[at + 37:at + 41], "little")
        size_at = at + 41 + compression_length
        size = int.from_bytes(data[size_at:size_at + 8], "little")
        out.append((stored, crc32(data[size_at + 8:size_at + 8 + size])))
    return out
