#!/usr/bin/env python3
"""Regenerate the sample bags in bags/ (deterministic: same code, same bytes).

    .venv/bin/python tools/make_sample_bags.py [--out bags] [--only NAME ...]

Bags (docs/REPLAY.md says how to replay each):
  ecu_commands      sqlite3. An "ECU" log: std_msgs/Float32 commands on the ECU's own topic
                    names (/ecu/steer_cmd normalized -1..1, /ecu/accel_pedal, /ecu/brake_pedal)
                    at 50 Hz, epoch log times, plus the plant response recorded when it was
                    validated (/vehicle/odom, imu, wheel_states, tire_states at 50 Hz) as the
                    reference. Run setup (initial speed) in metadata custom_data.
  step_steer        MCAP. `vehicle-sim run step-steer --decimate 5` (paper section 5, 80 km/h,
                    ramp to the angle for 4 m/s^2), outputs at 100 Hz.
  node_closed_loop  MCAP. The live node driven by the demo driver, recorded by the node
                    (commands as received, applied inputs every step, outputs as published at
                    50 Hz: the node's *_rate parameters, to keep the bag small).
                    Made by `--only node_closed_loop` under tools/hermetic (starts DDS; real
                    time, so not bit-reproducible, unlike the other two).
"""
import argparse
import math
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

ECU_T0_NS = 1_767_607_200_000_000_000      # 2026-01-05 10:00:00 UTC, the "bench" clock
ECU_PERIOD_NS = 20_000_000                  # 50 Hz
ECU_DURATION = 4.0                          # s
ECU_INITIAL_SPEED = 15.0                    # m/s
ECU_TOPICS = {'steering': '/ecu/steer_cmd', 'throttle': '/ecu/accel_pedal', 'brake': '/ecu/brake_pedal'}
REFERENCE_RATE_HZ = 50.0


def ecu_profile(t):
    """(normalized steering, throttle, brake) the ECU commands at time t (s)."""
    steer = 0.06 * math.sin(2.0 * math.pi * 0.5 * (t - 0.5)) if 0.5 <= t < 2.5 else 0.0
    throttle = 0.25 if t < 3.0 else 0.0
    brake = 0.3 if t >= 3.0 else 0.0
    return steer, throttle, brake


def make_ecu_commands(path):
    """Commands via rosbags (a foreign logger), reference = replay of those commands."""
    from msg_adapters.inputs import FLOAT_CHANNELS
    from vehicle_sim.recording.topics import STATE_KEYS, resolve
    from vehicle_sim.replay import samples
    from vehicle_sim.replay.pipeline import ReplayJob, replay_bag
    from vehicle_sim.model.jit import float_platform
    from vehicle_sim.replay.reader import open_bag

    store = samples.jazzy()
    f32 = store.types['std_msgs/msg/Float32']
    n = int(round(ECU_DURATION * 1e9 / ECU_PERIOD_NS))
    commands = []
    for i in range(n + 1):
        t = ECU_T0_NS + i * ECU_PERIOD_NS
        for ch, value in zip(FLOAT_CHANNELS, ecu_profile(i * ECU_PERIOD_NS / 1e9)):
            commands.append((ECU_TOPICS[ch], 'std_msgs/msg/Float32', t, f32(data=value)))
    custom = {'vehicle_sim.vehicle': 'sedan_macpherson', 'vehicle_sim.integrator': 'ab2',
              'vehicle_sim.step': '0.002', 'vehicle_sim.initial_speed': repr(ECU_INITIAL_SPEED),
              'vehicle_sim.initial_pose': '[0.0, 0.0, 0.0]', 'vehicle_sim.road': 'flat',
              'vehicle_sim.platform': float_platform()}
    scratch = path.parent / f'.{path.name}.tmp'
    if scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir(parents=True)
    cmd_bag = samples.write_bag(scratch / 'commands', commands, 'sqlite3', custom_data=custom)
    # the plant's response to these commands, written at 50 Hz as the validated reference
    entry = replay_bag(ReplayJob(
        input=str(cmd_bag), output=str(scratch / 'response'), label='ecu', report_dir=str(scratch),
        maps=dict(ECU_TOPICS), conventions={'steering': 'normalized'}, plots='none',
        rates=dict.fromkeys(STATE_KEYS, REFERENCE_RATE_HZ)))
    if entry['status'] == 'error':
        raise SystemExit(f'ecu_commands: {entry["error"]}')
    keep = tuple(resolve(key) for key in STATE_KEYS)
    with open_bag(scratch / 'response') as bag:
        data = bag.read(list(keep))
    reference = [(topic, data[topic].msgtype, t, msg) for topic in keep
                 for t, msg in zip(data[topic].log_ns.tolist(), data[topic].messages)]
    samples.write_bag(path, sorted(commands + reference, key=lambda m: m[2]), 'sqlite3', custom_data=custom)
    shutil.rmtree(scratch)


def make_step_steer(path):
    from vehicle_sim.cli import main as cli
    rc = cli(['run', 'step-steer', '--out', str(path), '--decimate', '5'])
    if rc != 0:
        raise SystemExit(f'step_steer: vehicle-sim run exited {rc}')


NODE_SAMPLE_RATE_HZ = 50.0   # node publish rates for the sample (default 100): keeps it ~1 MB


def make_node_closed_loop(path):
    """The demo (node subprocess + driver, real time) with the node's output rates at 50 Hz;
    run this under tools/hermetic."""
    import tempfile
    import vehicle_sim.demo as demo
    from vehicle_sim.recording.topics import STATE_KEYS
    node_process = demo.NodeProcess
    rates = {f'{key}_rate': NODE_SAMPLE_RATE_HZ
             for key in STATE_KEYS}
    demo.NodeProcess = lambda params, **kw: node_process(dict(params, **rates), **kw)
    try:
        with tempfile.TemporaryDirectory() as runs:
            rc = demo.main(['--runs-dir', runs])
            bags = sorted(Path(runs).glob('*/bag'))
            if rc != 0 or not bags:
                raise SystemExit(f'node_closed_loop: the demo failed (exit {rc})')
            shutil.copytree(bags[-1], path)
    finally:
        demo.NodeProcess = node_process


MAKERS = {'ecu_commands': make_ecu_commands, 'step_steer': make_step_steer,
          'node_closed_loop': make_node_closed_loop}
DEFAULT = ('ecu_commands', 'step_steer')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', type=Path, default=REPO / 'bags')
    parser.add_argument('--only', nargs='+', choices=sorted(MAKERS), default=list(DEFAULT))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.only:
        target = args.out / name
        if target.exists():
            shutil.rmtree(target)
        MAKERS[name](target)
        size = sum(p.stat().st_size for p in target.rglob('*') if p.is_file())
        print(f'{target}: {size / 1024:.0f} KiB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
