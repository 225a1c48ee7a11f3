"""Reading recordings without ROS: locate the MCAP of a recording folder, summarize it, iterate
its (decoded) messages, and recover a recording whose recorder was killed.

A recording folder holds ``<name>_0.mcap`` + ``metadata.yaml`` when the recorder stopped
cleanly. After SIGKILL only ``<name>_0.mcap.part`` is there: no summary or index, and the last
chunk (≤ 64 kB of compressed messages) may be cut off. ``recover`` stream-reads every complete
record, writes a proper indexed MCAP and metadata.yaml beside it, and keeps the original as
``<name>_0.mcap.interrupted`` (nothing is deleted).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"


class RecordingError(ValueError):
    """A path is not a readable recording; the message says why and what to do."""


def find_mcaps(path) -> list[Path]:
    """The MCAP files of a recording folder in their order (``NAME_0.mcap``, ``NAME_1.mcap``,
    … of a split bag), or ``[path]`` for a file."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such file or folder")
    if path.is_dir():
        files = sorted(path.glob("*.mcap"), key=_file_index)
        parts = sorted(path.glob("*.mcap.part"))
        if parts:
            raise RecordingError(f"{path}: the recording was interrupted ({parts[0].name}); "
                                 f"run 'evtol-planner recover {path}' first")
        if not files:
            raise RecordingError(f"{path}: no .mcap file in this folder")
        return files
    with open(path, "rb") as fh:
        if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(f"{path}: not an MCAP file (bad magic bytes)")
    if path.name.endswith(".part"):
        raise RecordingError(f"{path}: an interrupted recording; run 'evtol-planner recover {path.parent}' first")
    return [path]


def find_mcap(path) -> Path:
    """The (first) MCAP file of a recording folder, or the file itself."""
    return find_mcaps(path)[0]


def _file_index(path: Path) -> tuple:
    """(name, k) of ``NAME_k.mcap`` (``NAME_k.mcap.part``), so that _10 sorts after _9."""
    stem = path.name.split(".mcap")[0]
    name, _, k = stem.rpartition("_")
    return (name, int(k)) if k.isdigit() else (stem, 0)


@dataclass
class TopicInfo:
    topic: str
    type_name: str
    count: int
    offered_qos: list = None          # its publishers' QoS as recorded (rosbag2 version-9 dicts)
    type_hash: str = ""


def _channel_description(channel) -> tuple:
    """(offered QoS profiles, type hash) from a channel's metadata, as the recorder writes them."""
    import yaml

    metadata = channel.metadata or {}
    text = metadata.get("offered_qos_profiles", "")
    try:
        qos = list(yaml.safe_load(text) or []) if text else []
    except yaml.YAMLError:
        qos = []
    return qos, metadata.get("topic_type_hash", "")


@dataclass
class RecordingInfo:
    path: Path
    topics: list
    start_ns: int
    end_ns: int

    @property
    def duration_s(self):
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def count(self):
        return sum(t.count for t in self.topics)


def _summary(mcap_path):
    from mcap.reader import make_reader

    try:
        with open(mcap_path, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception as exc:   # truncated or corrupt: the mcap library raises several types
        raise RecordingError(f"{mcap_path}: unreadable MCAP ({type(exc).__name__}: {exc})") from exc
    if summary is None or summary.statistics is None:
        raise RecordingError(f"{mcap_path}: the MCAP has no summary (truncated?); try 'evtol-planner recover'")
    return summary


def recording_info(path) -> RecordingInfo:
    """Topics, counts and the time span over every file of the recording."""
    files = find_mcaps(path)
    topics, start, end = {}, None, None
    for mcap_path in files:
        summary = _summary(mcap_path)
        stats = summary.statistics
        for cid, ch in sorted(summary.channels.items()):
            count = stats.channel_message_counts.get(cid, 0)
            if ch.topic in topics:
                topics[ch.topic].count += count
            else:
                topics[ch.topic] = TopicInfo(ch.topic, summary.schemas[ch.schema_id].name, count,
                                             *_channel_description(ch))
        if stats.message_count:
            start = stats.message_start_time if start is None else min(start, stats.message_start_time)
            end = stats.message_end_time if end is None else max(end, stats.message_end_time)
    return RecordingInfo(files[0], list(topics.values()), start or 0, end or 0)


def iter_messages(path, topics=None, decode=True):
    """(topic, type name, log time ns, message) in log-time order, file after file; ``message``
    is decoded (mcap_ros2 dynamic types) or the raw CDR bytes."""
    from mcap.reader import make_reader

    for mcap_path in find_mcaps(path):
        try:
            with open(mcap_path, "rb") as fh:
                if decode:
                    from mcap_ros2.decoder import DecoderFactory

                    reader = make_reader(fh, decoder_factories=[DecoderFactory()])
                    for schema, channel, message, decoded in reader.iter_decoded_messages(topics=topics,
                                                                                          log_time_order=True):
                        yield channel.topic, schema.name, message.log_time, decoded
                else:
                    reader = make_reader(fh)
                    for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
                        yield channel.topic, schema.name, message.log_time, message.data
        except RecordingError:
            raise
        except Exception as exc:
            raise RecordingError(f"{mcap_path}: unreadable MCAP ({type(exc).__name__}: {exc})") from exc


def recover(folder) -> RecordingInfo:
    """Rebuilds ``<name>_k.mcap`` + metadata.yaml (listing every file) from an interrupted
    ``<name>_k.mcap.part``."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    from .bag_writer import McapBagWriter

    folder = Path(folder)
    if folder.is_file():
        folder = folder.parent
    parts = sorted(folder.glob("*.mcap.part")) if folder.is_dir() else []
    if not parts:
        raise RecordingError(f"{folder}: nothing to recover (no .mcap.part file)")
    part = parts[0]
    name, index = _file_index(part)
    # the complete files before it (a split bag) stay as they are; metadata.yaml lists them all
    previous, counts = [], {}
    for done in sorted((p for p in folder.glob(f"{name}_*.mcap") if _file_index(p)[1] < index), key=_file_index):
        summary = _summary(done)
        stats = summary.statistics
        previous.append({"path": done.name, "starting_time": {"nanoseconds_since_epoch": stats.message_start_time},
                         "duration": {"nanoseconds": stats.message_end_time - stats.message_start_time},
                         "message_count": stats.message_count})
        for cid, ch in summary.channels.items():
            counts[ch.topic] = counts.get(ch.topic, 0) + stats.channel_message_counts.get(cid, 0)
    schemas, channels, messages = {}, {}, []
    try:
        with open(part, "rb") as fh:
            for record in StreamReader(fh).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
    except Exception:
        pass    # the cut-off tail: everything before it has been read
    original = part.with_name(part.name.replace(".mcap.part", ".mcap.interrupted"))
    part.rename(original)
    by_topic = {ch.topic: ch for ch in channels.values()}
    bag = McapBagWriter(folder, name, describe=lambda topic: _channel_description(by_topic[topic]), first_index=index,
                        previous_files=previous, previous_counts=counts)
    try:
        for cid, ch in channels.items():
            schema = schemas[ch.schema_id]
            bag.add_topic(ch.topic, schema.name, schema_text=schema.data.decode())
        for m in messages:
            if m.channel_id in channels:
                bag.write(channels[m.channel_id].topic, m.data, m.log_time, m.publish_time)
    finally:
        bag.close()
    return recording_info(folder)
