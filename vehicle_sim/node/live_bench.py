"""Live benchmark: the node in real time with every publisher and recording on.

`vehicle-sim bench --live` starts `vehicle_sim_node` as a subprocess (so its CPU time is its
own), drives it with a gentle command stream at 50 Hz, subscribes to every output topic, and
after `--duration` seconds stops it with SIGINT and reports: step period p50/p99/max error,
overruns, dropped steps, sim-vs-wall drift, ticks started > 0.2 ms late, node CPU share
(process CPU time / wall time over the measured window), the VM's CPU steal in that window
and delivered message rates. The node's own timing report (JSON and per-tick samples,
written at shutdown) supplies the period figures. `--param NAME:=VALUE` passes any node
parameter (e.g. `sched_slice:=0` to see what the short slice buys). Discovery stays on
localhost unless the caller set ROS_AUTOMATIC_DISCOVERY_RANGE.

Also home of NodeProcess, shared with vehicle_sim.demo.
"""
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

_PACKAGE_PARENT = str(Path(__file__).resolve().parents[2])   # holds vehicle_sim/


def ros_environment():
    """os.environ with localhost discovery unless the user chose otherwise (discovery.py)."""
    from vehicle_sim.discovery import apply_discovery_default
    env = dict(os.environ)
    apply_discovery_default(env)
    path = env.get('PYTHONPATH', '')
    if _PACKAGE_PARENT not in path.split(os.pathsep):
        env['PYTHONPATH'] = _PACKAGE_PARENT + (os.pathsep + path if path else '')
    return env


class NodeProcess:
    """vehicle_sim_node as a subprocess (python -m vehicle_sim.node) with parameters."""

    def __init__(self, params, log_path=None):
        args = [sys.executable, '-m', 'vehicle_sim.node', '--ros-args']
        for key, value in params.items():
            if isinstance(value, bool):
                value = 'true' if value else 'false'
            args += ['-p', f'{key}:={value}']
        self._log = open(log_path, 'w') if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(args, env=ros_environment(), stdout=self._log,
                                     stderr=subprocess.STDOUT if log_path else subprocess.DEVNULL)
        self.pid = self.proc.pid

    def cpu_time(self):
        """utime + stime of the node process, s (Linux /proc), or None."""
        try:
            fields = Path(f'/proc/{self.pid}/stat').read_text().rsplit(')', 1)[1].split()
            ticks = os.sysconf('SC_CLK_TCK')
            return (int(fields[11]) + int(fields[12])) / ticks
        except (OSError, ValueError, IndexError):
            return None

    def alive(self):
        return self.proc.poll() is None

    def stop(self, timeout=15.0):
        """SIGINT (clean shutdown: bag closed, report written); SIGKILL after timeout."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._log is not subprocess.DEVNULL:
            self._log.close()
        return self.proc.returncode


def spin_in_thread(executor):
    def loop():
        try:
            executor.spin()
        except Exception:  # noqa: BLE001 -- context shut down
            pass
    th = threading.Thread(target=loop, daemon=True)
    th.start()
    return th


def stop_spinning(context, executor, thread, node):
    """Shut the context down, then wait for the spin thread (a C++ executor thread still
    alive at interpreter exit aborts the process), then release the node."""
    import rclpy
    if context.ok():
        rclpy.shutdown(context=context)
    thread.join(5.0)
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()


def add_arguments(parser):
    parser.add_argument('--duration', type=float, default=60.0, help='measured run time, s (default 60)')
    parser.add_argument('--vehicle', default='sedan_macpherson', help='vehicle config name or path')
    parser.add_argument('--warmup', type=float, default=2.0,
                        help='seconds after the first odometry before measuring (default 2)')
    parser.add_argument('--out', default=None,
                        help='directory for the bag, node log and report (default: a temp dir)')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    parser.add_argument('--no-record', action='store_true',
                        help='run the node without recording (to see what recording costs)')
    parser.add_argument('--realtime-priority', type=int, default=-1,
                        help='SCHED_FIFO priority for the node\'s stepping thread (-1 = auto: 10 '
                             'where allowed; 0 = off)')
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='another node parameter, e.g. sched_slice:=0 (repeatable)')


def run(args):
    from vehicle_sim.discovery import apply_discovery_default
    apply_discovery_default()        # LOCALHOST unless asked, before rclpy.init
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from msg_adapters.inputs import FLOAT_CHANNELS
    from msg_adapters.outputs import message_class
    from vehicle_sim.recording import topics as tp

    extra = {}
    for item in args.param:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            print(f'bench: --param {item!r}: expected NAME:=VALUE', file=sys.stderr)
            return 2
        extra[name] = value
    out_dir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix='vehicle_sim_bench_'))
    out_dir.mkdir(parents=True, exist_ok=True)
    bag = out_dir / 'bag'
    report_path = out_dir / 'node_timing.json'
    params = {'vehicle': args.vehicle, 'record': '""' if args.no_record else str(bag),
              'publish_clock': True, 'timing_report': str(report_path), 'command_timeout': 1.0,
              'realtime_priority': args.realtime_priority}
    params.update(extra)
    node = NodeProcess(params, log_path=out_dir / 'node.log')
    context = Context()
    rclpy.init(context=context)
    client = Node('vehicle_sim_bench', namespace='/vehicle', context=context)
    counts = {}
    first = {}
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for spec in tp.OUTPUT_TOPICS:
        counts[spec.key] = 0

        def cb(msg, key=spec.key):
            counts[key] += 1
            first.setdefault(key, time.monotonic())
        client.create_subscription(message_class(spec.type_name), spec.name, cb,
                                   tp.qos_profile(spec.qos) if spec.key == 'clock' else qos)
    pubs = {n: client.create_publisher(Float64, f'cmd/{n}', qos) for n in FLOAT_CHANNELS}
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client)
    spin_thread = spin_in_thread(executor)
    result = {}
    try:
        t_wait = time.monotonic() + 60.0
        while 'odom' not in first and time.monotonic() < t_wait and node.alive():
            _drive(pubs, Float64, 0.0)
            time.sleep(0.02)
        if 'odom' not in first:
            print('bench: the node did not come up (see %s)' % (out_dir / 'node.log'), file=sys.stderr)
            return 1
        t_end_warm = time.monotonic() + args.warmup
        while time.monotonic() < t_end_warm:
            _drive(pubs, Float64, time.monotonic())
            time.sleep(0.02)
        c0, w0, n0, s0 = node.cpu_time(), time.monotonic(), dict(counts), _steal_time()
        t_end = w0 + args.duration
        while time.monotonic() < t_end and node.alive():
            _drive(pubs, Float64, time.monotonic())
            time.sleep(0.02)
        c1, w1, n1, s1 = node.cpu_time(), time.monotonic(), dict(counts), _steal_time()
        wall = w1 - w0
        result['duration_s'] = wall
        result['node_cpu_share'] = (c1 - c0) / wall if c0 is not None and c1 is not None else None
        result['rates_hz'] = {k: (n1[k] - n0[k]) / wall for k in counts}
        result['cpu_steal_s'] = s1 - s0 if s0 is not None and s1 is not None else None
    finally:
        rc = node.stop()
        stop_spinning(context, executor, spin_thread, client)
    result['node_exit_code'] = rc
    try:
        timing = json.loads(report_path.read_text())
    except (OSError, ValueError):
        timing = {}
    result['node'] = timing
    result['late_ticks'] = _late_ticks(report_path)
    result['bag'] = str(bag)
    if args.json:
        print(json.dumps(result, indent=1, sort_keys=True))
    else:
        print(format_report(result))
    return 0 if rc == 0 else 1


def _steal_time():
    """CPU time the hypervisor gave to others while this VM wanted it, s (Linux), or None."""
    try:
        fields = Path('/proc/stat').read_text().split('\n', 1)[0].split()
        return int(fields[8]) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None


def _late_ticks(report_path, threshold=0.0002):
    """(ticks, ticks started > threshold s late) from the node's per-tick samples."""
    import numpy as np
    try:
        with np.load(str(report_path.with_suffix('')) + '_ticks.npz') as ticks:
            late = ticks['late']
    except (OSError, KeyError, ValueError):
        return None
    return {'ticks': int(late.size), 'threshold_s': threshold, 'late': int((late > threshold).sum())}


def _drive(pubs, Float64, t):
    """Gentle weave at moderate speed: keeps every output moving, never times out."""
    pubs['steering'].publish(Float64(data=0.6 * math.sin(0.5 * t)))
    pubs['throttle'].publish(Float64(data=0.25))
    pubs['brake'].publish(Float64(data=0.0))


def format_report(r):
    t = r.get('node', {})
    ms = 1e3
    lines = [f"live bench: {r.get('duration_s', 0):.1f} s measured (node timing over its whole run, "
             f"{t.get('wall_running', 0):.1f} s)"]
    if t:
        lines += [
            f"  step period   p50 {t['period_p50'] * ms:.3f} ms  p99 {t['period_p99'] * ms:.3f} ms  "
            f"max {t['period_max'] * ms:.3f} ms (nominal {t['step_size'] * ms:g} ms)",
            f"  period error  p50 {t['period_error_p50'] * ms:.3f} ms  p99 {t['period_error_p99'] * ms:.3f} ms  "
            f"max {t['period_error_max'] * ms:.3f} ms",
            f"  model step    mean {t['step_time_mean'] * ms:.3f} ms  max {t['step_time_max'] * ms:.3f} ms",
            f"  overruns {t['overruns']} ticks, dropped steps {t['dropped_steps']} of {t['steps'] + t['dropped_steps']}",
            f"  drift sim - wall {t['drift'] * ms:+.1f} ms over {t['wall_running']:.1f} s",
        ]
        if 'real_time_factor' in t:
            lines.append(f"  real-time factor {t['real_time_factor']:.2f} (simulated / wall-clock time); "
                         f"timing: {t.get('timing_mechanism', 'n/a')}")
        lt = r.get('late_ticks')
        if lt and lt['ticks']:
            lines.append(f"  ticks started > {lt['threshold_s'] * ms:g} ms late: {lt['late']} of {lt['ticks']} "
                         f"({100.0 * lt['late'] / lt['ticks']:.2f} %)")
        rec = t.get('recording', {})
        if rec:
            lines.append(f"  recording {rec['written']} messages, {rec['dropped']} dropped, "
                         f"writer backlog max {rec['max_buffer_seen'] / 1024:.0f} KiB")
    share = r.get('node_cpu_share')
    lines.append(f"  node CPU share {share * 100:.0f} % of one core" if share is not None
                 else '  node CPU share n/a')
    if r.get('cpu_steal_s') is not None:
        lines.append(f"  CPU steal (whole VM, measured window) {r['cpu_steal_s']:.2f} s")
    rates = r.get('rates_hz', {})
    if rates:
        lines.append('  delivered rates: ' + ', '.join(f'{k} {v:.1f} Hz' for k, v in sorted(rates.items())))
    lines.append(f"  bag {r.get('bag')}")
    return '\n'.join(lines)


def main(argv=None):
    import argparse
    parser = argparse.ArgumentParser(prog='python -m vehicle_sim.node.live_bench', description=__doc__.split('\n')[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
