"""rosbag2 MCAP writer and the recorder process: readers open the bags, output is deterministic,
a SIGKILL of the recording process loses nothing pumped, killing the writer too loses <= ~0.5 s."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from vehicle_sim.recording import topics
from vehicle_sim.recording.process_writer import ProcessBagWriter
from vehicle_sim.recording.writer import BagWriter, is_complete, repair

ROOT = Path(__file__).resolve().parent.parent
TS = get_typestore(Stores.ROS2_JAZZY)


def _float64(v):
    return TS.serialize_cdr(TS.types['std_msgs/msg/Float64'](data=v), 'std_msgs/msg/Float64')


def _write_sample(path, n=200, cls=BagWriter, **kw):
    w = cls(path, **kw)
    h1 = w.add_topic('/vehicle/cmd/steering', 'std_msgs/msg/Float64', topics.QOS_RECORDED)
    h2 = w.add_topic('/vehicle/applied_inputs', 'std_msgs/msg/Float64MultiArray', [topics.QOS_RECORDED])
    arr = TS.types['std_msgs/msg/Float64MultiArray']
    layout = TS.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
    import numpy as np
    for k in range(n):
        t = k * 2_000_000
        w.write(h1, t, _float64(0.01 * k))
        w.write(h2, t, TS.serialize_cdr(arr(layout=layout, data=np.array([0.01 * k, 0.5, 0.0])),
                                        'std_msgs/msg/Float64MultiArray'))
    w.close()
    return w


def test_rosbags_and_mcap_read_it(tmp_path):
    bag = tmp_path / 'bag'
    _write_sample(bag)
    assert (bag / 'metadata.yaml').is_file() and (bag / 'bag_0.mcap').is_file()
    with AnyReader([bag], default_typestore=TS) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {'/vehicle/cmd/steering': 200, '/vehicle/applied_inputs': 200}
        msgs = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    steer = [m for topic, t, m in msgs if topic == '/vehicle/cmd/steering']
    assert steer[10].data == pytest.approx(0.1)
    with open(bag / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas['std_msgs/msg/Float64MultiArray'].encoding == 'ros2msg'
        assert b'MultiArrayDimension' in schemas['std_msgs/msg/Float64MultiArray'].data
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        assert sum(summary.statistics.channel_message_counts.values()) == 400
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == 400 and meta['duration']['nanoseconds'] == 199 * 2_000_000


def test_same_messages_give_identical_bytes(tmp_path):
    # same bag name (it is part of the content: file name in the metadata), other places
    _write_sample(tmp_path / 'a' / 'bag')
    _write_sample(tmp_path / 'b' / 'bag')
    for name in ('bag_0.mcap', 'metadata.yaml'):
        assert (tmp_path / 'a/bag' / name).read_bytes() == (tmp_path / 'b/bag' / name).read_bytes()


@pytest.mark.parametrize('chunk_size', [1 << 20, 700], ids=['default chunks', 'many chunks'])
@pytest.mark.parametrize('flush_every_ns', [50_000_000, None], ids=['flushes', 'batches'])
def test_fast_message_path_writes_the_bytes_of_mcaps_own_add_message(tmp_path, monkeypatch, chunk_size,
                                                                     flush_every_ns):
    """BagWriter appends message records to the open chunk itself (_FastMessages); the file
    must be the one mcap.Writer.add_message writes, chunk boundaries included, for
    write(), write_many() (whole batches when there is no flush_every_ns), time going
    backwards on a topic and flushes in between."""
    import vehicle_sim.recording.writer as writer_module

    def write(path):
        w = BagWriter(path, chunk_size=chunk_size, flush_every_ns=flush_every_ns)
        h1 = w.add_topic('/a', 'std_msgs/msg/Float64', topics.QOS_RECORDED)
        h2 = w.add_topic('/b', 'std_msgs/msg/Float64', topics.QOS_RECORDED)
        for k in range(300):
            w.write(h1, 10_000_000 + k * 2_000_000 - (5_000_000 if k % 7 == 0 else 0), _float64(0.01 * k))
            w.write_many([(h2, k * 2_000_000, _float64(k)), (h1, k * 2_000_000 + 1, _float64(-k))])
        w.write_many((h2 - k % 2, 700_000_000 - k * 1000, bytes(_float64(k)) * (k % 3 + 1)) for k in range(500))
        w.close()
        return (path / f'{path.name}_0.mcap').read_bytes(), (path / 'metadata.yaml').read_bytes()

    fast = write(tmp_path / 'fast' / 'bag')
    assert writer_module._FastMessages.for_writer is not None
    monkeypatch.setattr(writer_module._FastMessages, 'for_writer', classmethod(lambda cls, w, c: None))
    assert write(tmp_path / 'library' / 'bag') == fast


def _chunks(path):
    return [r for r in StreamReader(str(path), emit_chunks=True).records if type(r).__name__ == 'Chunk']


@pytest.mark.parametrize('chunk_size', [None, 700], ids=['default chunks', 'many chunks'])
def test_chunks_are_written_as_rosbag2s_presets_with_the_librarys_records(tmp_path, monkeypatch,
                                                                           chunk_size):
    """The chunks are what rosbag2's MCAP plugin writes (mcap_storage.cpp): by default (preset
    'none') uncompressed and without a chunk CRC (the summary keeps its CRC); zstd_fast each
    chunk's records at zstd -5, zstd_small at 19 in chunks of 4 MiB, no chunk CRC either. The
    writer that does it is the library's chunk logic with those calls changed: with the
    library's zstd level 3 and chunk CRCs it writes mcap.Writer's file byte for byte, flushes
    and many chunks included."""
    import zstandard
    from mcap.reader import make_reader
    import vehicle_sim.recording.writer as writer_module

    def sample(name, **kw):
        _write_sample(tmp_path / name / 'bag', n=300, chunk_size=chunk_size, flush_every_ns=70_000_000, **kw)
        return tmp_path / name / 'bag' / 'bag_0.mcap'

    plain = _chunks(sample('default'))
    assert len(plain) > 1 and {(c.compression, c.uncompressed_crc) for c in plain} == {('', 0)}
    assert all(len(c.data) == c.uncompressed_size for c in plain)
    with open(sample('none', storage_preset='none'), 'rb') as f:
        assert make_reader(f).get_summary() is not None
    assert (tmp_path / 'none/bag/bag_0.mcap').read_bytes() == (tmp_path / 'default/bag/bag_0.mcap').read_bytes()
    for preset, level in (('zstd_fast', -5), ('zstd_small', 19)):
        chunks = _chunks(sample(preset, storage_preset=preset))
        assert {(c.compression, c.uncompressed_crc) for c in chunks} == {('zstd', 0)}
        compressor = zstandard.ZstdCompressor(level=level)
        for c, records in zip(chunks, plain):      # the same records, chunked alike
            assert c.data == compressor.compress(records.data) != zstandard.compress(records.data)
    w = BagWriter(tmp_path / 'small' / 'bag', storage_preset='zstd_small')
    assert w._fast._chunk_size == 4 << 20               # where a chunk closes
    w.close()

    real = writer_module._mcap_writer
    monkeypatch.setattr(writer_module, '_mcap_writer', lambda f, size, comp, **kw: real(
        f, size, comp, zstd_level=3, chunk_crc=True))
    at_3 = sample('at_3', compression='zstd').read_bytes()
    monkeypatch.setattr(writer_module, '_mcap_writer', lambda f, size, comp, **kw: writer_module.McapWriter(
        f, chunk_size=size, compression=comp))
    assert sample('library', compression='zstd').read_bytes() == at_3


def test_an_unknown_storage_preset_is_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError, match="storage preset profile 'fastwrite': expected one of none, "
                                         "zstd_fast, zstd_small"):
        BagWriter(tmp_path / 'bag', storage_preset='fastwrite')


def test_process_writer_same_bytes_as_sync(tmp_path):
    # chunking follows message time (flush every 0.1 s of it), not the child's timing
    _write_sample(tmp_path / 's' / 'bag', flush_every_ns=100_000_000)
    w = _write_sample(tmp_path / 'a' / 'bag', cls=ProcessBagWriter, flush_period=0.1)
    assert w.dropped == 0 and w.written == 400 and w.error is None
    assert w.topic_counts() == {'/vehicle/cmd/steering': 200, '/vehicle/applied_inputs': 200}
    for name in ('bag_0.mcap', 'metadata.yaml'):
        assert (tmp_path / 'a/bag' / name).read_bytes() == (tmp_path / 's/bag' / name).read_bytes()


@pytest.mark.parametrize('preset, compression', [(None, ''), ('zstd_fast', 'zstd')])
def test_the_recorder_process_writes_its_storage_preset(tmp_path, preset, compression):
    """The node's recorder writes the chunks of its storage_preset_profile: by default as
    rosbag2 does, uncompressed without chunk CRCs; zstd_fast compressed; the same bytes as the
    writer in this process with that preset."""
    kw = {} if preset is None else {'storage_preset': preset}
    _write_sample(tmp_path / 's' / 'bag', flush_every_ns=100_000_000, **kw)
    _write_sample(tmp_path / 'a' / 'bag', cls=ProcessBagWriter, flush_period=0.1, **kw)
    chunks = _chunks(tmp_path / 'a' / 'bag' / 'bag_0.mcap')
    assert chunks and {(c.compression, c.uncompressed_crc) for c in chunks} == {(compression, 0)}
    assert (tmp_path / 'a/bag/bag_0.mcap').read_bytes() == (tmp_path / 's/bag/bag_0.mcap').read_bytes()


def test_process_writer_drops_instead_of_blocking(tmp_path):
    w = ProcessBagWriter(tmp_path / 'q', max_buffer=1000)
    h = w.add_topic('/x', 'std_msgs/msg/Float64')
    w.pump()
    data = _float64(1.0)                 # 12 bytes + 15 framing: the 38th message overflows
    t0 = time.perf_counter()
    results = [w.write(h, k, data) for k in range(1000)]
    assert time.perf_counter() - t0 < 0.5
    accepted = results.count(True)
    assert accepted == 1000 // (len(data) + 15) + 1 and w.dropped == 1000 - accepted
    assert w.pump() == 0 and w.write(h, 1000, data)      # room again once pumped
    w.close()
    assert w.written == accepted + 1 and w.error is None and is_complete(tmp_path / 'q/q_0.mcap')


@pytest.mark.parametrize('cls', [BagWriter, ProcessBagWriter])
def test_refuses_existing_nonempty_directory(tmp_path, cls):
    (tmp_path / 'x').mkdir()
    (tmp_path / 'x' / 'file').write_text('keep')
    with pytest.raises(FileExistsError):
        cls(tmp_path / 'x')


@pytest.mark.parametrize('cls', [BagWriter, ProcessBagWriter])
def test_unknown_type_is_a_clear_error(tmp_path, cls):
    w = cls(tmp_path / 'u')
    with pytest.raises(ValueError, match='unknown message type'):
        w.add_topic('/x', 'no_pkg/msg/Nothing')
    w.close()
    assert getattr(w, 'error', None) is None and is_complete(tmp_path / 'u/u_0.mcap')


KILL_SCRIPT = textwrap.dedent('''
    import sys, time
    sys.path.insert(0, {root!r})
    from rosbags.typesys import Stores, get_typestore
    from vehicle_sim.recording.process_writer import ProcessBagWriter
    ts = get_typestore(Stores.ROS2_JAZZY)
    w = ProcessBagWriter(sys.argv[1], flush_period=0.2)
    w.set_custom_data('vehicle_sim.vehicle', 'sedan_macpherson')
    h = w.add_topic('/vehicle/cmd/throttle', 'std_msgs/msg/Float64')
    print(w._proc.pid, flush=True)
    k = 0
    t_next = time.monotonic()
    while True:
        w.write(h, k * 2_000_000, ts.serialize_cdr(ts.types['std_msgs/msg/Float64'](data=float(k)),
                                                   'std_msgs/msg/Float64'))
        k += 1
        w.pump()
        if k % 100 == 0:
            print(k, flush=True)
        t_next += 0.002
        time.sleep(max(0.0, t_next - time.monotonic()))
''')


def _start_killable(bag):
    """The KILL_SCRIPT process (writes 500 Hz); returns (process, writer pid)."""
    proc = subprocess.Popen([sys.executable, '-c', KILL_SCRIPT.format(root=str(ROOT)), str(bag)],
                            stdout=subprocess.PIPE, text=True)
    return proc, int(proc.stdout.readline())


def _wait_written(proc, n):
    written = 0
    for line in proc.stdout:
        written = int(line)
        if written >= n:
            break
    return written


def _flushed_messages(mcap_file):
    """Messages readable from a (possibly unfinished) MCAP file."""
    n = 0
    try:
        with open(mcap_file, 'rb') as f:
            for rec in StreamReader(f).records:
                n += isinstance(rec, Message)
    except Exception:  # noqa: BLE001 -- the unfinished end
        pass
    return n


def _values(bag):
    with AnyReader([bag], default_typestore=TS) as reader:
        return [reader.deserialize(raw, c.msgtype).data for c, t, raw in reader.messages()]


def test_sigkill_of_the_recording_process_loses_nothing_pumped(tmp_path):
    bag = tmp_path / 'killed'
    proc, writer_pid = _start_killable(bag)
    try:
        written = _wait_written(proc, 700)           # ~1.4 s of 500 Hz messages
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 20.0               # the writer sees EOF and finishes the bag
    while time.monotonic() < deadline and not is_complete(bag / 'killed_0.mcap'):
        time.sleep(0.05)
    assert is_complete(bag / 'killed_0.mcap')
    values = _values(bag)
    assert len(values) >= written and values == [float(k) for k in range(len(values))]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == len(values)
    assert _exited(writer_pid)                       # and it is gone (or a zombie)


def _exited(pid, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] in 'ZX':
                return True
        except (OSError, IndexError):
            return True
        time.sleep(0.05)
    return False


def test_sigkill_of_both_leaves_readable_bag_and_repair_completes_it(tmp_path):
    bag = tmp_path / 'killed'
    proc, writer_pid = _start_killable(bag)
    try:
        written = _wait_written(proc, 700)
    finally:
        os.kill(writer_pid, signal.SIGKILL)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    mcap_file = bag / 'killed_0.mcap'
    assert not is_complete(mcap_file)
    # the mcap stream reader reads every flushed record, then hits the truncated end
    seen = []
    with open(mcap_file, 'rb') as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Message):
                    seen.append(rec.log_time)
        except Exception:
            pass
    assert len(seen) >= written - 0.3 * 500 - 100   # flush every 0.2 s: lost < ~0.5 s
    assert seen == sorted(seen)
    kept = repair(bag)
    assert kept == len(seen) and is_complete(mcap_file)
    values = _values(bag)
    assert values == [float(k) for k in range(len(values))]
    assert repair(bag) == kept          # a complete bag is left alone


def test_sigkill_of_both_marks_the_bag_incomplete_and_replay_and_play_name_repair(tmp_path, capsys):
    from vehicle_sim.cli import main as cli_main
    from vehicle_sim.recording.writer import STATUS_KEY, bag_status
    bag = tmp_path / 'killed'
    proc, writer_pid = _start_killable(bag)
    try:
        _wait_written(proc, 300)
        deadline = time.monotonic() + 20.0       # the writer has put the run setup on disk
        while time.monotonic() < deadline and 'vehicle_sim.vehicle' not in (bag / 'metadata.yaml').read_text():
            time.sleep(0.05)
        while time.monotonic() < deadline and not _flushed_messages(bag / 'killed_0.mcap'):
            time.sleep(0.05)                     # and a first chunk of messages
    finally:
        os.kill(writer_pid, signal.SIGKILL)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data'] == {STATUS_KEY: 'recording', 'vehicle_sim.vehicle': 'sedan_macpherson'}
    problem = ('incomplete bag: not closed: the MCAP file has no footer (the recorder was killed, or '
               f'the file is truncated or corrupt); repair it with: vehicle-sim repair {bag}')
    assert bag_status(bag) == problem.split(': ', 1)[1].split(';')[0]
    assert cli_main(['replay', str(bag), '--out', str(tmp_path / 'out'), '--plots', 'none']) == 2
    assert capsys.readouterr().err == f'vehicle-sim replay: error: {bag}: {problem}\n'
    assert cli_main(['play', str(bag)]) == 2
    assert capsys.readouterr().err == f'vehicle-sim play: error: {bag}: {problem}\n'
    assert cli_main(['repair', str(bag)]) == 0
    kept = int(capsys.readouterr().out.rsplit(': ', 1)[1].split()[0])
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert bag_status(bag) is None and meta['message_count'] == kept == len(_values(bag)) > 0
    assert meta['custom_data'] == {'vehicle_sim.vehicle': 'sedan_macpherson'}   # run setup kept


def test_type_hashes_match_the_installed_interfaces():
    """The RIHS01 hashes written into bags equal those of the installed ROS interfaces."""
    import json
    import re
    from vehicle_sim.recording.writer import message_definition
    types = {s.type_name for s in topics.OUTPUT_TOPICS}
    for conv in ('float64', 'float32', 'joy'):
        types |= {s.type_name for s in topics.command_topics(conv)}
    checked = 0
    for type_name in sorted(types):
        pkg, _, name = type_name.split('/')
        path = Path(sys.prefix) / 'share' / pkg / 'msg' / f'{name}.json'
        if not path.is_file():
            continue
        text = path.read_text()
        expected = re.search(r'"hash_string": "(RIHS01_[0-9a-f]+)"', text).group(1)
        assert message_definition(type_name)[1] == expected, type_name
        checked += 1
    if not checked:
        pytest.skip('no installed interface JSON files to compare with')


def test_metadata_text_is_the_python_emitters(tmp_path):
    """metadata.yaml and the QoS texts are written with libyaml's emitter where PyYAML has
    it; the text must be the pure-Python SafeDumper's (the bags of before, byte for byte)."""
    import yaml
    from vehicle_sim.recording.writer import _dump_yaml

    class Python(yaml.SafeDumper):
        def ignore_aliases(self, data):
            return True
    w = BagWriter(tmp_path / 'bag')
    w.add_topic('/vehicle/odom', 'nav_msgs/msg/Odometry', topics.QOS_RECORDED)
    w.set_custom_data('vehicle_sim.road', '{"kind": "bump", "note": "é 中文 it\'s: [x]"}')
    w.close()
    tricky = {'a': 'é ü 中文', 'b': 'x: y', 'c': 'line1\nline2', 'd': "it's", 'e': 'x' * 70000, 'f': '',
              'g': None, 'h': [1.5, 1e300, float('nan'), -0.0, 2 ** 64], 'i': '  lead', 'j': 'yes',
              'k': '0.002', 'm': {'n': [{'o': 1}]}, 'q': 'a\x00b', 'r': 'trailing ', 's': '#c',
              'v': '\u2028', 'w': 'x\r\ny', 'qos': topics.QOS_RECORDED,
              'metadata': yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())}
    for key, value in tricky.items():
        assert _dump_yaml({key: value}) == yaml.dump({key: value}, Dumper=Python, default_flow_style=False,
                                                     sort_keys=True, width=1 << 16), key


def test_metadata_and_its_record_text_from_one_representation_are_the_two_dumps(tmp_path):
    """close() represents metadata.yaml once and writes it and its rosbag2_bagfile_information
    (the MCAP rosbag2 metadata record) from that: the texts of the two dumps, also for keys
    and values that YAML quotes, folds or writes over several lines."""
    from vehicle_sim.recording.writer import _dump_yaml, _dump_yaml_and_value
    w = BagWriter(tmp_path / 'bag')
    w.add_topic('/vehicle/odom', 'nav_msgs/msg/Odometry', topics.QOS_RECORDED)
    for key, value in {'a': 'é ü 中文', 'b': 'x: y', 'c': 'line1\nline2', 'd': "it's", 'e': 'x' * 70000,
                       'f': '', 'i': '  lead', 'j': 'yes', 'k': '0.002', 'q': 'a\x00b', 'r': 'trailing ',
                       's': '#c', 'v': '\u2028', 'w': 'x\r\ny', 'y' * 200: 'long key', 'z': '[1, 2]',
                       'g': 'folded words ' * 6000}.items():
        w.set_custom_data(key, value)
    w.close()
    meta = w._metadata()
    info = meta['rosbag2_bagfile_information']
    assert _dump_yaml_and_value(meta, 'rosbag2_bagfile_information') == (_dump_yaml(meta), _dump_yaml(info))
    assert _dump_yaml_and_value({'other': 1, 'key': [info]}, 'key') == (
        _dump_yaml({'other': 1, 'key': [info]}), _dump_yaml([info]))
    assert (tmp_path / 'bag' / 'metadata.yaml').read_text(encoding='utf-8') == _dump_yaml(meta)
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        record, = make_reader(f).iter_metadata()
    assert record.metadata == {'serialized_metadata': _dump_yaml(info).strip()}


@pytest.mark.parametrize('how', ['messages', 'columns'])
@pytest.mark.parametrize('signum', ['SIGINT', 'SIGTERM'])
def test_a_signal_during_a_batch_is_handled_after_it_and_the_bag_tells_the_truth(tmp_path, monkeypatch,
                                                                                 signum, how):
    """Ctrl-C (or a SIGTERM handler) in the middle of a long batch: the handler runs once the
    batch is in, so the file, its counts and times agree and close() completes the bag."""
    import os
    import signal as signals
    import vehicle_sim.recording.writer as writer_module
    from vehicle_sim.recording.writer import bag_status, readable_counts
    import numpy as np
    sig = getattr(signals, signum)
    real = writer_module._FastMessages._add_records

    def interrupted(self, *args):                # the signal arrives inside the batch
        os.kill(os.getpid(), sig)
        return real(self, *args)
    monkeypatch.setattr(writer_module._FastMessages, '_add_records', interrupted)

    class Stop(Exception):
        pass

    def handler(n, frame):
        raise Stop
    previous = signals.signal(sig, handler)
    try:
        w = BagWriter(tmp_path / 'bag', chunk_size=4096)
        h = w.add_topic('/a', 'std_msgs/msg/Float64', topics.QOS_RECORDED)
        with pytest.raises(Stop):
            if how == 'columns':
                payloads = np.frombuffer(b''.join(_float64(k) for k in range(3000)), np.uint8).reshape(3000, -1)
                w.write_columns([(h, np.arange(3000), 1_000 + np.arange(3000), payloads)])
            else:
                w.write_many([(h, 1_000 + k, _float64(k)) for k in range(3000)])
        w.close()
    finally:
        signals.signal(sig, previous)
    assert bag_status(tmp_path / 'bag') is None
    assert w.topic_counts() == {'/a': 3000}
    assert readable_counts(tmp_path / 'bag' / 'bag_0.mcap', ['/a']) == ([3000], 1_000, 3_999)


def _column_parts(rng, handles):
    """Random columnar parts: several per channel, payload sizes from 4 to 3000 bytes, equal
    order keys within and across parts (ties: part order), an empty part, times that go
    backwards on a channel."""
    import numpy as np
    parts = []
    for j in range(9):
        n = 0 if j == 4 else int(rng.integers(1, 400))
        size = int(rng.choice([4, 12, 31, 308, 3000]))
        keys = np.sort(rng.integers(0, 600, n))
        t = 10_000_000 + keys * 2_000_000 - rng.integers(0, 3, n) * 1_000_000 * (j == 2)
        parts.append((handles[j % len(handles)], keys, t, rng.integers(0, 256, (n, size), dtype=np.uint8)))
    return parts


def _merged(parts):
    """The messages of parts in the order write_columns promises: by key, ties in part order."""
    messages = [(int(k), p, h, int(t), rows[i].tobytes())
                for p, (h, keys, times, rows) in enumerate(parts)
                for i, (k, t) in enumerate(zip(keys, times))]
    messages.sort(key=lambda m: (m[0], m[1]))
    return [(h, t, data) for _, _, h, t, data in messages]


@pytest.mark.parametrize('chunk_size', [1 << 20, 700], ids=['default chunks', 'many chunks'])
@pytest.mark.parametrize('flush_every_ns', [None, 50_000_000], ids=['batches', 'flushes'])
def test_columns_write_the_bytes_of_the_same_messages_one_by_one(tmp_path, monkeypatch, chunk_size,
                                                                 flush_every_ns):
    """write_columns (replay and run --out: records laid out from arrays) against write_many
    of the merged messages and against mcap's own add_message: the same file, chunk
    boundaries included, between buffered writes and plain ones, odd mixes of channels."""
    import vehicle_sim.recording.writer as writer_module
    columns = _write_column_sample(tmp_path / 'columns' / 'bag', True, chunk_size, flush_every_ns)
    assert columns == _write_column_sample(tmp_path / 'messages' / 'bag', False, chunk_size, flush_every_ns)
    monkeypatch.setattr(writer_module._FastMessages, 'for_writer', classmethod(lambda cls, w, c: None))
    assert _write_column_sample(tmp_path / 'library' / 'bag', True, chunk_size, flush_every_ns) == columns


def _write_column_sample(path, columns, chunk_size=1 << 20, flush_every_ns=None):
    """(.mcap bytes, metadata.yaml bytes) of a bag of _column_parts, written as columns or as
    the merged messages, between buffered and plain writes."""
    import numpy as np
    rng = np.random.default_rng(61)
    w = BagWriter(path, chunk_size=chunk_size, flush_every_ns=flush_every_ns)
    handles = [w.add_topic(f'/t{i}', 'std_msgs/msg/Float64', topics.QOS_RECORDED) for i in range(4)]
    put = w.buffered()
    for round_ in range(3):
        put(handles[0], round_, _float64(round_))            # pending when the columns come
        parts = _column_parts(rng, handles[1:] if round_ == 1 else handles)
        if columns:
            w.write_columns(parts)
        else:
            w.write_many(_merged(parts))
        w.write(handles[2], 5_000_000_000 + round_, _float64(-round_))
    w.write_columns([])
    w.close()
    return (path / f'{path.name}_0.mcap').read_bytes(), (path / 'metadata.yaml').read_bytes()


def test_columns_laid_out_uncompiled_are_the_compiled_bytes(tmp_path):
    """The record layout's one source also runs as Python (NUMBA_DISABLE_JIT=1: the
    payload copy a slice assignment instead of the compiled memcpy): the same file."""
    child = textwrap.dedent('''
        import sys
        sys.path[:0] = [{root!r}, {test!r}]
        import numba
        assert numba.config.DISABLE_JIT
        from pathlib import Path
        from test_recording import _write_column_sample
        _write_column_sample(Path(sys.argv[1]), True, 700)
    ''').format(root=str(ROOT), test=str(ROOT / 'test'))
    subprocess.run([sys.executable, '-c', child, str(tmp_path / 'python' / 'bag')], check=True,
                   env=dict(os.environ, NUMBA_DISABLE_JIT='1'))
    compiled = _write_column_sample(tmp_path / 'compiled' / 'bag', True, 700)
    bag = tmp_path / 'python' / 'bag'
    assert ((bag / 'bag_0.mcap').read_bytes(), (bag / 'metadata.yaml').read_bytes()) == compiled


def test_a_time_the_file_cannot_hold_is_refused_by_columns_and_the_bag_stays_complete(tmp_path):
    """A log time below 0 is refused as write_many() refuses it (struct.error at that
    message, the ones before it written); one beyond int64 cannot be a column
    (OverflowError, nothing written); what was written stays, counted, and close()
    completes the bag."""
    import struct
    import numpy as np
    from vehicle_sim.recording.writer import bag_status, readable_counts
    w = BagWriter(tmp_path / 'bag')
    h = w.add_topic('/a', 'std_msgs/msg/Float64', topics.QOS_RECORDED)
    w.write_columns([(h, np.arange(300), np.arange(300) * 10, np.zeros((300, 12), np.uint8))])
    with pytest.raises(struct.error):
        w.write(h, -1, _float64(0))
    with pytest.raises(struct.error):
        w.write_columns([(h, [0, 1], [5, -1], np.zeros((2, 12), np.uint8))])
    with pytest.raises(OverflowError):
        w.write_columns([(h, [0], [2 ** 63], np.zeros((1, 12), np.uint8))])
    w.close()
    assert bag_status(tmp_path / 'bag') is None
    assert readable_counts(tmp_path / 'bag' / 'bag_0.mcap', ['/a']) == ([301], 0, 2990)
    assert w.topic_counts() == {'/a': 301}


def test_qos_texts_are_dumped_once_per_distinct_list_and_are_the_dump(monkeypatch):
    """A channel's offered_qos_profiles text is cached per distinct QoS list: each list gets
    its own dump's text, also lists that compare equal but dump differently (True and 1,
    0.0 and -0.0), and a list dumped before is not dumped again."""
    import vehicle_sim.recording.writer as writer_module
    base = dict(topics.QOS_RECORDED)
    variants = [[base], [dict(base, depth=True)], [dict(base, depth=1)], [dict(base, depth=0.0)],
                [dict(base, depth=-0.0)], [dict(base, depth='1')], [base, base], []]
    expected = [writer_module._dump_yaml(q).strip() if q else '' for q in variants]
    assert len(set(expected)) == len(expected)
    monkeypatch.setattr(writer_module, '_QOS_TEXTS', {})
    dumps = []
    real = writer_module._dump_yaml
    monkeypatch.setattr(writer_module, '_dump_yaml', lambda data: dumps.append(1) or real(data))
    for _ in range(2):
        assert [writer_module._qos_text(q) for q in variants] == expected
    assert len(dumps) == len(variants) - 1          # the empty list is '' without a dump


def test_columns_refuse_payloads_that_are_not_one_uint8_row_per_message(tmp_path):
    """The compiled layout copies each row with a memcpy: rows fewer than the log times, or
    not uint8 (whose values a cast would change), are refused before anything is written."""
    import numpy as np
    w = BagWriter(tmp_path / 'bag')
    h = w.add_topic('/a', 'std_msgs/msg/Float64')
    for rows in (np.zeros((2, 12), np.uint8), np.zeros((3, 12)), np.zeros(36, np.uint8)):
        with pytest.raises(ValueError, match='one uint8 row per message'):
            w.write_columns([(h, np.arange(3), np.arange(3), rows)])
    w.write_columns([(h, np.arange(3), np.arange(3), np.zeros((3, 12), np.uint8))])
    w.close()
    assert w.message_count == 3
