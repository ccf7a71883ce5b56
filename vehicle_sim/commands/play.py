"""`vehicle-sim play BAG`: publish a bag live with its recorded timing (rclpy; see docs/REPLAY.md).

Exit code 0 when the bag was played (also when stopped with Ctrl-C / SIGTERM), 2 when it
could not be (bad bag, unknown topic, no ROS 2).
"""
import sys


def add_arguments(parser):
    parser.add_argument('bag', metavar='BAG', help='rosbag2 directory, .mcap, .db3, or ROS 1 .bag')
    parser.add_argument('--rate', type=float, default=1.0, metavar='R',
                        help='playback speed factor (default: 1.0 = recorded timing)')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock (rosgraph_msgs/Clock) with the bag time')
    parser.add_argument('--clock-hz', type=float, default=100.0, metavar='HZ',
                        help='/clock publish rate, wall clock (default: %(default)s)')
    parser.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                        help='play only these topics (default: all)')
    parser.add_argument('--loop', action='store_true', help='play again from the start until stopped')
    parser.add_argument('--wait', type=float, default=1.0, metavar='S',
                        help='wait up to S s for every topic to have a subscriber before '
                             'starting (default: %(default)s)')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S s of the bag')


def main(args):
    from vehicle_sim.replay.errors import BagError, one_line

    def log(text):
        print(text, file=sys.stderr, flush=True)
    from vehicle_sim import discovery
    try:
        from vehicle_sim.replay.player import PlayOptions, describe, play
        options = PlayOptions(rate=args.rate, clock=args.clock, clock_hz=args.clock_hz,
                              topics=tuple(args.topics), loop=args.loop, wait=args.wait,
                              start_offset=args.start_offset)
        stats = play(args.bag, options, log=log)
    except ImportError as err:
        log(f'vehicle-sim play: error: ROS 2 (rclpy) is not available: {one_line(err)}')
        return 2
    except (BagError, ValueError) as err:
        log(f'vehicle-sim play: error: {one_line(err)}')
        return 2
    except Exception as err:  # noqa: BLE001 -- SROS2 requested but impossible: one line
        if not discovery.security_failure(err):
            raise
        log(f'vehicle-sim play: error: {discovery.security_failure(err)}')
        return 2
    log(describe(stats))
    return 0
