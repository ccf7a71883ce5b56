"""The one-pass MCAP reader (replay/mcap_native.py) reads what rosbags reads, and refuses
what rosbags refuses with the same words (it hands anything unusual to rosbags)."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from vehicle_sim.replay import mcap_native, samples
from vehicle_sim.replay.errors import BagError
from vehicle_sim.replay.pipeline import ReplayJob, replay_bag
from vehicle_sim.replay.reader import open_bag

BAGS = Path(__file__).resolve().parents[1] / 'bags'


@pytest.fixture
def rosbags_only(monkeypatch):
    """Bags opened inside this fixture's scope take the rosbags path, as before."""
    def use_rosbags():
        monkeypatch.setattr(mcap_native.NativeIndex, 'open', classmethod(lambda cls, *a: None))
    return use_rosbags


def _command_bag(path):
    store = samples.jazzy()
    f32, f64 = store.types['std_msgs/msg/Float32'], store.types['std_msgs/msg/Float64']
    msgs = [('/vehicle/cmd/steering', 'std_msgs/msg/Float64', 5 + 10_000_000 * i, f64(data=0.01 * i))
            for i in range(300)]
    msgs += [('/vehicle/cmd/throttle', 'std_msgs/msg/Float32', 7 + 20_000_000 * i, f32(data=0.002 * i))
             for i in range(150)]
    msgs.sort(key=lambda m: m[2])
    return samples.write_bag(path, msgs)


def _read_all(path):
    from msg_adapters.encode import default_template
    from vehicle_sim.recording.topics import output_topic
    with open_bag(path) as bag:
        decode = {f'/vehicle/{key}': (output_topic(key).type_name, default_template(key))
                  for key in ('odom', 'applied_inputs')}
        data = bag.read(list(bag.topics), keep_raw=list(bag.topics), decode=decode)
        head = (bag.storage, bag.start_ns, bag.end_ns, bag.message_count, bag.topics,
                bag._native is not None and bag._reader is None)     # read without rosbags
    return head, data


def _without_crcs(src, dst):
    """A copy of a bag with every chunk's CRC set to 0 (not computed, as rosbags' writer
    leaves it): read without the check."""
    from mcap.reader import make_reader
    shutil.copytree(src, dst)
    mcap = next(dst.glob('*.mcap'))
    with open(mcap, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = bytearray(mcap.read_bytes())
    for c in chunks:
        data[c.chunk_start_offset + 9 + 24:c.chunk_start_offset + 9 + 28] = b'\0\0\0\0'
    mcap.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize('how', ['as written', 'no CRCs'])
@pytest.mark.parametrize('name', ['node_closed_loop', 'step_steer', 'commands'])
def test_one_pass_read_equals_the_rosbags_read(name, how, tmp_path, rosbags_only):
    path = _command_bag(tmp_path / 'cmd') if name == 'commands' else BAGS / name
    if how == 'no CRCs':
        path = _without_crcs(path, tmp_path / 'nocrc')
    head, data = _read_all(path)
    assert head[-1], 'the bag was not read in one pass'
    rosbags_only()
    old_head, old = _read_all(path)
    assert not old_head[-1]
    assert head[:-1] == old_head[:-1]
    assert list(data) == list(old)
    for topic, d in data.items():
        o = old[topic]
        assert d.msgtype == o.msgtype and np.array_equal(d.log_ns, o.log_ns), topic
        assert (d.stamp_ns is None) == (o.stamp_ns is None)
        assert d.stamp_ns is None or np.array_equal(d.stamp_ns, o.stamp_ns), topic
        assert [bytes(r) for r in d.raw] == [bytes(r) for r in o.raw], topic
        assert (d.values is None) == (o.values is None)
        assert d.values is None or np.array_equal(d.values, o.values), topic
        assert repr(d.messages[len(d) // 2]) == repr(o.messages[len(o) // 2]), topic


def _damaged(tmp_path, how):
    bag = tmp_path / how
    shutil.copytree(BAGS / 'node_closed_loop', bag)
    meta_path = bag / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    info = meta['rosbag2_bagfile_information']
    mcap = bag / 'bag_0.mcap'
    if how == 'chunk_byte':              # a flipped byte in the middle of a chunk's compressed data
        from mcap.reader import make_reader
        with open(mcap, 'rb') as f:
            chunk = make_reader(f).get_summary().chunk_indexes[3]
        data = bytearray(mcap.read_bytes())
        data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF
        mcap.write_bytes(bytes(data))
    elif how.startswith('zstd_'):         # a damaged zstd frame: its magic, its content size
        from mcap.reader import make_reader
        with open(mcap, 'rb') as f:
            chunk = make_reader(f).get_summary().chunk_indexes[3]
        data = bytearray(mcap.read_bytes())
        body = chunk.chunk_start_offset + 9                 # opcode, record length
        name_length = int.from_bytes(data[body + 28:body + 32], 'little')
        frame = body + 32 + name_length + 8                 # 'zstd', the records' length
        data[frame + (0 if how == 'zstd_magic' else 4)] ^= 0x55
        mcap.write_bytes(bytes(data))
    elif how == 'type_hash':             # definitions that do not match their type hashes
        for t in info['topics_with_message_count']:
            t['topic_metadata']['type_description_hash'] = 'RIHS01_' + '0' * 64
    elif how == 'qos':                   # an offered QoS profile without its depth
        for t in info['topics_with_message_count']:
            for q in t['topic_metadata']['offered_qos_profiles']:
                q.pop('depth', None)
    elif how == 'version':
        info['version'] = 10
    elif how == 'missing_file':
        info['relative_file_paths'] = ['bag_0.mcap', 'bag_1.mcap']
    meta_path.write_text(yaml.safe_dump(meta))
    return bag


@pytest.mark.parametrize('how', ['chunk_byte', 'zstd_magic', 'zstd_content_size', 'type_hash', 'qos',
                                 'version', 'missing_file'])
def test_a_damaged_bag_gets_the_same_verdict_as_before(how, tmp_path, rosbags_only):
    """... and a damaged zstd frame is a bag that cannot be read, not an internal error (a
    frame header claiming a huge content size was a MemoryError: never allocated now)."""
    bag = _damaged(tmp_path, how)

    def verdict():
        job = ReplayJob(input=str(bag), output=str(tmp_path / 'out' / how), label=how,
                        report_dir=str(tmp_path / 'rep'), plots='none')
        entry = replay_bag(job)
        return entry['status'], entry['error'], entry['signals_failed']

    now = verdict()
    if how.startswith('zstd_'):
        assert now[0] == 'error' and now[1].startswith('cannot read messages (truncated or corrupt?)')
    rosbags_only()
    assert now == verdict()


def test_time_going_back_across_chunks_is_found_in_recording_order(tmp_path, rosbags_only):
    """A topic whose log times jump back between two chunks (a restarted clock): rosbags
    sorts them; the one pass sees the recording order and names the jump, as the second
    pass did."""
    from vehicle_sim.recording import BagWriter
    from msg_adapters.cdr import float64_message
    path = tmp_path / 'jump'
    writer = BagWriter(path, chunk_size=4096)
    h = writer.add_topic('/vehicle/cmd/steering', 'std_msgs/msg/Float64')
    h2 = writer.add_topic('/vehicle/cmd/throttle', 'std_msgs/msg/Float64')
    times = [i * 10_000_000 for i in range(400)] + [i * 10_000_000 + 5 for i in range(100, 200)]
    for k, t in enumerate(times):
        writer.write(h, t, float64_message(0.1))
        writer.write(h2, 4_000_000_000 - t if k >= 398 else t, float64_message(0.2))  # back first
    writer.close()
    with open_bag(path) as bag:
        assert bag._native is not None
        with pytest.raises(BagError) as native:
            bag.read(['/vehicle/cmd/throttle', '/vehicle/cmd/steering'])
    rosbags_only()
    with open_bag(path) as bag:
        with pytest.raises(BagError) as before:
            bag.read(['/vehicle/cmd/throttle', '/vehicle/cmd/steering'])
    assert str(native.value) == str(before.value)
    assert 'throttle: log time 3.970000 s then 0.020000 s' in str(native.value)   # the first


def test_a_channel_rosbags_would_match_otherwise_is_read_by_rosbags(tmp_path):
    """Offered QoS in metadata.yaml other than the file's: rosbags decides (here: it skips
    the channel's messages), the one-pass reader does not guess."""
    bag = tmp_path / 'qos'
    shutil.copytree(BAGS / 'step_steer', bag)
    meta_path = bag / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    for t in meta['rosbag2_bagfile_information']['topics_with_message_count']:
        for q in t['topic_metadata']['offered_qos_profiles']:
            q['depth'] = q['depth'] + 1
    meta_path.write_text(yaml.safe_dump(meta))
    with open_bag(bag) as b:
        assert b._native is not None
        with pytest.raises(mcap_native.Unsupported):
            b._native.scan(list(b.topics))
        assert b.read(list(b.topics)) == {}       # what rosbags makes of it


def _hostile_commands(path, steer_type):
    """Scalar commands with what the adapters reject or clamp: NaN, inf, out of range, a
    burst over the rate limit; throttle as Float64, steering as ``steer_type``."""
    store = samples.jazzy()
    f64, steer = store.types['std_msgs/msg/Float64'], store.types[steer_type]
    values = [0.1, float("nan"), 0.3, float("inf"), -40.0, 0.2, float("-inf"), 3e38, 0.05]
    msgs = [('/vehicle/cmd/steering', steer_type, 1_000 + 7_000_000 * i, steer(data=v))
            for i, v in enumerate(values * 20)]
    msgs += [('/vehicle/cmd/throttle', 'std_msgs/msg/Float64', 3_000 + 50_000 * i,  # 20 kHz burst
              f64(data=0.001 * i - 0.1)) for i in range(400)]
    msgs += [('/vehicle/cmd/brake', 'std_msgs/msg/Float64', 2_000_000_000, f64(data=2.0))]
    msgs.sort(key=lambda m: m[2])
    return samples.write_bag(path, msgs)


@pytest.mark.parametrize('steer_type', ['std_msgs/msg/Float64', 'std_msgs/msg/Float32'])
def test_scalar_commands_decoded_to_arrays_replay_as_the_messages_did(steer_type, tmp_path, monkeypatch):
    from msg_adapters.cdr import ScalarPayloads
    import vehicle_sim.replay.pipeline as pipeline
    bag = _hostile_commands(tmp_path / 'cmds', steer_type)
    decoded = []
    real = ScalarPayloads.decode
    monkeypatch.setattr(ScalarPayloads, 'decode', lambda self, p: decoded.append(real(self, p)) or decoded[-1])

    def replay(name):
        job = ReplayJob(input=str(bag), output=str(tmp_path / name / 'out'), label=name,
                        report_dir=str(tmp_path / 'rep'), plots='none')
        entry = replay_bag(job)
        assert entry['status'] == 'no_reference', entry['error']
        mcap = next((tmp_path / name / 'out').glob('*.mcap')).read_bytes()
        return mcap, entry['commands'], entry['steps']

    arrays = replay('arrays')
    assert len(decoded) == 3 and all(d is not None for d in decoded)      # all three topics
    monkeypatch.setattr(ScalarPayloads, 'decode', lambda self, p: None)    # message by message
    assert replay('messages') == arrays
    rejected = {ch: c['rejected'] for ch, c in arrays[1].items()}
    assert rejected['steering'] == 60 and rejected['throttle'] > 100, rejected   # NaN, +-inf; rate
    assert pipeline.SCALAR_COMMAND_TYPES == tuple(ScalarPayloads._VALUE)


def test_a_scalar_payload_of_another_layout_is_deserialized():
    from msg_adapters.cdr import ScalarPayloads, float64_message
    dec = ScalarPayloads('std_msgs/msg/Float64')
    good = [float64_message(v) for v in (0.5, -1.0)]
    values, stamps = dec.decode(good)
    assert values.tolist() == [[0.5], [-1.0]] and stamps is None
    assert dec.decode(good + [float64_message(1.0) + b'\0' * 4]) is None    # trailing padding
    assert dec.decode(good + [b'\x01\x00\x00\x00' + good[0][4:]]) is None    # big endian header
    assert ScalarPayloads('std_msgs/msg/Float32').decode([b'\x00\x01\x00\x00\x00\x00\xc0\x3f'])[0].tolist() == [[1.5]]


# -- the compiled record walk (mcap_native.walk_chunk) against the record-by-record walk ----
def _struct_walk(f, data, channels, last):
    """The walk McapFile._chunk did before walk_chunk, struct by struct (the specification):
    {key: [(log ns, payload)]} of the channels {id: key} in recording order, ``last`` {key:
    log ns} updated; raises what it raised."""
    from vehicle_sim.replay.mcap_native import (_HEAD, _MESSAGE, OP_CHANNEL, OP_MESSAGE, OP_SCHEMA,
                                                Backwards, Unsupported)
    out, at, n = {}, 0, len(data)
    while at < n:
        if at + 9 > n:
            raise Unsupported('record head past the chunk end')
        op, length = _HEAD.unpack_from(data, at)
        body = at + 9
        at = body + length
        if at > n:
            raise Unsupported('record past the chunk end')
        if op == OP_MESSAGE:
            if length < _MESSAGE.size:
                raise Unsupported('message record length')
            cid, _, log_ns, _ = _MESSAGE.unpack_from(data, body)
            key = channels.get(cid)
            if key is None:
                if cid not in f.channels:
                    raise Unsupported(f'channel {cid} is not in the summary')
            else:
                if key in last and log_ns < last[key]:
                    raise Backwards(key, last[key], log_ns)
                last[key] = log_ns
                out.setdefault(key, []).append((log_ns, bytes(data[body + _MESSAGE.size:at])))
        elif op == OP_CHANNEL:
            f._known_channel(data, body)
        elif op != OP_SCHEMA:
            raise Unsupported(f'record {op:#x} in a chunk')
    return out


def _compiled_walk(f, data, channels, topics, last=None):
    """The same through McapFile._walk (walk_chunk and _record): {key: [(log ns, payload)]}."""
    last = last or mcap_native.LastLogTimes(topics)
    stage = mcap_native.MessageStage()
    f._walk(data, f.channel_keys({cid: topics.index(k) for cid, k in channels.items()}), last, stage)
    first, log_ns, payloads, offsets = stage.by_topic(len(topics))
    out = {}
    for k, topic in enumerate(topics):
        for i in range(first[k], first[k + 1]):
            out.setdefault(topic, []).append((int(log_ns[i]), payloads[offsets[i]:offsets[i + 1]].tobytes()))
    return out


def _outcome(walk, *args):
    try:
        return 'read', walk(*args)
    except (mcap_native.Unsupported, mcap_native.Backwards) as err:
        return type(err).__name__, err.args


def _chunks(path):
    """(McapFile, [decompressed chunk bytes]) of a bag's first MCAP file."""
    f = mcap_native.McapFile(next(Path(path).glob('*.mcap')))
    chunks = []
    for op, body, end in mcap_native._records(f.buf, f.data_start, f.summary_start):
        if op == mcap_native.OP_CHUNK:
            chunks.append(bytes(f._chunk_data(body, end, {})))
    return f, chunks


@pytest.mark.parametrize('name', ['node_closed_loop', 'step_steer'])
def test_the_compiled_record_walk_collects_what_the_struct_walk_collects(name):
    f, chunks = _chunks(BAGS / name)
    topics = sorted({t for t, _, _ in f.channels.values()})
    for wanted in (topics, topics[::3]):                  # every topic; some
        channels = {cid: t for cid, (t, _, _) in f.channels.items() if t in wanted}
        before, compiled = {}, mcap_native.LastLogTimes(wanted)
        for data in chunks:
            assert _compiled_walk(f, data, channels, wanted, compiled) == \
                _struct_walk(f, memoryview(data), channels, before)
    f.close()
    import os
    assert hasattr(mcap_native.walk_chunk, 'py_func') or os.environ.get('NUMBA_DISABLE_JIT') == '1'


def test_a_damaged_chunk_gets_the_same_verdict_from_the_compiled_walk():
    """Cut short, bytes flipped, a record length or channel id changed, a message moved back
    in time, an unknown opcode: walk_chunk stops where the struct walk raised, and _record
    raises the same (or both read the same messages)."""
    f, chunks = _chunks(BAGS / 'node_closed_loop')
    topics = sorted({t for t, _, _ in f.channels.values()})
    channels = {cid: t for cid, (t, _, _) in f.channels.items()}
    rng = np.random.default_rng(20261222)

    def pick(values):
        return values[rng.integers(len(values))]
    data = bytearray(chunks[1])
    heads, at = [], 0                                   # record offsets of the intact chunk
    while at < len(data):
        heads.append(at)
        at += 9 + int.from_bytes(data[at + 1:at + 9], 'little')
    verdicts = set()
    for trial in range(400):
        bad = bytearray(data)
        how, past_int64 = trial % 6, False
        at = heads[rng.integers(len(heads))]
        if how == 0:
            bad = bad[:rng.integers(1, len(bad))]
        elif how == 1:
            bad[rng.integers(len(bad))] ^= 1 << int(rng.integers(8))
        elif how == 2:                                   # a record length, 0 .. 2^64 - 1
            bad[at + 1:at + 9] = pick([0, 1, 21, 2 ** 63, 2 ** 64 - 1, int(rng.integers(1, 400))]) \
                .to_bytes(8, 'little')
        elif how == 3 and bad[at] in (mcap_native.OP_MESSAGE, mcap_native.OP_CHANNEL):
            bad[at + 9:at + 11] = pick([99, 0, max(channels)]).to_bytes(2, 'little')
        elif how == 4 and bad[at] == mcap_native.OP_MESSAGE:   # back in time, or past int64
            bad[at + 15:at + 23] = pick([0, 2 ** 63 + 5]).to_bytes(8, 'little')
            past_int64 = bad[at + 22] >= 0x80
        elif how == 5:
            bad[at] = pick([0, 2, 6, 7, 0x0F, 0x42])
        args = (f, bytes(bad), channels)
        compiled = _outcome(_compiled_walk, *args, topics)
        before = _outcome(lambda *a: _struct_walk(*a, {}), f, memoryview(bytes(bad)), channels)
        if how == 4 and past_int64 and compiled == ('Unsupported', ('log time past int64',)):
            continue           # after the year 2262: rosbags decides (int64 arrays of log times)
        assert compiled == before, (trial, how)
        verdicts.add(compiled[0] if compiled[0] != 'Unsupported' else compiled[1][0].split(' ')[0])
    assert {'read', 'Backwards', 'record', 'message', 'channel'} <= verdicts   # all were met
    f.close()


def test_a_payload_column_is_the_payloads_it_was_made_of():
    from msg_adapters.cdr import PayloadColumn, payload_rows
    payloads = [b'\x00\x01\x00\x00abcd', b'', b'\x00\x01\x00\x00xy', b'\x00\x01\x00\x00abcd']
    column = PayloadColumn.of(payloads)
    assert len(column) == 4 and list(column) == payloads
    assert [column[i] for i in range(-4, 4)] == payloads + payloads
    assert column.rows() is None and payload_rows(column, 8) is None
    same = PayloadColumn.of([payloads[0], payloads[3]])
    assert same.rows().tolist() == [list(payloads[0])] * 2 and same.rows(7) is None
    assert payload_rows([payloads[0], payloads[3]], 8).tolist() == same.rows(8).tolist()
    assert PayloadColumn.of([]).rows() is None and list(PayloadColumn.of([])) == []
    with pytest.raises(IndexError):
        column[4]


def test_the_array_decoders_decode_a_column_as_they_decode_its_list(tmp_path):
    from msg_adapters.cdr import PayloadColumn
    from msg_adapters.encode import default_template
    with open_bag(BAGS / 'node_closed_loop') as bag:
        raw = bag._native.scan(['/vehicle/odom', '/vehicle/applied_inputs', '/vehicle/cmd/steering'])
    from msg_adapters.cdr import ScalarPayloads
    for topic, decoder in (('/vehicle/odom', default_template('odom')),
                           ('/vehicle/applied_inputs', default_template('applied_inputs')),
                           ('/vehicle/cmd/steering', ScalarPayloads('std_msgs/msg/Float64'))):
        column = raw[topic][1]
        assert isinstance(column, PayloadColumn) and len(column) > 100
        values, stamps = decoder.decode(column)
        listed, listed_stamps = decoder.decode(list(column))
        assert np.array_equal(values, listed) and (stamps is None) == (listed_stamps is None)
        assert stamps is None or np.array_equal(stamps, listed_stamps)
        odd = PayloadColumn.of(list(column)[:5] + [column[5][:-1]])     # one byte short
        assert decoder.decode(odd) is None and decoder.decode(list(odd)) is None


def _two_file_bag(path, second_start_ns):
    """A rosbag2 bag of two MCAP files (the second: 50 steering commands from
    second_start_ns on), its metadata.yaml listing both as a recorder that splits files does."""
    first = _command_bag(path)
    f64 = samples.jazzy().types['std_msgs/msg/Float64']
    second = samples.write_bag(path.parent / (path.name + '_2'), [
        ('/vehicle/cmd/steering', 'std_msgs/msg/Float64', second_start_ns + 3 * i, f64(data=0.5 * i))
        for i in range(50)])
    meta_path = first / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    info = meta['rosbag2_bagfile_information']
    other = yaml.safe_load((second / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    shutil.copy(next(second.glob('*.mcap')), first / 'cmd_1.mcap')
    info['relative_file_paths'].append('cmd_1.mcap')
    info['files'].append(dict(other['files'][0], path='cmd_1.mcap'))
    info['message_count'] += other['message_count']
    start, end = (min(i['starting_time']['nanoseconds_since_epoch'] for i in (info, other)),
                  max(i['starting_time']['nanoseconds_since_epoch'] + i['duration']['nanoseconds']
                      for i in (info, other)))
    info['starting_time']['nanoseconds_since_epoch'], info['duration']['nanoseconds'] = start, end - start
    for t in info['topics_with_message_count']:
        if t['topic_metadata']['name'] == '/vehicle/cmd/steering':
            t['message_count'] += other['message_count']
    meta_path.write_text(yaml.safe_dump(meta))
    return first


@pytest.mark.parametrize('second_start_ns', [10_000_000_000, 1_000_000_000])
def test_a_bag_of_two_files_reads_as_rosbags_reads_it(second_start_ns, tmp_path, rosbags_only):
    """The files one after another (the log-time check carried from one to the next): the
    same TopicData both ways, or (the second file's times going back into the first's) the
    same refusal."""
    bag = _two_file_bag(tmp_path / 'two', second_start_ns)

    def read():
        with open_bag(bag) as b:
            native = b._native is not None
            try:
                return native, b.read(list(b.topics), keep_raw=list(b.topics))
            except BagError as err:
                return native, str(err)
    native, now = read()
    rosbags_only()
    _, before = read()
    assert native
    if isinstance(before, str):
        assert second_start_ns < 3_000_000_000 and now == before and 'backwards' in now
        return
    assert list(now) == list(before)
    for topic, d in now.items():
        assert np.array_equal(d.log_ns, before[topic].log_ns), topic
        assert list(d.raw) == list(before[topic].raw), topic
    assert len(now['/vehicle/cmd/steering']) == 350
