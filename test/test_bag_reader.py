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


@pytest.mark.parametrize('how', ['chunk_byte', 'type_hash', 'qos', 'version', 'missing_file'])
def test_a_damaged_bag_gets_the_same_verdict_as_before(how, tmp_path, rosbags_only):
    bag = _damaged(tmp_path, how)

    def verdict():
        job = ReplayJob(input=str(bag), output=str(tmp_path / 'out' / how), label=how,
                        report_dir=str(tmp_path / 'rep'), plots='none')
        entry = replay_bag(job)
        return entry['status'], entry['error'], entry['signals_failed']

    now = verdict()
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
