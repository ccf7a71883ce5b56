"""Publish a bag's messages live with their recorded timing (`vehicle-sim play`).

For machines where `ros2 bag play` is not installed: rclpy only. rosbag2 messages are
published as the recorded serialized (CDR) bytes with the recorded type, so nothing is
decoded or re-encoded; ROS 1 messages are decoded with the bag's own definitions and copied
field by field into the ROS 2 message of the same name. QoS: reliable, volatile, keep last 100
(a reliable writer matches reliable and best-effort readers, e.g. the node's command
subscriptions). With ``clock``, rosgraph_msgs/Clock is published on /clock at ``clock_hz``
and before every message, carrying the bag time being played (a recorded /clock topic is then
not replayed, so there is one clock).
"""
import math
import signal
import time
from dataclasses import dataclass

from .errors import BagError, one_line
from .reader import open_bag

NS = 1_000_000_000
CLOCK_TOPIC = '/clock'


@dataclass
class PlayOptions:
    rate: float = 1.0
    clock: bool = False
    clock_hz: float = 100.0
    topics: tuple = ()          # empty: all
    loop: bool = False
    wait: float = 1.0           # s to wait for subscribers before the first message
    start_offset: float = 0.0   # s of bag time to skip


@dataclass
class PlayStats:
    published: int = 0
    loops: int = 0
    clock_messages: int = 0
    skipped_topics: tuple = ()
    interrupted: bool = False


def _copy_into(src, dst_cls):
    """ROS 1 (rosbags dataclass) message -> rclpy message of the ROS 2 type, by field name.

    Fields the ROS 2 type lacks (e.g. Header.seq) are dropped; fields the ROS 1 message lacks
    keep their defaults.
    """
    from msg_adapters.outputs import message_class
    dst = dst_cls()
    for name, type_text in dst.get_fields_and_field_types().items():
        if not hasattr(src, name):
            continue
        value = getattr(src, name)
        current = getattr(dst, name)
        if hasattr(current, 'get_fields_and_field_types'):
            setattr(dst, name, _copy_into(value, type(current)))
        elif '/' in type_text:     # sequence<pkg/Type> or pkg/Type[N]: list of messages
            inner = type_text[len('sequence<'):] if type_text.startswith('sequence<') else type_text
            pkg, _, typ = inner.split(',')[0].rstrip('>').split('[')[0].partition('/')
            cls = message_class(f'{pkg}/msg/{typ}')
            setattr(dst, name, [_copy_into(v, cls) for v in value])
        elif hasattr(value, 'tolist'):
            setattr(dst, name, value.tolist())
        else:
            setattr(dst, name, value)
    return dst


class _Stop(Exception):
    pass


def play(path, options, log=print, context=None):
    """Play the bag at ``path``; returns PlayStats. Raises BagError for an unusable bag."""
    import rclpy
    from rclpy.context import Context
    from msg_adapters.outputs import message_class, serialize
    from vehicle_sim.recording.topics import QOS_CLOCK, qos_dict, qos_profile

    if not (options.rate > 0 and math.isfinite(options.rate)):
        raise ValueError(f'--rate must be > 0, got {options.rate}')
    stats = PlayStats()
    own_context = context is None
    with open_bag(path) as bag:
        wanted = [t for t in sorted(bag.topics) if not options.topics or t in options.topics]
        missing = [t for t in options.topics if t not in bag.topics]
        if missing:
            raise BagError(path, f'topic(s) not in the bag: {", ".join(missing)}')
        if options.clock:
            wanted = [t for t in wanted if t != CLOCK_TOPIC]
        classes, skipped = {}, []
        for topic in wanted:
            try:
                classes[topic] = message_class(bag.topics[topic])
            except Exception:
                skipped.append(f'{topic} ({bag.topics[topic]})')
        stats.skipped_topics = tuple(skipped)
        for item in skipped:
            log(f'skipping {item}: message type not available in this ROS 2 install')
        if not classes:
            raise BagError(path, 'no topic to play')
        if own_context:
            from vehicle_sim.discovery import apply_discovery_default
            log(apply_discovery_default())      # LOCALHOST unless asked, before rclpy.init
            context = Context()
            rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        node = rclpy.create_node('vehicle_sim_play', context=context)
        previous_sigterm = signal.getsignal(signal.SIGTERM)

        def on_sigterm(signum, frame):
            raise _Stop()
        try:
            signal.signal(signal.SIGTERM, on_sigterm)
        except ValueError:  # not the main thread
            previous_sigterm = None
        try:
            data_qos = qos_profile(qos_dict('reliable', 100))
            pubs = {t: node.create_publisher(cls, t, data_qos) for t, cls in classes.items()}
            clock_pub = clock_msg = None
            if options.clock:
                from rosgraph_msgs.msg import Clock
                clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, qos_profile(QOS_CLOCK))
                clock_msg = Clock()
            _wait_for_subscribers(list(pubs.values()), options.wait)
            log(f'playing {path}: {len(pubs)} topic(s), rate {options.rate:g}'
                + (', /clock' if clock_pub else '') + (', loop' if options.loop else ''))
            try:
                while True:
                    _play_once(bag, pubs, classes, clock_pub, clock_msg, options, stats,
                               serialize)
                    stats.loops += 1
                    if not options.loop:
                        break
            except (KeyboardInterrupt, _Stop):
                stats.interrupted = True
            # reliable delivery of the last messages before the participant goes away
            from rclpy.duration import Duration
            for pub in list(pubs.values()) + ([clock_pub] if clock_pub else []):
                pub.wait_for_all_acked(Duration(seconds=1.0))
        finally:
            if previous_sigterm is not None:
                signal.signal(signal.SIGTERM, previous_sigterm)
            node.destroy_node()
            if own_context and context.ok():
                rclpy.shutdown(context=context)
    return stats


def _wait_for_subscribers(publishers, timeout):
    deadline = time.monotonic() + max(0.0, timeout)
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in publishers):
            return True
        time.sleep(0.02)
    return False


def _play_once(bag, pubs, classes, clock_pub, clock_msg, options, stats, serialize,
               now_fn=time.monotonic, sleep=time.sleep):
    """Publish the bag's messages at their log times / rate on the wall clock (now_fn, sleep:
    injectable, test/test_play.py paces it on a fake clock)."""
    from msg_adapters.outputs import set_stamp
    rate = options.rate
    start_ns = bag.start_ns + int(options.start_offset * NS)
    messages = bag.iter_raw(set(pubs))            # opens the reader: before the clock starts
    wall0 = now_fn()
    clock_period = 1.0 / options.clock_hz if clock_pub is not None and options.clock_hz > 0 else None
    next_clock = wall0

    def publish_clock(bag_ns):
        set_stamp(clock_msg.clock, bag_ns)
        clock_pub.publish(clock_msg)
        stats.clock_messages += 1

    for topic, msgtype, log_ns, raw, is_ros1 in messages:
        if log_ns < start_ns:
            continue
        target = wall0 + (log_ns - start_ns) / NS / rate
        while True:
            now = now_fn()
            if clock_period is not None and now >= next_clock:
                # never ahead of the message being waited for: /clock stays monotonic
                publish_clock(min(log_ns, start_ns + int((now - wall0) * rate * NS)))
                next_clock += clock_period * max(1, math.ceil((now - next_clock) / clock_period))
            if now >= target:
                break
            wake = target if clock_period is None else min(target, next_clock)
            sleep(max(0.0, min(wake - now, 0.05)))
        if clock_period is not None:
            publish_clock(log_ns)
        if is_ros1:
            try:
                msg = _copy_into(bag.deserialize(raw, msgtype), classes[topic])
            except Exception as err:  # a ROS 1 layout that does not map onto the ROS 2 type
                raise BagError(bag.path, f'{topic}: cannot convert ROS 1 {msgtype} to ROS 2: '
                                         f'{one_line(err)}') from None
            pubs[topic].publish(msg)
        else:
            pubs[topic].publish(bytes(raw))
        stats.published += 1


def describe(stats):
    text = f'published {stats.published} message(s)'
    if stats.loops > 1:
        text += f' over {stats.loops} loops'
    if stats.clock_messages:
        text += f', {stats.clock_messages} /clock'
    if stats.interrupted:
        text += ' (interrupted)'
    return one_line(text)
