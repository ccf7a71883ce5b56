"""`python -m vehicle_sim.demo` (`make demo`): the node in real time, closed loop with a driver.

Starts vehicle_sim_node as a subprocess (recording to runs/<timestamp>/bag) and a built-in
driver node: a PI speed controller takes the car to 60 km/h, then a pure-pursuit path
follower drives an ISO 3888-2-like double lane change (entry 12 m, 13.5 m transition,
side lane 11 m, 12.5 m transition, exit 12 m; lateral offset 3.5 m), then the car brakes to
a stop. After ~25 s it stops the node (SIGINT: the bag is closed cleanly) and prints
distance, peak lateral acceleration, real-time statistics and the bag path.
Discovery stays on localhost unless ROS_AUTOMATIC_DISCOVERY_RANGE is already set.
"""
import argparse
import json
import math
import sys
import time
from pathlib import Path

from vehicle_sim.node.live_bench import NodeProcess, spin_in_thread, stop_spinning

TARGET_SPEED = 60.0 / 3.6       # m/s
WHEELBASE = 2.7                 # m, for pure pursuit (the follower is a driver model, not the plant)
STEERING_RATIO = 16.0           # steering-wheel angle / road-wheel angle assumed by the driver
LANE_OFFSET = 3.5               # m, centre-line shift of the ISO 3888-2 side lane
# ISO 3888-2 section lengths, m: entry, transition, side lane, transition, exit
SECTIONS = (12.0, 13.5, 11.0, 12.5, 12.0)


def lane_change_y(s):
    """Reference lateral position (m) at distance s (m) from the course entry: straight
    lanes joined by half-cosine transitions (smooth curvature for a path follower)."""
    a, b, c, d, e = SECTIONS
    if s <= a:
        return 0.0
    if s <= a + b:
        return LANE_OFFSET * 0.5 * (1.0 - math.cos(math.pi * (s - a) / b))
    if s <= a + b + c:
        return LANE_OFFSET
    if s <= a + b + c + d:
        return LANE_OFFSET * 0.5 * (1.0 + math.cos(math.pi * (s - a - b - c) / d))
    return 0.0


class Driver:
    """Speed PI + pure pursuit. Phases: accelerate -> lane change -> brake -> stopped."""

    def __init__(self, node_steering_lock=8.0):
        self.phase = 'accelerate'
        self.integral = 0.0
        self.course_x0 = None
        self.lock = node_steering_lock
        self.stable_since = None

    def command(self, t, x, y, yaw, v):
        """(steering_wheel_angle rad, throttle, brake) for the current state."""
        if self.phase == 'accelerate':
            if abs(v - TARGET_SPEED) < 0.5:
                self.stable_since = self.stable_since or t
                if t - self.stable_since > 0.5:
                    self.phase = 'lane_change'
                    self.course_x0 = x + 5.0
            else:
                self.stable_since = None
        if self.phase == 'lane_change' and x > self.course_x0 + sum(SECTIONS):
            self.phase = 'brake'
        if self.phase == 'brake':
            return self._steer(x, y, yaw, v), 0.0, 0.8 if v > 0.3 else 0.3
        throttle, brake = self._speed(v)
        return self._steer(x, y, yaw, v), throttle, brake

    def _speed(self, v, dt=0.02):
        err = TARGET_SPEED - v
        self.integral = min(10.0, max(-10.0, self.integral + err * dt))
        u = 0.15 * err + 0.05 * self.integral + 0.2       # feed-forward for drag at 60 km/h
        return (min(1.0, max(0.0, u)), min(1.0, max(0.0, -u)) if u < -0.05 else 0.0)

    def _ref_y(self, x_world):
        if self.course_x0 is None or self.phase != 'lane_change':
            return 0.0
        return lane_change_y(x_world - self.course_x0)

    def _steer(self, x, y, yaw, v):
        lookahead = max(6.0, 0.7 * v)       # ~12 m at 60 km/h: tracks the 12-13.5 m transitions
        gx = x + lookahead
        gy = self._ref_y(gx)
        dx, dy = gx - x, gy - y
        alpha = math.atan2(dy, dx) - yaw
        delta = math.atan2(2.0 * WHEELBASE * math.sin(alpha), math.hypot(dx, dy))
        return max(-self.lock, min(self.lock, delta * STEERING_RATIO))


def add_arguments(parser):
    parser.add_argument('--duration', type=float, default=25.0, help='run time after the node is up, s')
    parser.add_argument('--vehicle', default='sedan_macpherson')
    parser.add_argument('--runs-dir', default='runs', help='parent of runs/<timestamp>/ (default ./runs)')
    parser.add_argument('--realtime-priority', type=int, default=-1,
                        help="SCHED_FIFO priority for the node's stepping thread (-1 = auto: 10 where "
                             "allowed; 0 = off)")


def run(args):
    from vehicle_sim.discovery import apply_discovery_default
    apply_discovery_default()        # LOCALHOST unless asked, before rclpy.init
    import rclpy
    from msg_adapters.inputs import FLOAT_CHANNELS
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    run_dir = Path(args.runs_dir) / time.strftime('%Y%m%d-%H%M%S', time.gmtime())
    run_dir.mkdir(parents=True, exist_ok=False)
    bag = run_dir / 'bag'
    report = run_dir / 'node_timing.json'
    print(f'demo: starting vehicle_sim_node ({args.vehicle}), recording to {bag}', flush=True)
    node = NodeProcess({'vehicle': args.vehicle, 'record': str(bag), 'timing_report': str(report),
                        'command_timeout': 1.0, 'realtime_priority': args.realtime_priority},
                       log_path=run_dir / 'node.log')
    context = Context()
    rclpy.init(context=context)
    client = Node('demo_driver', namespace='/vehicle', context=context)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    state = {'odom': None, 'peak_ay': 0.0, 'distance': 0.0, 'last_xy': None, 'max_y': 0.0}

    def on_odom(msg):
        state['odom'] = msg
        p = msg.pose.pose.position
        if state['last_xy'] is not None:
            state['distance'] += math.hypot(p.x - state['last_xy'][0], p.y - state['last_xy'][1])
        state['last_xy'] = (p.x, p.y)
        state['max_y'] = max(state['max_y'], p.y)

    def on_imu(msg):
        state['peak_ay'] = max(state['peak_ay'], abs(msg.linear_acceleration.y))

    client.create_subscription(Odometry, 'odom', on_odom, qos)
    client.create_subscription(Imu, 'imu', on_imu, qos)
    pubs = {n: client.create_publisher(Float64, f'cmd/{n}', qos) for n in FLOAT_CHANNELS}
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client)
    spin_thread = spin_in_thread(executor)
    driver = Driver()
    rc = 1
    try:
        deadline = time.monotonic() + 60.0
        while state['odom'] is None and time.monotonic() < deadline and node.alive():
            time.sleep(0.05)
        if state['odom'] is None:
            print(f'demo: the node did not come up; see {run_dir / "node.log"}', file=sys.stderr)
            return 1
        t0 = time.monotonic()
        last_phase = None
        while time.monotonic() - t0 < args.duration and node.alive():
            msg = state['odom']
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
            v = msg.twist.twist.linear.x
            sw, thr, brk = driver.command(time.monotonic() - t0, p.x, p.y, yaw, v)
            pubs['steering'].publish(Float64(data=sw))
            pubs['throttle'].publish(Float64(data=thr))
            pubs['brake'].publish(Float64(data=brk))
            if driver.phase != last_phase:
                print(f'demo: t={time.monotonic() - t0:5.1f} s  {driver.phase:<12} v={v * 3.6:5.1f} km/h  '
                      f'x={p.x:6.1f} m', flush=True)
                last_phase = driver.phase
            time.sleep(0.02)
        rc = 0
    finally:
        node_rc = node.stop()
        stop_spinning(context, executor, spin_thread, client)
    try:
        timing = json.loads(report.read_text())
    except (OSError, ValueError):
        timing = {}
    print(f"demo: distance {state['distance']:.1f} m, peak lateral acceleration "
          f"{state['peak_ay']:.2f} m/s^2 ({state['peak_ay'] / 9.81:.2f} g), max lateral offset "
          f"{state['max_y']:.2f} m (side lane {LANE_OFFSET} m), final phase {driver.phase}")
    if timing:
        ms = 1e3
        print(f"demo: real time: step period p50 {timing['period_p50'] * ms:.3f} ms, p99 "
              f"{timing['period_p99'] * ms:.3f} ms, overruns {timing['overruns']}, dropped steps "
              f"{timing['dropped_steps']}, model step mean {timing['step_time_mean'] * ms:.2f} ms, "
              f"drift {timing['drift'] * ms:+.0f} ms")
    print(f'demo: bag {bag}')
    return rc if node_rc == 0 else 1


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m vehicle_sim.demo', description=__doc__.split('\n')[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
