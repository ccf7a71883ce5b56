"""One pass over the MCAP files of a rosbag2 bag, without rosbags' per-message machinery.

`vehicle_sim.replay.reader.Bag` uses this for rosbag2 directories whose storage is MCAP, the
bags the node and `vehicle-sim run` write. It walks the records of each file once, in the
order they were written (chunks decompressed once), so the recording-order check and the
collection of the payloads are the same pass; rosbags would sort by time and the check
needed a second pass over every chunk. The walk over a chunk's records is compiled
(walk_chunk, by_topic): a topic's messages come out as arrays (log times, one buffer of
payloads and their offsets); a record it does not take as it is goes to the record-by-record
code (McapFile._record), which says what it is in the words it always had.

Only what is plainly well formed is taken: any record, compression, schema encoding or
metadata this module does not expect raises `Unsupported`, and the caller then reads the
bag with rosbags as before, which accepts or refuses it with its own message. So a bag is
refused for exactly the reasons it was before.
"""
import mmap
import struct
import zlib
from functools import lru_cache

import numpy as np

MAGIC = b'\x89MCAP0\r\n'
_HEAD = struct.Struct('<BQ')            # opcode, record length
_MESSAGE = struct.Struct('<HIQQ')       # channel id, sequence, log time, publish time
_CHUNK = struct.Struct('<QQQI')         # start, end, uncompressed size, crc
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_FOOTER = struct.Struct('<BQQQI')       # opcode, length 20, summary start, offset start, crc
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_DATA_END = 0x0F
QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


# channel_keys(): the key index of a wanted channel, else one of these
NOT_WANTED, NOT_IN_SUMMARY = -1, -2


class Unsupported(Exception):
    """Not a file this reader takes: read the bag with rosbags instead."""


class Backwards(Exception):
    """A log time went backwards within a topic, in recording order: (topic, previous, now)."""


def _string(buf, at):
    n, = _U32.unpack_from(buf, at)
    end = at + 4 + n
    if end > len(buf):
        raise Unsupported('string past its record')
    return bytes(buf[at + 4:end]).decode('utf-8'), end


def _map(buf, at):
    """MCAP Map<string, string> at ``at`` -> (dict, end)."""
    n, = _U32.unpack_from(buf, at)
    at, end, result = at + 4, at + 4 + n, {}
    while at < end:
        key, at = _string(buf, at)
        result[key], at = _string(buf, at)
    if at != end:
        raise Unsupported('map length')
    return result, end


def _records(buf, start, end):
    """(opcode, body start, body end) of the records in buf[start:end]."""
    at = start
    while at < end:
        if at + 9 > end:
            raise Unsupported('record head past the end')
        op, length = _HEAD.unpack_from(buf, at)
        body = at + 9
        at = body + length
        if at > end:
            raise Unsupported('record past the end')
        yield op, body, at


class LastLogTimes:
    """The newest log time of each wanted topic (key index) so far, in recording order."""

    def __init__(self, topics):
        self.topics = topics
        self.ns = np.zeros(len(topics), dtype=np.int64)
        self.seen = np.zeros(len(topics), dtype=np.bool_)


class MessageStage:
    """The wanted messages of a scan so far, in recording order (over chunks and files):
    found[:, :count] (walk_chunk's rows: key index, log ns, payload start, end) and the
    payloads one after another in staged[:fill]. Sorted by topic once, at the end
    (by_topic): a sort per chunk and a join of the pieces cost ~3 ms for the node sample.
    The buffers go on to the next scan of the process (`done`): new ones cost a page
    fault per 4 KiB written (~1600, ~2 ms, for the node sample)."""

    _spare = []                 # (found, staged) of a finished scan

    def __init__(self, size=0):
        """``size``: the payload bytes to expect (the chunks' uncompressed sizes)."""
        try:
            self.found, self.staged = self._spare.pop()     # (atomic: scans in threads)
        except IndexError:
            self.found, self.staged = np.empty((4, 0), dtype=np.int64), np.empty(0, dtype=np.uint8)
        self.count = self.fill = 0
        self.make_room(size)

    def make_room(self, size):
        """Room for the messages of a chunk of ``size`` bytes (grown by half at least)."""
        rows = self.count + size // _RECORD_MIN + 1
        if rows > self.found.shape[1]:
            found = np.empty((4, max(rows, self.found.shape[1] * 3 // 2)), dtype=np.int64)
            found[:, :self.count] = self.found[:, :self.count]
            self.found = found
        if self.fill + size > len(self.staged):
            staged = np.empty(max(self.fill + size, len(self.staged) * 3 // 2), dtype=np.uint8)
            staged[:self.fill] = self.staged[:self.fill]
            self.staged = staged

    def by_topic(self, topics):
        return by_topic(self.staged, self.found, self.count, topics)

    def done(self):
        """Leave the buffers to the next scan (those of a scan of up to _SPARE_BYTES)."""
        if self.found.nbytes + self.staged.nbytes <= _SPARE_BYTES and not self._spare:
            self._spare.append((self.found, self.staged))
        self.found = self.staged = None


_SPARE_BYTES = 256 << 20
_RECORD_MIN = 9 + _MESSAGE.size         # the shortest message record: rows a chunk can fill


def _u64(data, at):
    """The little-endian uint64 at data[at:at + 8] (unaligned)."""
    value = np.uint64(0)
    for i in range(8):
        value |= np.uint64(data[at + i]) << np.uint64(8 * i)
    return value


def walk_chunk(data, at, keys, last_ns, seen, found, count, staged, fill):
    """Walk the records of a decompressed chunk (uint8) from offset ``at``: each message on
    a wanted channel (``keys[channel id]`` >= 0, its key index) has its payload copied to
    ``staged`` at ``fill`` (fill + its length) and is put in column ``count`` of ``found``
    (int64 rows: key, log ns, payload start, end in staged), count + 1, and its log time
    checked against the topic's last (last_ns/seen, updated). Stops at the first record
    that is not a plain message on a channel of the summary (in log-time order, if wanted),
    a schema or a known channel: returns (its offset, or len(data) at the end; count; fill).
    What such a record means is for McapFile._record to say, in the words it always had.
    The caller leaves room for every record of the chunk (MessageStage.make_room)."""
    n = len(data)
    while at < n:
        if at + 9 > n:
            return at, count, fill
        op = data[at]
        length = _u64(data, at + 1)
        body = at + 9
        if length > np.uint64(n - body):
            return at, count, fill
        end = body + np.int64(length)
        if op == 5:                                        # OP_MESSAGE
            if end - body < 22:                            # _MESSAGE.size
                return at, count, fill
            channel = keys[np.int64(data[body]) | (np.int64(data[body + 1]) << 8)]
            if channel == -2:                              # NOT_IN_SUMMARY
                return at, count, fill
            if channel >= 0:
                t = _u64(data, body + 6)
                if (t >> np.uint64(63)) != np.uint64(0) or \
                        (seen[channel] and np.int64(t) < last_ns[channel]):
                    return at, count, fill
                seen[channel] = True
                last_ns[channel] = np.int64(t)
                size = end - body - 22
                copy_bytes(staged, fill, data, body + 22, size)
                found[0, count], found[1, count] = channel, np.int64(t)
                found[2, count], found[3, count] = fill, fill + size
                count += 1
                fill += size
        elif op == 4:                                      # OP_CHANNEL
            if end - body < 2 or \
                    keys[np.int64(data[body]) | (np.int64(data[body + 1]) << 8)] == -2:
                return at, count, fill
        elif op != 3:                                      # OP_SCHEMA
            return at, count, fill
        at = end
    return at, count, fill


def data_records(data, at, end, heads):
    """The records of the data section data[at:end] (uint8) that McapFile.scan looks at,
    as _records walks them: opcode, body start and end in the columns of ``heads`` (int64,
    3 rows), index records, attachments and metadata (0x07 - 0x0E) left out, up to the data
    end record. Returns (how many there are: more than fit in heads means call again with
    room for them; why the walk stopped: 0 at a data end record or data[end], 1 at a
    record head past the end, 2 at a record past the end; the uncompressed sizes that the
    chunks say, summed: what their messages need at most)."""
    count, declared = 0, np.uint64(0)
    while at < end:
        if at + 9 > end:
            return count, 1, declared
        op = data[at]
        length = _u64(data, at + 1)
        body = at + 9
        if length > np.uint64(end - body):
            return count, 2, declared
        if op < 0x07 or op > 0x0E:
            if count < heads.shape[1]:
                heads[0, count], heads[1, count], heads[2, count] = op, body, body + np.int64(length)
            count += 1
            if op == 0x0F:                                 # OP_DATA_END
                return count, 0, declared
            if op == 6 and length >= np.uint64(24):        # OP_CHUNK: its uncompressed size
                declared += min(_u64(data, body + 16), np.uint64(1) << np.uint64(40))
        at = body + np.int64(length)
    return count, 0, declared


def by_topic(data, found, count, topics):
    """The messages of found[:, :count] (walk_chunk: payloads in ``data``, the staged
    payloads of every chunk) topic by topic, in recording order within one: (first message
    of each key index and one past the last, topics + 1; log ns; the payloads one after
    another; their offsets, count + 1)."""
    first = np.zeros(topics + 1, dtype=np.int64)
    for i in range(count):
        first[found[0, i] + 1] += 1
    for k in range(topics):
        first[k + 1] += first[k]
    order, at = np.empty(count, dtype=np.int64), first[:-1].copy()
    for i in range(count):                   # a counting sort: stable
        order[at[found[0, i]]] = i
        at[found[0, i]] += 1
    log_ns, offsets = np.empty(count, dtype=np.int64), np.zeros(count + 1, dtype=np.int64)
    for j in range(count):
        i = order[j]
        log_ns[j] = found[1, i]
        offsets[j + 1] = offsets[j] + found[3, i] - found[2, i]
    out = np.empty(offsets[-1], dtype=np.uint8)
    for j in range(count):
        i = order[j]
        copy_bytes(out, offsets[j], data, found[2, i], found[3, i] - found[2, i])
    return first, log_ns, out, offsets


def _compiled():
    """Compile the walk's functions (in place of these names: walk_chunk calls _u64 and
    copy_bytes, the writer's one-memcpy copy of recording.layout) at the first walk, not when
    a bag is opened (`vehicle-sim play` opens bags without the model's compiler; numba's
    import alone is ~1 s)."""
    global _COMPILED, _u64, walk_chunk, data_records, by_topic, copy_bytes
    if not _COMPILED:
        from vehicle_sim.model.jit import jit
        from vehicle_sim.recording.layout import copy_bytes    # one memcpy a payload
        _u64, walk_chunk, by_topic = jit(_u64), jit(walk_chunk), jit(by_topic)
        data_records = jit(data_records)
        _COMPILED = True


_COMPILED = False
copy_bytes = None          # recording.layout.copy_bytes, bound by _compiled()


class McapFile:
    """An open MCAP file (memory-mapped): its schemas and channels from the summary."""

    def __init__(self, path):
        self.path = path
        with open(path, 'rb') as f:
            try:
                self._map = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
            except ValueError:          # empty file
                raise Unsupported('empty file') from None
        buf = self.buf = memoryview(self._map)
        n = len(buf)
        if n < 2 * len(MAGIC) + 9 + _FOOTER.size or buf[:8] != MAGIC or buf[n - 8:] != MAGIC:
            raise Unsupported('magic')
        op, length = _HEAD.unpack_from(buf, 8)
        if op != OP_HEADER:
            raise Unsupported('no header record')
        profile, _ = _string(buf, 17)
        if profile != 'ros2':
            raise Unsupported('profile')
        self.data_start = 17 + length
        footer_at = n - 8 - _FOOTER.size
        op, length, summary_start, _, _ = _FOOTER.unpack_from(buf, footer_at)
        if op != OP_FOOTER or length != 20 or not self.data_start <= summary_start <= footer_at \
                or summary_start == 0:
            raise Unsupported('footer')
        self.summary_start = summary_start
        self.schemas, self.channels = {}, {}       # id -> (name, encoding, data) / (topic, schema id, metadata)
        for op, body, end in _records(buf, summary_start, footer_at):
            self._summary_record(op, body, end)

    def _summary_record(self, op, body, end):
        buf = self.buf
        if op == OP_SCHEMA:
            sid, = _U16.unpack_from(buf, body)
            name, at = _string(buf, body + 2)
            encoding, at = _string(buf, at)
            size, = _U32.unpack_from(buf, at)
            self.schemas[sid] = (name, encoding, bytes(buf[at + 4:at + 4 + size]).decode('utf-8'))
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from('<HH', buf, body)
            topic, at = _string(buf, body + 4)
            encoding, at = _string(buf, at)
            metadata, _ = _map(buf, at)
            if encoding != 'cdr':
                raise Unsupported('message encoding')
            self.channels[cid] = (topic, sid, metadata)

    def close(self):
        buf, self.buf = self.buf, None
        if buf is not None:
            buf.release()
            self._map.close()

    def scan(self, keys, last, stage=None):
        """Collect the messages on the wanted channels in the order they were written into
        ``stage`` (a MessageStage; by default one sized by this file's chunks), returned.
        ``keys``: channel_keys(); ``last`` (LastLogTimes) carries the order check across
        chunks and files. Raises Backwards or Unsupported."""
        buf, decompressors = self.buf, {}
        records, stopped, declared = self._data_records()
        if stage is None:                 # (a chunk may lie about its size: it is checked)
            stage = MessageStage(min(declared, 16 * len(buf)))
        for op, body, rec_end in records:
            if op == OP_CHUNK:
                self._walk(self._chunk_data(body, rec_end, decompressors), keys, last, stage)
            elif op == OP_DATA_END:
                return stage
            elif op == OP_CHANNEL:
                self._known_channel(buf, body)
            elif op != OP_SCHEMA:
                raise Unsupported(f'record {op:#x} in the data section')   # e.g. unchunked messages
        raise Unsupported(('no data end record', 'record head past the end',
                           'record past the end')[stopped])

    def _data_records(self):
        """data_records() of the data section: ([(opcode, body, end)], why it stopped, the
        chunks' uncompressed sizes summed)."""
        _compiled()
        data, heads = np.frombuffer(self.buf, dtype=np.uint8), np.empty((3, 256), dtype=np.int64)
        while True:
            count, stopped, declared = data_records(data, self.data_start, self.summary_start, heads)
            if count <= heads.shape[1]:
                return list(zip(*heads[:, :count].tolist())), int(stopped), int(declared)
            heads = np.empty((3, count), dtype=np.int64)

    def channel_keys(self, channels):
        """walk_chunk's channel table of this file: ``channels`` {id: key index} of the
        wanted ones, NOT_WANTED for the file's other channels, else NOT_IN_SUMMARY."""
        keys = np.full(1 << 16, NOT_IN_SUMMARY, dtype=np.int32)
        keys[list(self.channels)] = NOT_WANTED
        for cid, key in channels.items():
            keys[cid] = key
        return keys

    def _chunk_data(self, body, end, decompressors):
        """The records of a chunk, decompressed (size and CRC checked)."""
        buf = self.buf
        _, _, size, crc = _CHUNK.unpack_from(buf, body)
        compression, at = _string(buf, body + _CHUNK.size)
        length, = _U64.unpack_from(buf, at)
        data = buf[at + 8:at + 8 + length]
        if at + 8 + length != end:
            raise Unsupported('chunk length')
        if compression == 'zstd':
            import zstandard
            if 'zstd' not in decompressors:
                decompressors['zstd'] = zstandard.ZstdDecompressor()
            try:
                # a damaged frame header can claim any content size, which decompress()
                # would allocate (MemoryError, or worse): only the size the chunk states
                if zstandard.frame_content_size(data) not in (-1, size):
                    raise Unsupported('chunk size')
                data = decompressors['zstd'].decompress(data, max_output_size=size)
            except zstandard.ZstdError:
                raise Unsupported('chunk data') from None
        elif compression == 'lz4':
            import lz4.frame
            try:
                data = lz4.frame.decompress(data)
            except RuntimeError:                  # lz4's error for a damaged frame
                raise Unsupported('chunk data') from None
        elif compression != '':
            raise Unsupported(f'chunk compression {compression!r}')
        if len(data) != size or (crc and zlib.crc32(data) != crc):
            raise Unsupported('chunk size or checksum')
        return data

    def _walk(self, data, keys, last, stage):
        """walk_chunk over the records of a decompressed chunk, and _record over those it
        leaves; the chunk's messages staged (MessageStage)."""
        _compiled()
        data = np.frombuffer(data, dtype=np.uint8)
        stage.make_room(len(data))
        at, count, fill = 0, stage.count, stage.fill
        while True:
            at, count, fill = walk_chunk(data, at, keys, last.ns, last.seen, stage.found, count,
                                         stage.staged, fill)
            if at >= len(data):
                break
            at = self._record(data, at, keys, last)          # raises, but for odd channel records
        stage.count, stage.fill = int(count), int(fill)

    def _record(self, data, at, keys, last):
        """The record at ``at`` of a chunk that walk_chunk left: raise what it is (or, for a
        channel record too short to name its channel, check that channel as it reads), else
        return the offset of the next record."""
        n = len(data)
        if at + 9 > n:
            raise Unsupported('record head past the chunk end')
        op, length = _HEAD.unpack_from(data, at)
        body = at + 9
        if body + length > n:
            raise Unsupported('record past the chunk end')
        if op == OP_MESSAGE:
            if length < _MESSAGE.size:
                raise Unsupported('message record length')
            cid, _, log_ns, _ = _MESSAGE.unpack_from(data, body)
            key = int(keys[cid])
            if key == NOT_IN_SUMMARY:
                raise Unsupported(f'channel {cid} is not in the summary')
            if key == NOT_WANTED:
                return body + length
            if last.seen[key] and log_ns < last.ns[key]:
                raise Backwards(last.topics[key], int(last.ns[key]), log_ns)
            raise Unsupported('log time past int64')
        if op == OP_CHANNEL:
            self._known_channel(data, body)
        elif op != OP_SCHEMA:
            raise Unsupported(f'record {op:#x} in a chunk')
        return body + length

    def _known_channel(self, buf, body):
        """The summary lists every channel (else the topics were taken from it wrongly)."""
        cid, = _U16.unpack_from(buf, body)
        if cid not in self.channels:
            raise Unsupported(f'channel {cid} is not in the summary')


@lru_cache(maxsize=256)
def qos_ok(text):
    """True if an offered_qos_profiles YAML text is a list of complete QoS profiles (what
    rosbags' parse_qos takes without raising)."""
    if not text:
        return True
    import yaml
    try:
        items = _loaded_qos(text)
    except yaml.YAMLError:
        return False
    return isinstance(items, list) and all(_qos_profile_ok(item) for item in items)


@lru_cache(maxsize=256)
def _loaded_qos(text):
    """An offered_qos_profiles YAML text, parsed once per process (the bags of one recorder
    carry the same few): shared, only to be read."""
    import yaml
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))


def _qos_profile_ok(item):
    if not isinstance(item, dict) or any(k not in item for k in QOS_KEYS):
        return False
    times = ('deadline', 'lifespan', 'liveliness_lease_duration')
    return all(isinstance(item[k], dict) and 'sec' in item[k] and 'nsec' in item[k] for k in times)


class NativeIndex:
    """A rosbag2 MCAP bag opened as rosbags' AnyReader would open it (same topics, times,
    counts and typestore, the same checks of the metadata and the files), from metadata.yaml
    (already parsed) and the files' summaries. `open` returns None where it cannot be sure."""

    def __init__(self, bag_dir, info, default_store):
        try:
            version = int(info['version'])
            names = list(info['relative_file_paths'])
            if version > 9 or info['storage_identifier'] != 'mcap' or not names:
                raise Unsupported('metadata')
            if str(info.get('compression_mode') or '').lower() not in ('', 'none'):
                raise Unsupported('compressed files')
            self.connections = []            # (topic, type, type hash, qos) as metadata lists them
            for item in info['topics_with_message_count']:
                meta = item['topic_metadata']
                if meta['serialization_format'] != 'cdr':
                    raise Unsupported('serialization format')
                qos = meta.get('offered_qos_profiles', [])
                if not (qos_ok(qos) if isinstance(qos, str) else _qos_list_ok(qos)):
                    raise Unsupported('qos')
                int(item['message_count'])
                self.connections.append((str(meta['name']), str(meta['type']),
                                         meta.get('type_description_hash', ''), qos))
            duration = int(info['duration']['nanoseconds'])
            start = int(info['starting_time']['nanoseconds_since_epoch'])
            self.message_count = int(info['message_count'])
        except (KeyError, TypeError, ValueError, AttributeError):
            raise Unsupported('metadata') from None
        self.start_ns = start if self.message_count else 0
        self.end_ns = start + duration + 1 if self.message_count else 0
        self.topics = {}
        for topic, msgtype, _, _ in self.connections:
            self.topics.setdefault(topic, msgtype)
        from pathlib import Path, PurePath
        paths = [Path(bag_dir) / PurePath(n).name for n in names]
        if not all(p.is_file() for p in paths):
            raise Unsupported('missing files')
        self.files = []
        try:
            for p in paths:
                self.files.append(McapFile(p))
            self.typestore = _typestore(self._definitions(), default_store)
        except BaseException:
            self.close()
            raise

    @classmethod
    def open(cls, bag_dir, info, default_store):
        try:
            return cls(bag_dir, info, default_store)
        except (Unsupported, OSError, struct.error, UnicodeDecodeError):
            return None

    def _definitions(self):
        """((type, msg definition, type hash), ...) of the metadata's topics: rosbags takes a
        topic's definition from the first channel of the files whose schema has its type."""
        schemas = []
        for f in self.files:
            for topic, sid, metadata in f.channels.values():
                qos = metadata.get('offered_qos_profiles', '')
                if not qos_ok(qos):
                    raise Unsupported('channel qos')
                schema = f.schemas.get(sid)
                if schema is None:
                    raise Unsupported('schemaless channel')
                if schema[1] not in ('ros2msg', ''):
                    raise Unsupported(f'schema encoding {schema[1]!r}')
                schemas.append(schema)
        found = []
        for _, msgtype, digest, _ in self.connections:
            text = next((data for name, encoding, data in schemas
                         if name == msgtype and encoding == 'ros2msg'), None)
            if text is not None:
                found.append((msgtype, text, digest))
        return tuple(found)

    def channels_of(self, f, wanted):
        """{channel id: topic} of file f for the wanted topics. Raises Unsupported unless
        each such channel matches the one metadata entry of its topic in type and QoS (where
        rosbags would skip a channel's messages or take them for another entry)."""
        result = {}
        for cid, (topic, sid, metadata) in f.channels.items():
            if topic not in wanted:
                continue
            entries = [(msgtype, qos) for name, msgtype, _, qos in self.connections if name == topic]
            schema = f.schemas.get(sid)
            if len(entries) != 1 or schema is None or entries[0][0] != schema[0] or \
                    _parsed_qos(entries[0][1]) != _parsed_qos(metadata.get('offered_qos_profiles', '')):
                raise Unsupported(f'channel {cid} ({topic}) does not match its metadata entry')
            result[cid] = topic
        return result

    def scan(self, wanted):
        """{topic: (log ns int64 array, msg_adapters.cdr.PayloadColumn)} of the wanted topics,
        in recording order (which is log-time order within a topic, else Backwards). Every
        topic's payloads are in one buffer, each topic's a slice of it: numpy gives an
        allocation of 4 MiB or more huge pages (madvise), where one per topic took ~2 us per
        new 4 KiB page (3 ms for the 4.5 MB of the node sample)."""
        from msg_adapters.cdr import PayloadColumn
        wanted = list(dict.fromkeys(wanted))
        last, stage = LastLogTimes(wanted), None
        index = {topic: k for k, topic in enumerate(wanted)}
        for f in self.files:
            channels = self.channels_of(f, set(wanted))
            if channels:
                stage = f.scan(f.channel_keys({cid: index[t] for cid, t in channels.items()}),
                               last, stage)
        stage = stage or MessageStage()
        first, log_ns, payloads, offsets = stage.by_topic(len(wanted))
        stage.done()
        first = first.tolist()
        out = {}
        for k, topic in enumerate(wanted):
            a, b = first[k], first[k + 1]
            out[topic] = (log_ns[a:b], PayloadColumn(payloads[offsets[a]:offsets[b]],
                                                     offsets[a:b + 1] - offsets[a]))
        return out

    def close(self):
        for f in getattr(self, 'files', ()):
            try:
                f.close()
            except BufferError:       # a view still alive: the map goes with it
                pass


def _parsed_qos(qos):
    if isinstance(qos, str):
        return _loaded_qos(qos) if qos else []
    return list(qos or [])


def _qos_list_ok(qos):
    return isinstance(qos, list) and all(_qos_profile_ok(item) for item in qos)


_TYPESTORES = {}


def _typestore(definitions, default_store):
    """AnyReader's typestore: the bag's own definitions (their type hashes checked), or the
    default store's types where the bag carries none; one per set of definitions and process
    (a batch of bags from one recorder parses them once)."""
    key = definitions or ('default', id(default_store))
    store = _TYPESTORES.get(key)
    if store is None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        typs = {}
        try:
            if definitions:
                for msgtype, text, _ in definitions:
                    typs.update(get_types_from_msg(text, msgtype))
            else:
                typs.update(default_store.fielddefs)
            store = get_typestore(Stores.EMPTY)
            store.register(typs)
            for msgtype, _, digest in definitions:
                if digest and store.hash_rihs01(msgtype) != digest:
                    raise Unsupported('type hash')    # rosbags says which
        except Unsupported:
            raise
        except Exception:                             # noqa: BLE001 -- rosbags says what
            raise Unsupported('definitions') from None
        if len(_TYPESTORES) > 32:
            _TYPESTORES.clear()
        _TYPESTORES[key] = store
    return store
