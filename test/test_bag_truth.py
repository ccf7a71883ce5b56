"""Every bag on disk tells the truth about itself (issue 17, defect 4): after a full disk the
bag is marked incomplete, its metadata.yaml and the writer's count are what the MCAP file
holds; `replay` and `play` refuse an incomplete bag in one line naming `vehicle-sim repair`,
which makes it complete and true (run setup kept)."""
import builtins
import errno
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from vehicle_sim import cli
from vehicle_sim.recording import writer as writer_mod
from vehicle_sim.recording.writer import (STATUS_KEY, BagWriteError, BagWriter, bag_status,
                                          readable_counts)
from vehicle_sim.replay import samples

REPO = Path(__file__).resolve().parent.parent
STORE = samples.jazzy()
TOPIC = '/vehicle/cmd/throttle'


def _payload(k):
    return STORE.serialize_cdr(STORE.types['std_msgs/msg/Float64'](data=float(k)), 'std_msgs/msg/Float64')


def _info(bag):
    return yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _stderr_line(capsys):
    err = capsys.readouterr().err
    assert err.endswith('\n') and err.count('\n') == 1, err
    return err[:-1]


def _rosbags_count(bag):
    with AnyReader([Path(bag)]) as reader:
        return sum(1 for _ in reader.messages())


class _FullDisk:
    """A file on a disk with ``capacity`` bytes free: a write that does not fit writes what
    fits, then fails with ENOSPC (as write(2) does on a full file system)."""

    def __init__(self, f, capacity):
        self._f, self._room = f, capacity

    def write(self, data):
        if len(data) > self._room:
            self._f.write(bytes(data[:self._room]))
            self._f.flush()
            self._room = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= len(data)
        return self._f.write(data)

    def __getattr__(self, name):            # tell, flush, close
        return getattr(self._f, name)


@pytest.fixture
def disk_of(monkeypatch):
    """disk_of(n): MCAP files the bag writer creates from now on get n bytes of disk."""
    def install(capacity):
        def fake_open(path, mode='r', *args, **kw):
            f = builtins.open(path, mode, *args, **kw)
            return _FullDisk(f, capacity) if str(path).endswith('.mcap') and 'x' in mode else f
        monkeypatch.setattr(writer_mod, 'open', fake_open, raising=False)
    return install


FAILED_LINE = (r'{bag}: incomplete bag: (write|flush|close) failed \(No space left on device\) '
               r'with (\d+) messages in the file; free space, then repair it with: '
               r'vehicle-sim repair {bag}')


def test_full_disk_bag_is_marked_incomplete_with_the_counts_the_file_holds(tmp_path, disk_of, capsys):
    bag = tmp_path / 'full'
    disk_of(40_000)
    w = BagWriter(bag, compression='none', chunk_size=4096, flush_every_ns=20_000_000)
    w.set_custom_data('vehicle_sim.vehicle', 'sedan_macpherson')
    h = w.add_topic(TOPIC, 'std_msgs/msg/Float64')
    with pytest.raises(BagWriteError) as err:
        for k in range(100_000):
            w.write(h, k * 2_000_000, _payload(k))
    w.close()                                         # releases the file, does not raise again
    match = re.fullmatch(FAILED_LINE.format(bag=re.escape(str(bag))), str(err.value))
    assert match, str(err.value)
    on_disk = int(match.group(2))
    counts, _, _ = readable_counts(bag / 'full_0.mcap', [TOPIC])
    info = _info(bag)
    assert 0 < on_disk == counts[0] == info['message_count'] == w.message_count < k
    assert info['custom_data'][STATUS_KEY] == (
        f'incomplete: {match.group(1)} failed (No space left on device) with {on_disk} messages in the file')
    assert bag_status(bag).startswith(f'{match.group(1)} failed (No space left on device)')

    rc = cli.main(['replay', str(bag), '--out', str(tmp_path / 'out'), '--plots', 'none'])
    assert rc == 2
    assert _stderr_line(capsys) == (
        f'vehicle-sim replay: error: {bag}: incomplete bag: {match.group(1)} failed (No space left on '
        f'device) with {on_disk} messages in the file; repair it with: vehicle-sim repair {bag}')

    assert cli.main(['repair', str(bag)]) == 0
    assert capsys.readouterr().out == (f'{bag}: repaired ({match.group(1)} failed (No space left on device) '
                                       f'with {on_disk} messages in the file): {on_disk} messages kept\n')
    info = _info(bag)
    assert bag_status(bag) is None and info['message_count'] == on_disk == _rosbags_count(bag)
    assert info['custom_data'] == {'vehicle_sim.vehicle': 'sedan_macpherson'}   # run setup kept


def test_run_on_a_full_disk_is_one_line_exit_2_and_the_bag_is_marked(tmp_path, disk_of, capsys):
    bag = tmp_path / 'bump'
    disk_of(300_000)
    rc = cli.main(['run', 'bump', '--decimate', '1', '--out', str(bag)])
    assert rc == 2
    line = _stderr_line(capsys)
    match = re.fullmatch('vehicle-sim run: error: ' + FAILED_LINE.format(bag=re.escape(str(bag))), line)
    assert match, line
    assert bag_status(bag) is not None
    assert _info(bag)['message_count'] == int(match.group(2)) == \
        sum(readable_counts(bag / 'bump_0.mcap', list(_topics(bag)))[0])


def _topics(bag):
    return [t['topic_metadata']['name'] for t in _info(bag)['topics_with_message_count']]


def test_a_complete_bag_is_left_as_it_is_by_repair(tmp_path, capsys):
    bag = tmp_path / 'ok'
    with BagWriter(bag) as w:
        h = w.add_topic(TOPIC, 'std_msgs/msg/Float64')
        for k in range(10):
            w.write(h, k, _payload(k))
    before = (bag / 'ok_0.mcap').read_bytes()
    assert STATUS_KEY not in (_info(bag)['custom_data'] or {})
    assert cli.main(['repair', str(bag)]) == 0
    assert capsys.readouterr().out == f'{bag}: complete (10 messages), left as it was\n'
    assert (bag / 'ok_0.mcap').read_bytes() == before


def test_repair_of_something_that_is_not_a_bag_is_one_line(tmp_path, capsys):
    (tmp_path / 'empty').mkdir()
    assert cli.main(['repair', str(tmp_path / 'empty'), str(tmp_path / 'nothing')]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f'vehicle-sim repair: error: {tmp_path / "empty"}: no .mcap file in {tmp_path / "empty"}',
        f'vehicle-sim repair: error: {tmp_path / "nothing"}: no such file or directory']


# -- a real full disk: the node's recorder process in a 256 KiB tmpfs ------------------------
RECORDER = textwrap.dedent('''
    import json, os, sys
    sys.path.insert(0, {root!r})
    from rosbags.typesys import Stores, get_typestore
    from vehicle_sim.recording.process_writer import ProcessBagWriter
    ts = get_typestore(Stores.ROS2_JAZZY)
    arr = ts.types['std_msgs/msg/Float64MultiArray']
    layout = ts.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
    import numpy as np
    rng = np.random.default_rng(0)          # incompressible payloads fill the disk
    w = ProcessBagWriter(sys.argv[1], flush_period=0.05)
    w.set_custom_data('vehicle_sim.vehicle', 'sedan_macpherson')
    h = w.add_topic('/vehicle/applied_inputs', 'std_msgs/msg/Float64MultiArray')
    for k in range(4000):                   # ~1.6 MB: more than the disk holds
        w.write(h, k * 2_000_000, ts.serialize_cdr(arr(layout=layout, data=rng.random(50)),
                                                   'std_msgs/msg/Float64MultiArray'))
        while w.pump():
            pass
    w.close()
    print(json.dumps(w.stats()))
''')


def _in_small_disk(tmp_path, size, *cmd):
    """Run cmd with tmp_path/disk a tmpfs of ``size`` (private mount namespace), then copy what
    it left to tmp_path/copy. Skips where no mount namespace can be made (not root)."""
    if shutil.which('unshare') is None:
        pytest.skip('no unshare')
    disk, copy = tmp_path / 'disk', tmp_path / 'copy'
    disk.mkdir()
    script = (f'mount -t tmpfs -o size={size} tmpfs "$0" || exit 77; "$@"; rc=$?; '
              f'cp -a "$0/." "{copy}"; exit $rc')
    proc = subprocess.run(['unshare', '-m', 'sh', '-c', script, str(disk), *cmd],
                          capture_output=True, text=True, timeout=120)
    if proc.returncode == 77 or 'unshare failed' in proc.stderr or 'Operation not permitted' in proc.stderr:
        pytest.skip(f'cannot mount a tmpfs here: {proc.stderr.strip()}')
    return proc, disk, copy


def test_recorder_on_a_full_tmpfs_reports_what_the_file_holds(tmp_path, capsys):
    copy_dir = tmp_path / 'copy'
    copy_dir.mkdir()
    proc, disk, copy = _in_small_disk(tmp_path, '256k', sys.executable, '-c',
                                      RECORDER.format(root=str(REPO)), str(tmp_path / 'disk' / 'rec'))
    assert proc.returncode == 0, proc.stderr
    stats = json.loads(proc.stdout.splitlines()[-1])
    bag = copy / 'rec'
    inner = disk / 'rec'
    match = re.fullmatch(FAILED_LINE.format(bag=re.escape(str(inner))), stats['error'])
    assert match, stats['error']
    counts, _, _ = readable_counts(bag / 'rec_0.mcap', ['/vehicle/applied_inputs'])
    assert 0 < stats['written'] == counts[0] < 4000           # the exit line's count is the file's
    assert stats['dropped'] == 4000 - stats['written']
    info = _info(bag)                 # rewritten in place: no room for a temporary file
    assert info['message_count'] == stats['written']
    assert info['custom_data'][STATUS_KEY] == (f'incomplete: {match.group(1)} failed (No space left '
                                               f'on device) with {stats["written"]} messages in the file')
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'rec_0.mcap']
    assert bag_status(bag) is not None                        # marked incomplete
    assert cli.main(['repair', str(bag)]) == 0
    capsys.readouterr()
    assert bag_status(bag) is None and _rosbags_count(bag) == stats['written'] == _info(bag)['message_count']
    assert _info(bag)['custom_data'] == {'vehicle_sim.vehicle': 'sedan_macpherson'}
