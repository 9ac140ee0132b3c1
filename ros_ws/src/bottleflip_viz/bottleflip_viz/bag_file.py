"""ROS 2 bags in MCAP: writing serialized messages, reading a bag's summary.

The layout is rosbag2's MCAP storage: profile "ros2", one schema per message
type in "ros2msg" encoding (the .msg text with every nested type appended
after a line of '='), channels with "cdr" messages, log_time = the sim time
the message was received (ns), zstd-compressed chunks. Standard readers
(mcap, mcap-ros2-support, Foxglove, `ros2 bag info` with the MCAP plugin)
read it. This module never imports ROS: the node serialises the messages.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

SEPARATOR = '=' * 80
BUILTIN_TYPES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
                 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def find_msg_file(type_name: str, prefixes=None) -> str:
    """Path of the .msg file of 'pkg/msg/Name' under the ament prefixes
    (default: AMENT_PREFIX_PATH); FileNotFoundError naming the type."""
    pkg, _, name = type_name.split('/')
    for prefix in (prefixes if prefixes is not None else os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        path = os.path.join(prefix, 'share', pkg, 'msg', f'{name}.msg')
        if prefix and os.path.isfile(path):
            return path
    raise FileNotFoundError(f'no definition of {type_name} (share/{pkg}/msg/{name}.msg) under the ament prefixes')


def _field_types(text: str, pkg: str) -> list:
    """Nested message types ('pkg/msg/Name') a .msg text uses, in order."""
    out = []
    for line in text.splitlines():
        parts = line.split('#', 1)[0].split()
        if len(parts) < 2:
            continue
        # the type is the first word (constants and defaults follow the name)
        base = re.sub(r'(\[[^\]]*\])$', '', parts[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in BUILTIN_TYPES:
            continue
        if base == 'Header':
            base = 'std_msgs/Header'
        if '/' not in base:
            base = f'{pkg}/{base}'
        p, n = base.split('/')[0], base.split('/')[-1]
        full = f'{p}/msg/{n}'
        if full not in out:
            out.append(full)
    return out


def message_definition(type_name: str, prefixes=None) -> str:
    """The ros2msg schema text of 'pkg/msg/Name': its .msg text, then each
    nested type once as '====...' / 'MSG: pkg/Name' / its text (as rosbag2)."""
    main = open(find_msg_file(type_name, prefixes)).read()
    parts, seen, todo = [main.rstrip('\n')], {type_name}, list(_field_types(main, type_name.split('/')[0]))
    while todo:
        t = todo.pop(0)
        if t in seen:
            continue
        seen.add(t)
        text = open(find_msg_file(t, prefixes)).read()
        pkg, _, name = t.split('/')
        parts.append(f'{SEPARATOR}\nMSG: {pkg}/{name}\n{text.rstrip(chr(10))}')
        todo += [x for x in _field_types(text, pkg) if x not in seen]
    return '\n'.join(parts) + '\n'


class BagWriter:
    """One MCAP bag being written. add_topic first, then write()."""

    def __init__(self, path: str, prefixes=None):
        from mcap.writer import CompressionType, Writer
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.path = path
        self._file = open(path, 'wb')
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='bottleflip recorder')
        self._prefixes = prefixes
        self._schemas: dict = {}
        self._channels: dict = {}
        self.counts: dict = {}

    def add_topic(self, topic: str, type_name: str, qos_yaml: str = '') -> None:
        """Declare a topic and its type ('pkg/msg/Name'); qos_yaml: rosbag2's
        offered_qos_profiles metadata (may be empty)."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, 'ros2msg', message_definition(type_name, self._prefixes).encode())
        self._channels[topic] = self._writer.register_channel(
            topic, 'cdr', self._schemas[type_name], {'offered_qos_profiles': qos_yaml})
        self.counts.setdefault(topic, 0)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """One CDR-serialised message on a declared topic at log_time_ns (sim time, ns)."""
        if topic not in self._channels:
            raise KeyError(f'topic {topic}: not declared (add_topic first)')
        seq = self.counts[topic]
        self._writer.add_message(self._channels[topic], int(log_time_ns), bytes(data),
                                 int(log_time_ns if publish_time_ns is None else publish_time_ns), seq)
        self.counts[topic] = seq + 1

    def close(self) -> None:
        self._writer.finish()
        self._file.close()


@dataclass
class TopicSummary:
    type_name: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None


@dataclass
class BagSummary:
    path: str
    topics: dict = field(default_factory=dict)   # topic -> TopicSummary

    @property
    def duration_s(self) -> float:
        ts = [t for s in self.topics.values() for t in (s.first_ns, s.last_ns) if t is not None]
        return (max(ts) - min(ts)) * 1e-9 if ts else 0.0


def summarize(path: str) -> BagSummary:
    """Per-topic type, message count and first/last log time of a bag, from
    its MCAP summary (the standard mcap reader)."""
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summ = reader.get_summary()
        out = BagSummary(path)
        for ch in summ.channels.values():
            out.topics[ch.topic] = TopicSummary(summ.schemas[ch.schema_id].name)
        for _schema, ch, msg in reader.iter_messages():
            s = out.topics[ch.topic]
            s.count += 1
            s.first_ns = msg.log_time if s.first_ns is None else min(s.first_ns, msg.log_time)
            s.last_ns = msg.log_time if s.last_ns is None else max(s.last_ns, msg.log_time)
    return out


def format_summary(s: BagSummary) -> str:
    """A table like `ros2 bag info`'s topic list."""
    lines = [f'Files:             {s.path}', f'Bag size:          {os.path.getsize(s.path) / 1e6:.1f} MB',
             'Storage id:        mcap', f'Duration:          {s.duration_s:.3f} s (sim time)',
             f'Messages:          {sum(t.count for t in s.topics.values())}', 'Topic information:']
    for topic in sorted(s.topics):
        t = s.topics[topic]
        lines.append(f'  Topic: {topic} | Type: {t.type_name} | Count: {t.count} | Serialization Format: cdr')
    return '\n'.join(lines)
