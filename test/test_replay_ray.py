"""`vehicle-sim replay --backend ray`: on a local Ray instance (2 CPUs, loopback, no dashboard,
no usage stats) a batch gives the bytes and the report of `--backend local`, and a worker
killed in the middle of the batch still yields the full report (the bag is retried).

Costs ~15-30 s on a loaded 2-core machine (Ray start-up dominates); skipped without ray."""
import json
import os
import shutil
from pathlib import Path

import pytest

ray = pytest.importorskip('ray', reason="ray is not installed (extra `cluster`: pip install -e '.[cluster]')")

from vehicle_sim.cli import main as cli_main  # noqa: E402
from vehicle_sim.replay import samples  # noqa: E402

HERE = Path(__file__).resolve().parent
FAKE = f'{HERE / "replay_fake_model.py"}:make_model'
KILLER = f'{HERE / "replay_killer_model.py"}:make_model'
VOLATILE = ('wall_time_s', 'sim_seconds_per_wall_second')


@pytest.fixture(scope='module')
def local_ray(tmp_path_factory):
    """The Ray instance, and the marker file of replay_killer_model (present: disarmed; the
    workers inherit the environment of ray.init)."""
    marker = tmp_path_factory.mktemp('kill') / 'killed'
    marker.write_text('disarmed')
    saved = {k: os.environ.get(k) for k in ('RAY_USAGE_STATS_ENABLED', 'VEHICLE_SIM_TEST_KILL_MARKER')}
    os.environ.update(RAY_USAGE_STATS_ENABLED='0', VEHICLE_SIM_TEST_KILL_MARKER=str(marker))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             _node_ip_address='127.0.0.1')
    yield marker
    ray.shutdown()
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    from vehicle_sim.node import load_factory
    root = tmp_path_factory.mktemp('bags')
    inputs = samples.step_inputs_from_functions(
        1.0, 0.002, steering=lambda t: 1.0 if t >= 0.3 else 0.0, throttle=lambda t: 0.4)
    samples.record_run(root / 'a', load_factory(FAKE)(), inputs, step=0.002)
    shutil.copytree(root / 'a', root / 'b')
    shutil.copytree(root / 'a', root / 'c')
    return [root / 'a', root / 'b', root / 'c']


def _replay(bags, out, *extra, factory=FAKE):
    rc = cli_main(['replay', *map(str, bags), '--out', str(out), '--plots', 'none',
                   '--model-factory', factory, *extra])
    report = json.loads((out / 'report.json').read_text().replace(str(out), 'OUT'))
    for entry in report['bags']:
        for key in VOLATILE:
            entry.pop(key, None)
    files = {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob('*.mcap'))}
    return rc, report, files


def test_ray_backend_gives_the_bytes_and_the_report_of_the_local_backend(local_ray, bags, tmp_path):
    rc_local, local, local_files = _replay(bags[:2], tmp_path / 'x' / 'out')
    rc_ray, remote, remote_files = _replay(bags[:2], tmp_path / 'y' / 'out', '--backend', 'ray')
    assert rc_local == rc_ray == 0
    assert remote_files == local_files and len(local_files) == 2
    assert [b['input'] for b in remote['bags']] == [str(b) for b in bags[:2]]     # input order
    assert remote == local


def test_a_worker_killed_mid_batch_still_yields_the_full_report(local_ray, bags, tmp_path):
    """A worker is SIGKILLed while it builds the model of a bag: the actor restarts, the bag
    runs again, and the report is the one of an undisturbed local run."""
    marker = local_ray
    _, local, local_files = _replay(bags, tmp_path / 'x' / 'out')
    marker.unlink()                         # armed: the next model built kills its process
    rc, remote, remote_files = _replay(bags, tmp_path / 'y' / 'out', '--backend', 'ray',
                                       factory=KILLER)
    assert marker.exists(), 'no worker was killed: the test did not test anything'
    assert rc == 0 and [b['status'] for b in remote['bags']] == ['pass'] * 3
    assert remote_files == local_files
    assert remote == local
