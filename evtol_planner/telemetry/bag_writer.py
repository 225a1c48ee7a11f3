"""Writing a rosbag2-style MCAP bag without ROS: raw CDR messages with full ros2msg schemas,
zstd chunks, each topic's offered QoS and type hash in its channel metadata, metadata.yaml
(rosbag2 version 9) and the ``rosbag2`` metadata record. Files are ``NAME_0.mcap``,
``NAME_1.mcap``, … when a size limit splits the bag (as rosbag2's ``--max-bag-size``); the file
being written is ``NAME_k.mcap.part`` until it is complete, so a killed recorder never leaves a
half-written file looking complete (bag.recover rebuilds it)."""
from __future__ import annotations

import os
import threading
from pathlib import Path

from ..io import atomic_write_text


def _no_description(topic):
    return [], ""


class McapBagWriter:
    """Thread-safe writer of one rosbag2-style MCAP bag (no ROS imports). ``describe(topic)`` →
    (offered QoS profiles, type hash) of a topic, asked when its first message arrives (its
    publishers are known then); they go into the channel's metadata and metadata.yaml. With
    ``max_bytes`` a file that has grown to that size is finished and the next one started
    (``first_index`` numbers the first; ``previous_files`` and ``previous_counts``: the metadata
    and per-topic counts of files already complete, as bag.recover passes them)."""

    def __init__(self, folder, name=None, describe=_no_description, max_bytes=None, first_index=0,
                 previous_files=(), previous_counts=None):
        self.folder = Path(folder)
        self.name = name or self.folder.name
        self.max_bytes = max_bytes
        self._lock = threading.Lock()
        self.counts, self.types, self.schema_texts = {}, {}, {}
        self.qos, self.hashes, self.described = {}, {}, set()
        self._describe = describe
        self.first_ns = self.last_ns = None
        self._sequence = 0
        self.closed = False
        self.failed = None            # why writing stopped (a full disk, a file-size limit), or None
        self.flushed = 0              # messages in the files up to the last flush: what recover keeps
        self.dropped = 0              # messages received after writing failed
        self.files = list(previous_files)     # metadata of the complete files, in order
        self.previous_counts = dict(previous_counts or {})      # per topic, in previous_files
        self._open(first_index)

    def _open(self, index):
        from mcap.writer import CompressionType, Writer

        self.index = index
        self.final_path = self.folder / f"{self.name}_{index}.mcap"
        self.part_path = self.final_path.with_suffix(".mcap.part")
        self._fh = open(self.part_path, "wb")
        os.chmod(self.part_path, 0o644)     # a recording is for everyone to read, whatever the umask
        self._writer = Writer(self._fh, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="evtol-transition recorder")
        self.schemas = {t: self._register_schema(t) for t in self.types}
        self.channels = {}
        self._file = {"count": 0, "first_ns": None, "last_ns": None}

    def _register_schema(self, topic):
        return self._writer.register_schema(name=self.types[topic], encoding="ros2msg",
                                            data=self.schema_texts[topic].encode())

    def add_topic(self, topic, type_name, schema_text: str):
        """Registers the topic's schema (its ros2msg text); its channel follows with its first message."""
        self.types[topic], self.schema_texts[topic] = type_name, schema_text
        self.schemas[topic] = self._register_schema(topic)
        self.counts[topic] = 0
        self.qos[topic], self.hashes[topic] = [], ""

    def _channel(self, topic):
        if topic not in self.channels:
            import yaml

            if topic not in self.described:
                self.qos[topic], self.hashes[topic] = self._describe(topic)
                self.described.add(topic)
            self.channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self.schemas[topic],
                metadata={"offered_qos_profiles": yaml.safe_dump(self.qos[topic], sort_keys=False) if self.qos[topic]
                          else "", "topic_type_hash": self.hashes[topic]})
        return self.channels[topic]

    def _stopped_writing(self, exc: OSError):
        """The file cannot grow (ENOSPC, EFBIG, EIO): stop writing, say once what is kept. The
        .part file stays as it is, recoverable up to the last flush."""
        import sys

        self.failed = exc.strerror or str(exc)
        print(f"[recorder] error: writing {self.folder} failed ({self.failed}); at least the {self.flushed} messages "
              f"up to the last flush are kept: `evtol-planner recover {self.folder}` restores them; recording goes "
              "on without writing", file=sys.stderr, flush=True)

    def write(self, topic, data: bytes, log_time_ns: int, publish_time_ns: int = None):
        with self._lock:
            if self.closed:
                return
            if self.failed:
                self.dropped += 1
                return
            self._sequence += 1
            try:
                self._writer.add_message(channel_id=self._channel(topic), log_time=log_time_ns, data=bytes(data),
                                         publish_time=publish_time_ns or log_time_ns, sequence=self._sequence)
            except OSError as exc:
                self._stopped_writing(exc)
                return
            self.counts[topic] += 1
            self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns, log_time_ns)
            self.last_ns = log_time_ns if self.last_ns is None else max(self.last_ns, log_time_ns)
            f = self._file
            f["count"] += 1
            f["first_ns"] = log_time_ns if f["first_ns"] is None else min(f["first_ns"], log_time_ns)
            f["last_ns"] = log_time_ns if f["last_ns"] is None else max(f["last_ns"], log_time_ns)
            if self.max_bytes and self._fh.tell() >= self.max_bytes:
                try:
                    self._finish_file()
                    self._open(self.index + 1)
                except OSError as exc:
                    self._stopped_writing(exc)

    def flush(self):
        """Ends the chunk in progress and hands it to the OS: after a SIGKILL everything up to
        the last flush is recoverable (bag.recover)."""
        with self._lock:
            if self.closed or self.failed:
                return
            try:
                self._writer.flush()
                self._fh.flush()
            except OSError as exc:
                self._stopped_writing(exc)
                return
            self.flushed = sum(self.counts.values())

    def _finish_file(self):
        """Summary, index and the rosbag2 record into the current file; fsync; rename it from .part."""
        import yaml

        f = self._file
        start = f["first_ns"] or 0
        self.files.append({"path": self.final_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                           "duration": {"nanoseconds": (f["last_ns"] or start) - start}, "message_count": f["count"]})
        # rosbag2's own copy of its metadata inside the MCAP (the storage plugin's "rosbag2" record)
        self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(self.bag_information(),
                                                                                    sort_keys=False)})
        self._writer.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        os.replace(self.part_path, self.final_path)

    def close(self):
        """Finishes the last file, renames it and writes metadata.yaml listing every file; after
        a write failure it only closes the .part file, which stays recoverable."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            if self.failed:
                try:
                    self._fh.close()
                except OSError:
                    pass            # the unwritten tail is what the failure already lost
                return
            import yaml

            self._finish_file()
            atomic_write_text(self.folder / "metadata.yaml",
                              yaml.safe_dump({"rosbag2_bagfile_information": self.bag_information()}, sort_keys=False))

    def bag_information(self) -> dict:
        """rosbag2's BagMetadata (version 9, Jazzy), as in its metadata.yaml: every complete file."""
        starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in self.files]
        ends = [f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"] for f in self.files]
        start = min(starts + ([self.first_ns] if self.first_ns is not None else []), default=0)
        end = max(ends + ([self.last_ns] if self.last_ns is not None else []), default=start)
        counts = {t: c + self.previous_counts.get(t, 0) for t, c in self.counts.items()}
        return {"version": 9, "storage_identifier": "mcap", "duration": {"nanoseconds": end - start},
                "starting_time": {"nanoseconds_since_epoch": start}, "message_count": sum(counts.values()),
                "topics_with_message_count": [
                    {"topic_metadata": {"name": t, "type": self.types[t], "serialization_format": "cdr",
                                        "offered_qos_profiles": self.qos[t], "type_description_hash": self.hashes[t]},
                     "message_count": c} for t, c in counts.items()],
                "compression_format": "", "compression_mode": "",
                "relative_file_paths": [f["path"] for f in self.files],
                "files": list(self.files), "custom_data": None, "ros_distro": "jazzy"}
