"""Read rosbag2 (MCAP, sqlite3) and ROS 1 bags with `rosbags` for replay.

`open_bag(path)` accepts a rosbag2 directory (``metadata.yaml`` + storage files), a bare
``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag`` file. Messages are deserialized with
``rosbags.highlevel.AnyReader``: rosbag2 bags use the message definitions they carry and fall
back to the ROS 2 Jazzy typestore for types they carry none for; ROS 1 bags always use the
definitions stored in the bag. The message objects are rosbags dataclasses, which the
duck-typed converters in ``msg_adapters.inputs`` accept like rclpy messages.

Every problem (missing file, unreadable or truncated storage, undecodable message, unknown
type, time going backwards on a topic) is raised as a one-line `BagError`.
"""
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BagError, describe_exception

ROSBAG2_SUFFIXES = ('.mcap', '.db3')
ROS1_SUFFIX = '.bag'


@dataclass
class TopicData:
    """All messages of one topic, in log-time order.

    log_ns: int64 array of log (receive) times, ns since the epoch of the bag clock.
    stamp_ns: int64 array of header stamps (ns) where the type has a header, else None.
    messages: the deserialized messages (rosbags dataclasses); for a topic decoded straight
      to arrays (read(decode=...)), a sequence that deserializes a message when indexed.
    values: (n, k) float64 of a topic decoded straight to arrays
      (msg_adapters.encode.CdrTemplate.decode), else None; template: that CdrTemplate.
    """

    topic: str
    msgtype: str
    log_ns: np.ndarray
    stamp_ns: object
    messages: list = field(repr=False)
    raw: object = field(default=None, repr=False)   # serialized payloads (msg_adapters.cdr.
                                                    #   PayloadColumn), when asked for
    values: object = field(default=None, repr=False)
    template: object = field(default=None, repr=False)

    def __len__(self):
        return len(self.messages)


class LazyMessages:
    """The messages of a topic decoded to arrays, deserialized only where one is looked at."""

    def __init__(self, payloads, deserialize):
        self._payloads, self._deserialize, self._cache = payloads, deserialize, {}

    def __len__(self):
        return len(self._payloads)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        i = range(len(self))[i]
        if i not in self._cache:
            self._cache[i] = self._deserialize(self._payloads[i])
        return self._cache[i]

    def __iter__(self):
        return (self[i] for i in range(len(self)))


def stamp_to_ns(stamp):
    """builtin_interfaces/Time (or ROS 1 time, same fields in rosbags) -> int ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _resolve_path(path):
    path = Path(path)
    if not path.exists():
        raise BagError(path, 'no such file or directory')
    if path.is_dir():
        if (path / 'metadata.yaml').is_file():
            return path, 'rosbag2'
        storage = sorted(p for p in path.iterdir() if p.suffix in ROSBAG2_SUFFIXES)
        if len(storage) == 1:
            return storage[0], 'rosbag2'
        raise BagError(path, 'directory is not a rosbag2 bag (no metadata.yaml'
                       + (', several storage files)' if storage else ', no .mcap/.db3 file)'))
    if path.suffix == ROS1_SUFFIX:
        return path, 'ros1'
    if path.suffix in ROSBAG2_SUFFIXES:
        return path, 'rosbag2'
    raise BagError(path, f'unrecognised bag format {path.suffix or "(no suffix)"!r}: '
                         'expected a rosbag2 directory, .mcap, .db3 or a ROS 1 .bag')


def _bag_info(path):
    """The ``rosbag2_bagfile_information`` of a bag directory's metadata.yaml ({} if none;
    the reader itself reports a broken metadata.yaml)."""
    from vehicle_sim.recording.writer import read_metadata
    return read_metadata(path) if path.is_dir() else {}


def _storage_name(path, kind, info):
    if kind == 'ros1':
        return 'ros1'
    if path.is_dir():
        return str(info.get('storage_identifier') or 'rosbag2')
    return 'mcap' if path.suffix == '.mcap' else 'sqlite3'


def _custom_data(info):
    """rosbag2 metadata.yaml ``custom_data`` (str -> str), {} where absent."""
    data = info.get('custom_data') or {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


class Bag:
    """An open bag. Use as a context manager, or call `close()`.

    Attributes: path (as given), storage ('mcap', 'sqlite3' or 'ros1'), start_ns, end_ns,
    topics (name -> message type name, ROS 2 spelling ``pkg/msg/Type``), custom_data.
    """

    def __init__(self, path):
        self.path = Path(path)
        resolved, kind = _resolve_path(self.path)
        info = _bag_info(resolved)
        self.storage = _storage_name(resolved, kind, info)
        self.custom_data = _custom_data(info)
        self._files = info.get('relative_file_paths') or []
        self._is_ros2 = kind == 'rosbag2'
        self._resolved = resolved
        from msg_adapters.cdr import typestore             # Jazzy + ackermann, autoware control
        self._jazzy = typestore()                          # (shared: only read from here)
        _refuse_incomplete(self.path, resolved, self.storage, info if resolved.is_dir() else None)
        self._reader = self._native = None
        if self._is_ros2 and resolved.is_dir() and self.storage == 'mcap':
            from .mcap_native import NativeIndex
            self._native = NativeIndex.open(resolved, info, self._jazzy)
        if self._native is not None:       # the bags vehicle_sim writes: no rosbags reader
            native = self._native
            self.typestore = native.typestore
            self.start_ns, self.end_ns = native.start_ns, native.end_ns
            self.message_count, self.topics = native.message_count, dict(native.topics)
            return
        self._open_rosbags()
        reader = self._reader
        try:
            self.start_ns = int(reader.start_time) if reader.message_count else 0
            self.end_ns = int(reader.end_time) if reader.message_count else 0
            self.message_count = int(reader.message_count)
            self.topics = {}
            for conn in reader.connections:
                self.topics.setdefault(conn.topic, conn.msgtype)
        except Exception as err:
            self.close()
            raise BagError(self.path, f'cannot read bag index: {describe_exception(err)}') from None

    def _open_rosbags(self):
        """The rosbags reader (every format; also what a native read falls back on)."""
        from rosbags.highlevel import AnyReader
        try:
            self._reader = AnyReader([self._resolved], default_typestore=self._jazzy)
            self._reader.open()
        except BagError:
            raise
        except Exception as err:  # rosbags raises many types for damaged files
            self._reader = None
            raise BagError(self.path, f'cannot open bag (truncated or corrupt?): '
                                      f'{describe_exception(err)}') from None
        self.typestore = self._reader.typestore
        return self._reader

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        native, self._native = getattr(self, '_native', None), None
        if native is not None:
            native.close()
        reader, self._reader = getattr(self, '_reader', None), None
        if reader is not None:
            try:
                reader.close()
            except Exception:
                pass

    def check_type(self, topic):
        """Raise BagError if the messages of ``topic`` cannot be decoded (unknown type)."""
        self._ensure_type(topic, self.topics[topic])

    def _ensure_type(self, topic, msgtype):
        """Make sure ``msgtype`` can be deserialized; fill in from Jazzy where the bag lacks it."""
        store = self.typestore
        if msgtype in store.fielddefs:
            return
        if self._is_ros2 and msgtype in self._jazzy.fielddefs:
            missing = {k: v for k, v in self._jazzy.fielddefs.items() if k not in store.fielddefs}
            store.register(missing)
            return
        raise BagError(self.path, f'unknown message type {msgtype!r} on topic {topic} '
                                  '(no definition in the bag, not a ROS 2 Jazzy type)')

    def read(self, topics, keep_raw=(), decode=None):
        """Deserialize every message of ``topics`` (names present in the bag).

        Topics in ``keep_raw`` also keep their serialized payloads (TopicData.raw, ROS 2 only).
        ``decode`` {topic: (msgtype, msg_adapters.encode.CdrTemplate)}: a topic of that type
        whose every payload is the template with other values is decoded straight to arrays
        (TopicData.values, no message object per sample); otherwise it is deserialized.

        Returns {topic: TopicData}. Raises BagError on undecodable data or on a log time or
        header stamp that goes backwards within a topic.
        """
        wanted = [t for t in topics if t in self.topics]
        for topic in wanted:
            self._ensure_type(topic, self.topics[topic])
        keep_raw = set(keep_raw) if self._is_ros2 else set()
        decode = {t: tpl for t, (msgtype, tpl) in (decode or {}).items()
                  if self._is_ros2 and self.topics.get(t) == msgtype}
        if not wanted:
            return {}
        result = {}
        for topic, (log_ns, payloads) in self._raw_messages(wanted).items():
            if not len(log_ns):
                continue
            values = None
            if topic in decode:
                msgs, stamps, values = self._decoded(topic, payloads, decode[topic])
            else:
                msgs, stamps = self._deserialized(topic, payloads)
            result[topic] = TopicData(topic, self.topics[topic], log_ns, stamps, msgs,
                                      payloads if topic in keep_raw else None, values,
                                      decode[topic] if values is not None else None)
        return result

    def _raw_messages(self, wanted):
        """{topic: (log ns int64 array, msg_adapters.cdr.PayloadColumn)} in log-time order,
        the log times checked in recording order: one pass over the files (mcap_native) for
        the bags it takes, else rosbags' messages plus a pass in storage order."""
        from msg_adapters.cdr import PayloadColumn
        from .mcap_native import Backwards, Unsupported
        if self._native is not None:
            try:
                return self._native.scan(wanted)
            except Backwards as back:
                topic, previous, current = back.args
                raise BagError(self.path, _backwards('log time', topic, previous, current,
                                                     self.start_ns)) from None
            except Unsupported:
                pass                # e.g. a channel rosbags would match otherwise
        reader = self._reader or self._open_rosbags()
        collected = {t: ([], []) for t in wanted}
        conns = [c for c in reader.connections if c.topic in collected]
        try:
            for conn, log_ns, raw in reader.messages(connections=conns):
                log_list, payloads = collected[conn.topic]
                if log_list and log_ns < log_list[-1]:
                    raise BagError(self.path, _backwards('log time', conn.topic, log_list[-1],
                                                         log_ns, self.start_ns))
                log_list.append(int(log_ns))
                payloads.append(bytes(raw))
        except BagError:
            raise
        except Exception as err:
            raise BagError(self.path, f'cannot read messages (truncated or corrupt?): '
                                      f'{describe_exception(err)}') from None
        self._check_recording_order(wanted)
        return {topic: (np.asarray(log_list, dtype=np.int64), PayloadColumn.of(payloads))
                for topic, (log_list, payloads) in collected.items()}

    def _deserialized(self, topic, payloads):
        """(messages, header stamps or None) of one topic's payloads."""
        msgtype = self.topics[topic]
        msgs, stamp_list = [], []
        try:
            for raw in payloads:
                msg = self.deserialize(raw, msgtype)
                header = getattr(msg, 'header', None)
                if header is not None and hasattr(header, 'stamp'):
                    stamp = stamp_to_ns(header.stamp)
                    if stamp_list and stamp < stamp_list[-1]:
                        raise BagError(self.path, _backwards('header stamp', topic,
                                                             stamp_list[-1], stamp, 0))
                    stamp_list.append(stamp)
                msgs.append(msg)
        except BagError:
            raise
        except Exception as err:
            raise BagError(self.path, f'cannot read messages (truncated or corrupt?): '
                                      f'{describe_exception(err)}') from None
        return msgs, (np.asarray(stamp_list, dtype=np.int64) if len(stamp_list) == len(msgs)
                      else None)

    def _decoded(self, topic, payloads, template):
        """(messages, stamps, values) of a topic read as raw payloads (read(decode=...))."""
        msgtype = self.topics[topic]

        from msg_adapters.cdr import deserialize_lenient
        store = self.typestore               # kept: the lazy messages outlive the open bag

        def deserialize(raw):
            return deserialize_lenient(raw, msgtype, store)
        decoded = template.decode(payloads)
        if decoded is None:         # not the template's layout: message by message
            try:
                msgs = [deserialize(raw) for raw in payloads]
            except Exception as err:
                raise BagError(self.path, f'cannot read messages (truncated or corrupt?): '
                                          f'{describe_exception(err)}') from None
            stamps = None
            if msgs and hasattr(getattr(msgs[0], 'header', None), 'stamp'):
                stamps = np.array([stamp_to_ns(m.header.stamp) for m in msgs], dtype=np.int64)
            values = None
        else:
            values, stamps = decoded
            msgs = LazyMessages(payloads, deserialize)
        if stamps is not None and len(stamps) > 1 and np.any(np.diff(stamps) < 0):
            i = int(np.flatnonzero(np.diff(stamps) < 0)[0])
            raise BagError(self.path, _backwards('header stamp', topic, int(stamps[i]),
                                                 int(stamps[i + 1]), 0))
        return msgs, stamps, values

    def _check_recording_order(self, topics):
        """Log times must not go backwards within a topic in the order they were recorded.

        rosbags returns messages sorted by log time, which would silently interleave the two
        halves of a recording whose clock jumped back (e.g. a restarted sim time).
        """
        if not self._is_ros2 or not topics:
            return
        last = {}
        try:
            for topic, log_ns in _storage_order(_storage_files(self._resolved, self._files), topics):
                prev = last.get(topic)
                if prev is not None and log_ns < prev:
                    raise BagError(self.path, _backwards('log time', topic, prev, log_ns,
                                                         self.start_ns))
                last[topic] = log_ns
        except BagError:
            raise
        except Exception:  # noqa: BLE001 -- e.g. no decompressor for this chunk compression:
            return         # rosbags read the bag, so only this extra check is skipped

    def iter_raw(self, topics=None):
        """An iterator of (topic, msgtype, log_ns, raw bytes, is_ros1) in log-time order (for
        `play`). The rosbags reader it needs is opened here, not at the first message: play
        starts its clock after this call."""
        reader = self._reader or self._open_rosbags()
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        return self._raw(reader, conns)

    def _raw(self, reader, conns):
        try:
            for conn, log_ns, raw in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, int(log_ns), raw, not self._is_ros2
        except Exception as err:
            raise BagError(self.path, f'cannot read messages (truncated or corrupt?): '
                                      f'{describe_exception(err)}') from None

    def deserialize(self, raw, msgtype):
        """Decode one message of this bag (its own serialization: CDR or ROS 1).

        CDR payloads with up to 8 bytes of trailing alignment padding (Fast-CDR writes them
        after a trailing empty sequence of 8-byte elements, e.g. a JointState with no effort)
        are accepted: rosbags alone refuses more than 3.
        """
        if not self._is_ros2:
            return self._reader.deserialize(raw, msgtype)
        from msg_adapters.cdr import deserialize_lenient
        return deserialize_lenient(raw, msgtype, self.typestore)


def _refuse_incomplete(path, resolved, storage, info=None):
    """BagError naming the repair command for an MCAP bag a recorder did not finish
    (``info``: its metadata, already read)."""
    if storage != 'mcap':
        return
    from vehicle_sim.recording.writer import bag_status, repair_hint
    try:
        problem = bag_status(resolved, info)
    except OSError as err:
        raise BagError(path, f'cannot read: {err.strerror or err}') from None
    if problem:
        raise BagError(path, f'incomplete bag: {problem}; {repair_hint(path)}')


def _storage_files(path, relative_paths):
    """The storage files of a rosbag2 bag (directory or file), in recording order."""
    if not path.is_dir():
        return [path]
    if relative_paths:
        return [path / Path(n).name for n in relative_paths]
    return sorted(p for p in path.iterdir() if p.suffix in ROSBAG2_SUFFIXES)


def _storage_order(files, topics):
    """Yield (topic, log_ns) in the order the recorder wrote them (not sorted by time)."""
    for file in files:
        if file.suffix == '.mcap':
            from mcap.reader import make_reader
            with open(file, 'rb') as f:
                reader = make_reader(f)
                for _, channel, message in reader.iter_messages(topics=list(topics),
                                                                log_time_order=False):
                    yield channel.topic, message.log_time
        elif file.suffix == '.db3':
            import sqlite3
            con = sqlite3.connect(f'file:{file}?mode=ro', uri=True)
            try:
                marks = ','.join('?' * len(topics))
                rows = con.execute(
                    'SELECT topics.name, messages.timestamp FROM messages JOIN topics '
                    f'ON messages.topic_id = topics.id WHERE topics.name IN ({marks}) '
                    'ORDER BY messages.id', list(topics))
                yield from rows
            finally:
                con.close()


def _backwards(what, topic, previous, current, origin):
    since = ' since the bag start' if origin else ''
    return (f'time jumps backwards on {topic}: {what} {(previous - origin) / 1e9:.6f} s '
            f'then {(current - origin) / 1e9:.6f} s{since}')


def open_bag(path):
    """Open a bag for reading; see `Bag`. Raises BagError."""
    return Bag(path)
