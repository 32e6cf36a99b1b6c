"""rosbag2 reading and writing with rosbags, voxpose_msgs included (no rclpy, no rosbag2_py).

Bags are written as Jazzy writes them: rosbag2 metadata version 9, mcap storage with zstd chunk
compression, the message definitions embedded.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from voxpose_common.stamps import stamp_to_ns

MSG_PACKAGE = "voxpose_msgs"
MSG_FILES = ("VoxelGrid", "BodyPart", "BodyPose", "Keypoints2D")
BAG_VERSION: Literal[9] = 9  # rosbag2 metadata version written by Jazzy (rosbag2 0.26)


def _msg_dir() -> Path:
    """The installed voxpose_msgs/msg folder (ament index), else the source tree's."""
    try:
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory(MSG_PACKAGE)) / "msg"
        if p.is_dir():
            return p
    except Exception:  # noqa: BLE001 - not built / not sourced: fall back to the sources
        pass
    roots = [Path(os.environ["VOXPOSE_ROOT"])] if os.environ.get("VOXPOSE_ROOT") else []
    roots += list(Path(__file__).resolve().parents)
    for r in roots:
        p = r / "src" / MSG_PACKAGE / "msg"
        if p.is_dir():
            return p
    raise FileNotFoundError("voxpose_msgs message definitions not found (build the workspace)")


@lru_cache(maxsize=1)
def typestore():
    """A Jazzy typestore with voxpose_msgs registered from their .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    d = _msg_dir()
    for name in MSG_FILES:
        types.update(get_types_from_msg((d / f"{name}.msg").read_text(), f"{MSG_PACKAGE}/msg/{name}"))
    store.register(types)
    return store


_NUMPY_TYPES = {
    "bool": "bool", "byte": "uint8", "char": "uint8", "int8": "int8", "uint8": "uint8", "int16": "int16",
    "uint16": "uint16", "int32": "int32", "uint32": "uint32", "int64": "int64", "uint64": "uint64",
    "float32": "float32", "float64": "float64",
}


def _default(store, fdef):
    import numpy as np

    kind, spec = fdef
    kind = int(kind)
    if kind == 1:  # base
        t = spec[0]
        return "" if t in ("string", "wstring") else (False if t == "bool" else 0)
    if kind == 2:  # nested message
        return make_msg(spec, store=store)
    inner, length = spec
    if int(inner[0]) == 1 and inner[1][0] in _NUMPY_TYPES:
        return np.zeros(length if kind == 3 else 0, dtype=_NUMPY_TYPES[inner[1][0]])
    if kind == 3:
        return [_default(store, inner) for _ in range(length)]
    return []


def make_msg(typename: str, store=None, **fields):
    """A rosbags message of typename with every field defaulted (zeros, '', []), then set."""
    store = store or typestore()
    cls = store.types[typename]
    _, fdefs = store.fielddefs[typename]
    values = {name: (fields.pop(name) if name in fields else _default(store, fdef)) for name, fdef in fdefs}
    if fields:
        raise TypeError(f"{typename} has no fields {sorted(fields)}")
    return cls(**values)


class BagWriter:
    """Writes a rosbag2 (mcap + zstd by default) with rosbags; a context manager.

    ``add_topic`` once per topic, then ``write(topic, t_ns, msg)`` with rosbags messages or
    ``write_raw`` with CDR bytes (as received from rclpy raw subscriptions).
    """

    def __init__(self, path: str | Path, storage: str = "mcap", compress: bool = True) -> None:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(Path(path), version=BAG_VERSION, storage_plugin=plugin)
        if compress and storage == "mcap":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._conns: dict[str, Any] = {}
        self._types: dict[str, str] = {}

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self._writer.close()

    def add_topic(self, topic: str, typename: str, reliable: bool = True, depth: int = 10,
                  latched: bool = False) -> None:
        """A topic and the QoS it was offered with (latched: transient local, as /tf_static)."""
        from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

        zero = QosTime(0, 0)
        qos = Qos(QosHistory.KEEP_LAST, depth,
                  QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
                  QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
                  zero, zero, QosLiveliness.AUTOMATIC, zero, False)
        self._conns[topic] = self._writer.add_connection(topic, typename, typestore=typestore(),
                                                         offered_qos_profiles=[qos])
        self._types[topic] = typename

    def write(self, topic: str, t_ns: int, msg: object) -> None:
        self._writer.write(self._conns[topic], int(t_ns), typestore().serialize_cdr(msg, self._types[topic]))

    def write_raw(self, topic: str, t_ns: int, data: bytes) -> None:
        self._writer.write(self._conns[topic], int(t_ns), data)


def open_reader(path: str | Path):
    """A rosbags AnyReader over a rosbag2 folder, voxpose_msgs known even if not embedded."""
    from rosbags.highlevel import AnyReader

    return AnyReader([Path(path)], default_typestore=typestore())


def corrupt_file(bag: str | Path) -> Path | None:
    """The storage file of a bag that cannot be read to its end: its only one, or the first of its
    mcap files that fails a full read; None when it has none, or none fails."""
    p = Path(bag)
    files = (sorted(p.glob("*.mcap")) + sorted(p.glob("*.db3"))) if p.is_dir() else [p]
    if len(files) <= 1:
        return files[0] if files else None
    from mcap.reader import make_reader

    for f in files:
        if f.suffix != ".mcap":
            continue
        try:
            with open(f, "rb") as fh:
                for _ in make_reader(fh).iter_messages(log_time_order=False):
                    pass
        except Exception:  # noqa: BLE001 - any failure to read it is what is looked for
            return f
    return None


class _LongRangeZstd:
    """Stands in for the zstandard module inside mcap.writer: level 9 with long-distance matching.

    Frames of a static camera repeat most of their bytes from frame to frame; a 128 MiB window
    over large chunks finds those repeats, the default (level 3, 1 MiB chunks) cannot.
    """

    def __init__(self, level: int = 9, window_log: int = 27) -> None:
        import zstandard

        params = zstandard.ZstdCompressionParameters.from_level(level, window_log=window_log, enable_ldm=True)
        self._compressor = zstandard.ZstdCompressor(compression_params=params)

    def compress(self, data: bytes) -> bytes:
        return self._compressor.compress(data)


def read_topics(bag: str | Path, wanted: Callable[[str], bool]) -> dict[str, dict[int, Any]]:
    """topic -> {header stamp ns: message} for the topics for which wanted(topic) is true (every
    reader of whole topics: evaluation, benchmarks, the demo's figures)."""
    out: dict[str, dict[int, Any]] = defaultdict(dict)
    with open_reader(bag) as r:
        conns = [c for c in r.connections if wanted(c.topic)]
        for c, _, raw in r.messages(connections=conns):
            msg = r.deserialize(raw, c.msgtype)
            out[c.topic][stamp_to_ns(msg.header.stamp)] = msg
    return out


def recompress_mcap(path: str | Path, chunk_size: int = 48 * 2**20) -> None:
    """Rewrite an mcap file in place with large zstd chunks and long-range matching.

    Schemas, channels (with their QoS metadata), messages and metadata records are copied as they
    are, so rosbags, rosbag2 and the mcap readers read the same bag as before, only smaller.
    Decompression needs a 128 MiB window, within zstd's default limit.
    """
    import mcap.writer as mw
    from mcap.reader import make_reader

    src = Path(path)
    tmp = src.with_suffix(".tmp.mcap")
    with open(src, "rb") as f_in, open(tmp, "wb") as f_out:
        reader = make_reader(f_in)
        header = reader.get_header()
        saved = mw.zstandard
        mw.zstandard = _LongRangeZstd()  # type: ignore[assignment]  # the writer calls zstandard.compress(chunk)
        try:
            w = mw.Writer(f_out, chunk_size=chunk_size, compression=mw.CompressionType.ZSTD)
            w.start(profile=header.profile, library=header.library)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is not None and schema.id not in schema_ids:
                    schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                if channel.id not in channel_ids:
                    channel_ids[channel.id] = w.register_channel(
                        channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0), channel.metadata)
                w.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time,
                              message.sequence)
            for meta in reader.iter_metadata():
                w.add_metadata(meta.name, meta.metadata)
            w.finish()
        finally:
            mw.zstandard = saved
    tmp.replace(src)


def compress_images(src: str | Path, dst: str | Path, codec: str = "jpeg", quality: int = 90,
                    topics: set[str] | None = None) -> int:
    """Copy a bag with its camera images (`*/image_raw`, or `topics`) as image_transport records
    them compressed: sensor_msgs/CompressedImage on `<topic>/compressed`, same header and receive
    time; every other topic as it is. Returns the images compressed."""
    from voxpose_common.image_conversions import array_to_compressed, image_to_array

    n = 0
    with open_reader(src) as r, BagWriter(dst) as w:
        images = {c.topic for c in r.connections if (c.topic in topics if topics else c.topic.endswith("/image_raw"))}
        for c in r.connections:
            reliable = "RELIABLE" in str(getattr(c.ext, "offered_qos_profiles", "")).upper()
            if c.topic in images:
                w.add_topic(f"{c.topic}/compressed", "sensor_msgs/msg/CompressedImage", reliable=reliable)
            elif c.topic not in w._types:  # noqa: SLF001 - the writer's own bookkeeping
                w.add_topic(c.topic, c.msgtype, reliable=reliable)
        for c, t, raw in r.messages():
            if c.topic not in images:
                w.write_raw(c.topic, t, bytes(raw))
                continue
            msg = r.deserialize(raw, c.msgtype)
            out = make_msg("sensor_msgs/msg/CompressedImage", header=msg.header)
            w.write(f"{c.topic}/compressed", t, array_to_compressed(out, image_to_array(msg), codec, quality))
            n += 1
    return n
