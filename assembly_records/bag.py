"""rosbag2-compatible MCAP files, written and read with the `mcap` library (no rosbag2 here).

Layout (DESIGN.md "Records", as rosbag2's Jazzy MCAP storage writes it): profile `ros2`; one
schema per type named `pkg/msg/Type`, encoding `ros2msg`, text = the type's .msg followed by
each dependency after a line of 80 '=' and `MSG: pkg/Type`; channels with message encoding
`cdr` and metadata `offered_qos_profiles` (rosbag2's QoS YAML) and `topic_type_hash`;
zstd chunks of ~64 KiB; statistics and summary. Message definitions and type hashes come
from the .msg and .json files the interface wheels install under share/.
"""

from dataclasses import dataclass, field
import importlib
import os
from pathlib import Path
import re
import struct

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
import yaml

from adept_common.timebase import NANOSECONDS

PROFILE = 'ros2'
SEPARATOR = '=' * 80
CHUNK_SIZE = 64 * 1024
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
# Types whose first field is a stamp: publish_time = that stamp.
STAMP_FIRST = ('std_msgs/Header', 'builtin_interfaces/Time')
INFINITE = {'sec': 9223372036, 'nsec': 854775807}
UNSPECIFIED = {'sec': 0, 'nsec': 0}


class BagError(RuntimeError):
    """A bag that cannot be written or read (with the reason)."""


def share_roots() -> list:
    """Prefixes whose share/ holds interface definitions (AMENT_PREFIX_PATH, sys.prefix)."""
    import sys
    roots = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    roots.append(sys.prefix)
    return [Path(r) / 'share' for r in roots]


def message_class(type_name: str):
    """Return the Python class of 'pkg/msg/Type' (from the installed interface packages)."""
    package, _, name = normalize_type(type_name).split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def decode(message):
    """Deserialize a BagMessage into its message object (rclpy)."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(message.data, message_class(message.type_name))


def _interface_file(type_name: str, suffix: str) -> Path:
    package, _, name = normalize_type(type_name).partition('/msg/')
    for root in share_roots():
        path = root / package / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    raise BagError(f'no definition of {type_name} ({package}/msg/{name}{suffix}) under '
                   f'{", ".join(str(r) for r in share_roots())}')


def normalize_type(type_name: str) -> str:
    """Return 'pkg/msg/Type' for 'pkg/msg/Type' or 'pkg/Type'."""
    parts = type_name.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3 and parts[1] == 'msg':
        return type_name
    raise BagError(f"not a message type name: '{type_name}'")


def _field_types(text: str, package: str) -> list:
    """Message types (pkg/Type) of the fields of a .msg text, in order."""
    types = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        kind = line.split()[0]
        rest = line[len(kind):].strip()
        if '=' in rest.split()[0] if rest else False:
            continue                                    # a constant
        base = re.sub(r'\[.*\]$', '', kind)
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES:
            continue
        if '/' not in base:
            base = 'std_msgs/Header' if base == 'Header' else f'{package}/{base}'
        types.append(base.replace('/msg/', '/'))
    return types


def message_definition(type_name: str) -> str:
    """Return the complete ros2msg definition of a type (root, then every dependency once)."""
    root = normalize_type(type_name)
    text = _interface_file(root, '.msg').read_text()
    parts, seen = [text], set()

    def visit(definition: str, package: str) -> None:
        for dependency in sorted(set(_field_types(definition, package))):
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_text = _interface_file(dependency, '.msg').read_text()
            parts.append(f'{SEPARATOR}\nMSG: {dependency}\n{dep_text}')
            visit(dep_text, dependency.split('/')[0])
    visit(text, root.split('/')[0])
    return '\n'.join(part.rstrip('\n') for part in parts) + '\n'


def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of a type, from the .json beside its .msg."""
    import json
    data = json.loads(_interface_file(type_name, '.json').read_text())
    wanted = normalize_type(type_name)
    for entry in data['type_hashes']:
        if entry['type_name'] == wanted:
            return entry['hash_string']
    raise BagError(f'no type hash for {type_name}')


def stamp_first(type_name: str) -> bool:
    """Whether the type's first field is a header or a time (its stamp leads the CDR)."""
    text = _interface_file(type_name, '.msg').read_text()
    package = normalize_type(type_name).split('/')[0]
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            kind = line.split()[0]
            full = 'std_msgs/Header' if kind == 'Header' else kind
            if '/' not in full and full not in PRIMITIVES:
                full = f'{package}/{full}'
            return full.replace('/msg/', '/') in STAMP_FIRST
    return False


def leading_stamp_ns(data: bytes) -> int:
    """Return the stamp at the start of a CDR message whose first field is a Time."""
    if len(data) < 12:
        return 0
    order = 'little' if data[1] == 1 else 'big'
    sec = int.from_bytes(data[4:8], order, signed=True)
    nanosec = int.from_bytes(data[8:12], order)
    return sec * NANOSECONDS + nanosec


def qos_metadata(profiles: list) -> str:
    """Return rosbag2's offered_qos_profiles YAML for a list of QoS dicts.

    Each dict: history ('keep_last'/'keep_all'), depth, reliability ('reliable'/
    'best_effort'), durability ('volatile'/'transient_local').
    """
    entries = []
    for p in profiles:
        entries.append({'history': p.get('history', 'keep_last'), 'depth': int(p.get('depth', 10)),
                        'reliability': p.get('reliability', 'reliable'),
                        'durability': p.get('durability', 'volatile'),
                        'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
                        'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
                        'avoid_ros_namespace_conventions': False})
    return yaml.safe_dump(entries, sort_keys=False)


def parse_qos_metadata(text: str) -> list:
    """Return the QoS dicts of an offered_qos_profiles YAML (empty on anything unreadable)."""
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return data if isinstance(data, list) else []


class BagWriter:
    """One rosbag2-layout MCAP file: add topics, write raw CDR messages, close."""

    def __init__(self, path, *, compression: str = 'zstd', chunk_size: int = CHUNK_SIZE) -> None:
        if compression not in ('zstd', 'lz4', 'none'):
            raise BagError(f"compression must be zstd, lz4 or none; got '{compression}'")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, 'wb')
        kind = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}[compression]
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kind)
        self._writer.start(profile=PROFILE, library='force_guided_assembly bag_recorder')
        self.schemas = {}
        self.channels = {}             # topic -> (channel id, type)
        self.sequence = {}
        self.count = 0
        self.bytes_written = 0
        self.first_ns = None
        self.last_ns = None
        self.closed = False

    def add_topic(self, topic: str, type_name: str, qos_profiles: list = ()) -> int:
        """Register a topic (its schema once per type); return its channel id."""
        if topic in self.channels:
            return self.channels[topic][0]
        type_name = normalize_type(type_name)
        if type_name not in self.schemas:
            self.schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=message_definition(type_name).encode())
        channel = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self.schemas[type_name],
            metadata={'offered_qos_profiles': qos_metadata(list(qos_profiles)),
                      'topic_type_hash': type_hash(type_name)})
        self.channels[topic] = (channel, type_name)
        self.sequence[topic] = 0
        return channel

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int = None
              ) -> None:
        """Write one serialized message of a registered topic."""
        channel = self.channels[topic][0]
        self.sequence[topic] += 1
        self._writer.add_message(channel_id=channel, log_time=int(log_time_ns),
                                 publish_time=int(log_time_ns if publish_time_ns is None
                                                  else publish_time_ns),
                                 data=bytes(data), sequence=self.sequence[topic])
        self.count += 1
        self.bytes_written += len(data)
        if self.first_ns is None:
            self.first_ns = int(log_time_ns)
        self.last_ns = int(log_time_ns)

    def add_metadata(self, name: str, values: dict) -> None:
        """Write a metadata record (string keys and values)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})

    def close(self) -> None:
        """Finish the file: last chunk, statistics, summary, footer."""
        if self.closed:
            return
        self.closed = True
        self._writer.finish()
        self._file.close()


@dataclass
class BagMessage:
    """One message read back from a bag."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    channel: Channel = field(repr=False, default=None)
    schema: Schema = field(repr=False, default=None)


MCAP_MAGIC = b'\x89MCAP0\r\n'


def _open_reader(path):
    path = Path(path)
    if not path.is_file():
        raise BagError(f'no bag at {path}')
    size = path.stat().st_size
    if size == 0:
        raise BagError(f'{path} is empty (0 bytes): no MCAP file')
    with open(path, 'rb') as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC[:size]:
            raise BagError(f'{path} is not an MCAP file (it does not begin with the MCAP '
                           'magic bytes)')
    f = open(path, 'rb')
    try:
        reader = make_reader(f)
        reader.get_summary()
        header = reader.get_header()
    except (McapError, EOFError, ValueError, OSError, struct.error) as error:
        f.close()
        raise BagError(f'{path} is not a complete MCAP file ({error}); a recorder that was '
                       f'killed leaves such files: `bag recover {path}` restores every '
                       'complete chunk') from None
    if header.profile != PROFILE:
        f.close()
        raise BagError(f"{path}: MCAP profile '{header.profile}', not '{PROFILE}'")
    return f, reader


def read_messages(path, *, topics=None, start_ns: int = None, end_ns: int = None):
    """Yield BagMessage in log_time order (optionally some topics, a window, both ends in)."""
    f, reader = _open_reader(path)
    try:
        for schema, channel, message in reader.iter_messages(
                topics=list(topics) if topics else None, starting_at=start_ns,
                ending_at=end_ns, log_time_order=True):
            yield BagMessage(channel.topic, schema.name if schema else '', message.log_time,
                             message.publish_time, message.data, channel, schema)
    finally:
        f.close()


def bag_info(path) -> dict:
    """Topics (type, count, rate, QoS), duration, size, message count, metadata."""
    f, reader = _open_reader(path)
    try:
        summary = reader.get_summary()
        stats = summary.statistics
        topics = {}
        duration_s = 0.0
        if stats is not None and stats.message_count:
            duration_s = (stats.message_end_time - stats.message_start_time) / NANOSECONDS
        for channel_id, channel in summary.channels.items():
            count = stats.channel_message_counts.get(channel_id, 0) if stats else 0
            schema = summary.schemas.get(channel.schema_id)
            qos = parse_qos_metadata(channel.metadata.get('offered_qos_profiles', ''))
            topics[channel.topic] = {
                'type': schema.name if schema else '', 'count': count,
                'rate_hz': round(count / duration_s, 2) if duration_s > 0 else 0.0,
                'durability': qos[0].get('durability') if qos else '',
                'reliability': qos[0].get('reliability') if qos else ''}
        metadata = {}
        for record in reader.iter_metadata():
            metadata[record.name] = dict(record.metadata)
        return {'path': str(path), 'size_bytes': os.path.getsize(path),
                'messages': stats.message_count if stats else 0,
                'start_ns': stats.message_start_time if stats else 0,
                'end_ns': stats.message_end_time if stats else 0,
                'duration_s': round(duration_s, 3), 'topics': topics,
                'metadata': metadata,
                'chunks': len(summary.chunk_indexes)}
    finally:
        f.close()


def recover(source, target=None) -> dict:
    """Copy every complete record of a truncated bag into a new, complete file.

    Reads with a non-seeking stream reader until the data end; the last, incomplete chunk
    is dropped. Returns {'path', 'messages', 'topics', 'dropped_tail'}.
    """
    source = Path(source)
    target = Path(target) if target else source.with_name(source.stem + '.recovered.mcap')
    if target.resolve() == source.resolve():
        raise BagError('recover writes a new file: give a target other than the source')
    schemas, channels, counts = {}, {}, {}
    messages, metadata = [], []
    dropped = False
    with open(source, 'rb') as f:
        stream = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            for record in stream.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
        except (McapError, EOFError, ValueError, OSError, AssertionError, KeyError):
            dropped = True
    if not channels:
        raise BagError(f'{source}: no complete channel record; nothing to recover')
    with open(target, 'wb') as out:
        writer = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library='force_guided_assembly bag recover')
        schema_ids, channel_ids = {}, {}
        for sid, schema in schemas.items():
            schema_ids[sid] = writer.register_schema(schema.name, schema.encoding, schema.data)
        for cid, channel in channels.items():
            channel_ids[cid] = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0),
                dict(channel.metadata))
        for message in sorted(messages, key=lambda m: m.log_time):
            if message.channel_id not in channel_ids:
                continue
            writer.add_message(channel_ids[message.channel_id], message.log_time,
                               message.data, message.publish_time, message.sequence)
            topic = channels[message.channel_id].topic
            counts[topic] = counts.get(topic, 0) + 1
        for record in metadata:
            writer.add_metadata(record.name, dict(record.metadata))
        writer.add_metadata('recovered', {'source': str(source),
                                          'dropped_incomplete_tail': str(dropped)})
        writer.finish()
    return {'path': str(target), 'messages': sum(counts.values()), 'topics': counts,
            'dropped_tail': dropped}
