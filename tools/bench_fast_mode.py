"""Real-time factor of run_mode 'fast' (issue 15): the node in-process, the real model, /clock
and every output at the default rates, no subscriber, 8 s of wall clock per configuration.
Run: tools/hermetic .venv/bin/python tools/bench_fast_mode.py   (with a subscriber process
reading every topic instead: vehicle-sim bench --live --param run_mode:=fast)"""
import shutil
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from vehicle_sim.node import VehicleSimNode


def measure(params, seconds=8.0):
    ctx = Context()
    rclpy.init(context=ctx)
    node = VehicleSimNode(context=ctx, autostart=False,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    try:
        t0 = time.perf_counter()
        node.start()
        time.sleep(seconds)
        sim, wall = node.sim_time_ns * 1e-9, time.perf_counter() - t0
        step = node.step_time_sum / max(1, node.step_time_n)
    finally:
        node.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return sim / wall, sim, wall, step


def main():
    bag = tempfile.mkdtemp(prefix='fast_mode_bench_')
    try:
        for params in ({'run_mode': 'fast'}, {'run_mode': 'fast', 'clock_rate': 100.0},
                       {'run_mode': 'fast', 'record': bag + '/bag'}):
            rtf, sim, wall, step = measure(params)
            print(f'{params}: real-time factor {rtf:.1f} ({sim:.1f} s simulated in {wall:.1f} s), '
                  f'model step mean {step * 1e6:.0f} us', flush=True)
    finally:
        shutil.rmtree(bag, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
