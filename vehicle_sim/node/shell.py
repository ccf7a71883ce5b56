"""vehicle_sim_node: the rclpy shell around the Plant (SPEC section 4; docs/NODE.md).

Subscriptions -> msg_adapters -> vehicle_sim.plant.Plant (the model, the output schedule,
the outputs' canonical CDR); vehicle_sim.stepper.Stepper drives it; the node publishes and
records what the plant says is due, serves the services and writes /diagnostics.
Parameters: vehicle_sim.node.params (one table: declarations, Settings, docs).

Threads and processes:
- the stepping thread: the only thread with per-tick Python work. One model step per
  `step_size` of wall clock on absolute deadlines (scheduling.py), bounded catch-up; at each
  tick it takes the waiting command messages (raw, so the bytes are recorded as received)
  straight from the subscriptions, steps, publishes what is due and hands the recording to
  the writer process; once a second, in the slack before the next deadline, it publishes
  /diagnostics and runs the garbage collector;
- the rclpy executor (main thread): services and parameter callbacks only (the command
  subscriptions sit in a callback group the executor never waits on, so it stays asleep);
- the bag writer process (recording.process_writer), so the stepping never waits on disk
  and never competes for the GIL with the bag encoding.
Why: measured with `vehicle-sim bench --live` (docs/NODE.md, Timing): every other Python
thread that wakes while the stepping thread sleeps can hold the GIL when a deadline comes;
with the commands in the executor and a writer thread ~7-9 % of ticks started > 0.2 ms late.
An rclpy wall timer was worse still (p99 0.28-0.39 ms with no load, lost ticks).

Simulation time = total steps * step_size, exactly (integer nanoseconds). It never runs
backwards: ~/reset returns the vehicle to its initial state but stamps keep increasing.
"""
import gc
import json
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_srvs.srv import SetBool, Trigger

from msg_adapters import outputs as mo
from msg_adapters.encode import OutputEncoder
from msg_adapters.inputs import CommandInputs, JoyMapping
from vehicle_sim import discovery, sensors
from vehicle_sim.plant import APPLIED_LOG, PUBLISHED_APPLIED, Plant, live_streams, rate_period
from vehicle_sim.recording import topics as tp
from vehicle_sim.stepper import LockstepClock, ScaledClock, Stepper, VirtualClock, WallClock
from vehicle_sim.vehicle_geometry import motion_options

from . import params, scheduling
from .factory import default_model_factory, load_factory
from .graph_check import CommandTypeCheck
from .services import CoalescedReset, service_qos

NODE_NAME = 'vehicle_sim'
DEFAULT_NAMESPACE = '/vehicle'
_NS = 1_000_000_000


class PolledCallbackGroup(CallbackGroup):
    """Entities no executor waits on or runs: the stepping thread takes their messages."""

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


class VehicleSimNode(Node):
    """Node `vehicle_sim` (default namespace /vehicle). See docs/NODE.md."""

    def __init__(self, model_factory=None, autostart=True, clock=None, **node_kwargs):
        node_kwargs.setdefault('namespace', DEFAULT_NAMESPACE)
        super().__init__(NODE_NAME, **node_kwargs)
        s = self.settings = params.declare(self)
        self.step_size = s.step_size
        self.step_ns = int(round(self.step_size * _NS))
        self.step_rate = _NS / self.step_ns
        factory = model_factory or (load_factory(s.model_factory) if s.model_factory
                                    else default_model_factory)
        self.model, steering_lock = factory(s.vehicle, s.integrator, self.step_size, s.road,
                                            s.initial_speed, (s.initial_x, s.initial_y, s.initial_yaw),
                                            **({'tire_model': s.tire_model} if s.tire_model else {}))
        self.inputs = CommandInputs(
            convention=s.input_convention, steering_lock=steering_lock,
            out_of_range=s.out_of_range, max_rate=s.max_command_rate, safe_brake=s.timeout_brake,
            joy=JoyMapping(steering_axis=s.joy_steering_axis, throttle_axis=s.joy_throttle_axis,
                           brake_axis=s.joy_brake_axis, steering_range=s.joy_steering_range,
                           throttle_range=s.joy_throttle_range, brake_range=s.joy_brake_range,
                           deadband=s.joy_deadband, deadman_button=s.joy_deadman_button),
            **motion_options(s.input_convention, s.vehicle, self.step_size))
        self.frames = {'odom_frame': s.odom_frame, 'base_frame': s.base_frame,
                       'imu_frame': s.imu_frame}
        # time_origin 'wall': simulation time starts at the wall-clock time of start-up, so tools
        # that do not use /clock see plausible stamps; every stamp (outputs, /tf, /clock, bag log
        # times) is origin + steps x step_size, exactly (integer ns)
        self.time_origin_ns = time.time_ns() if s.time_origin == 'wall' else 0
        self._lock = threading.Lock()         # model access: stepping thread vs reset
        self._paused = False
        self._diverged = None                 # error text once the model diverged
        self._timed_out = None
        self.step_errors = 0                  # unexpected errors outside the model step
        self.step_time_sum = 0.0
        self.step_time_max = 0.0
        self.step_time_n = 0
        self._diag_prev = None
        # the real-time loop (vehicle_sim.stepper): deadlines, catch-up, drift, tick stats;
        # `clock` is injectable (tests drive the node's ticks with a fake clock)
        self.run_mode = s.run_mode
        self._lockstep = None                 # LockstepClock in run_mode 'lockstep'
        self.stepper = Stepper(self.step_size, self._tick, clock=clock or self._make_clock(s),
                               max_catchup_steps=s.max_catchup_steps, slack_job=self._slack_job)
        self.tick_stats = self.stepper.stats
        self._now = self.stepper.clock.now      # command ages and timeouts use the same clock
        self._slack_count = 0
        self.timing_mechanism = f'{self.run_mode} (no real-time scheduling)'

        # -- publishers (reliable, volatile; see recording.topics) --
        self._pubs = {}
        for spec in tp.OUTPUT_TOPICS + tp.GRAPH_TOPICS:
            cls = mo.message_class(spec.type_name)
            self._pubs[spec.key] = self.create_publisher(cls, spec.name, tp.qos_profile(spec.qos))

        # -- recording: commands as received, outputs as published --
        self._divisors = {key: self._rate_divisor(getattr(s, f'{key}_rate'), key, strict=False)
                          for key in params.RATE_KEYS}
        # SENSOR HOOK (issue 15): noise and delays of the outputs, None when off (the plant
        # applies it)
        self.sensors = sensors.from_parameters({n: getattr(s, n) for n in sensors.PARAMETERS},
                                               self.step_size, self._divisors)
        self.recorder = None
        self._rec = {}
        if s.record:
            self._open_recording(s)

        # -- the plant: the model, what is due when, the outputs' bytes (canonical CDR: the
        #    same bytes published, recorded and written by run/replay) --
        from msg_adapters.tf import TransformMessages
        encoder = OutputEncoder(
            mo.OutputMessages(pose_variance=s.pose_variance, twist_variance=s.twist_variance,
                              imu_variance=s.imu_variance, **self.frames,
                              covariances=self.sensors and self.sensors.covariances(s.imu_variance)),
            TransformMessages(odom_frame=s.odom_frame, base_frame=s.base_frame))
        self.plant = Plant(self.model, encoder, self._streams(s), self.step_ns, self.time_origin_ns,
                           sensors=self.sensors)
        # stream name -> publisher / recorder handle (the applied inputs: published at their
        # rate, recorded at every step)
        self._route_pub = {st.name: self._pubs[st.key] for st in self.plant.streams
                           if st.name != APPLIED_LOG}
        self._route_rec = {st.name: self._rec[st.key] for st in self.plant.streams
                           if st.key in self._rec and st.name != PUBLISHED_APPLIED}

        # -- command subscriptions: raw bytes (recorded as received), best effort depth 10,
        #    polled by the stepping thread (PolledCallbackGroup) --
        #    (lockstep: run by the executor, each command set grants a control period)
        self._subs = []
        polled = None if self._lockstep is not None else PolledCallbackGroup()
        self._channels_seen = set()
        for spec in tp.command_topics(s.input_convention):
            cls = mo.message_class(spec.type_name)
            channel = spec.key[len('cmd_'):]
            callback = self._make_command_callback(spec.key, channel, cls, self.inputs.handler(spec.key))
            sub = self.create_subscription(cls, spec.name, callback, tp.qos_profile(spec.qos),
                                           raw=True, callback_group=polled)
            self._subs.append((sub, callback))
        self._channels_needed = {spec.key for spec in tp.command_topics(s.input_convention)}

        # RViz's "2D Pose Estimate" (and Autoware/F1TENTH tools): place the car at that pose
        from geometry_msgs.msg import PoseWithCovarianceStamped
        spec = tp.INITIAL_POSE_TOPIC
        self.create_subscription(PoseWithCovarianceStamped, spec.name, self._on_initial_pose,
                                 tp.qos_profile(spec.qos), raw=True)
        self._pose_request = None             # (x, y, yaw) for the stepping thread
        self.initial_pose_rejected = 0
        self._resets = CoalescedReset(self, '~/reset', self._on_reset,      # stepping thread
                                      PolledCallbackGroup())
        self.create_service(SetBool, '~/pause', self._on_pause, qos_profile=service_qos())
        self.create_service(Trigger, '~/step', self._on_step, qos_profile=service_qos())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._type_check = CommandTypeCheck(self, s.input_convention)   # graph_check.py

        self._thread = None
        self._started_at = None               # perf_counter at start()
        self._shut = False
        self._publish_static()
        self.get_logger().info(
            f"vehicle '{s.vehicle}', integrator {s.integrator}, step {self.step_size * 1e3:g} ms, "
            f"inputs {s.input_convention}, recording {'to ' + str(self.recorder.path) if self.recorder else 'off'}")
        if autostart:
            self.start()

    def _open_recording(self, s):
        from vehicle_sim.recording.process_writer import ProcessBagWriter
        self.recorder = ProcessBagWriter(os.path.expanduser(s.record),
                                         storage_preset=s.storage_preset_profile)
        # the run setup, so `vehicle-sim replay` rebuilds the same plant
        for key, value in tp.run_setup(
                s.vehicle, s.integrator, self.step_size, s.initial_speed,
                (s.initial_x, s.initial_y, s.initial_yaw), s.road,
                s.input_convention, frames=self.frames, tire_model=s.tire_model or None,
                sensors=self.sensors and self.sensors.settings).items():
            self.recorder.set_custom_data(key, value)
        for spec in tp.command_topics(s.input_convention):       # as received
            self._rec[spec.key] = self.recorder.add_topic(
                self.resolve_topic_name(spec.name), spec.type_name, [tp.QOS_RECORDED])
        for spec in tp.OUTPUT_TOPICS + tp.GRAPH_TOPICS:
            # the plant's outputs are canonical CDR already; the writer process canonicalises
            # the others (diagnostics, latched topics: rclpy's serialisation)
            self._rec[spec.key] = self.recorder.add_topic(
                self.resolve_topic_name(spec.name), spec.type_name, [tp.QOS_RECORDED],
                canonicalize=spec.key in ('diagnostics', 'tf_static', 'robot_description'))
        spec = tp.EVENTS_TOPIC
        self._rec[spec.key] = self.recorder.add_topic(
            tp.resolve(spec.name, self.get_namespace()), spec.type_name, [tp.QOS_RECORDED])
        spec = tp.INITIAL_POSE_TOPIC
        self._rec[spec.key] = self.recorder.add_topic(spec.name, spec.type_name, [tp.QOS_RECORDED])

    def _make_clock(self, s):
        """The stepper's clock for run_mode: 'realtime' the wall clock; 'fast' simulated time
        as fast as the CPU allows (real_time_factor 0) or wall time x real_time_factor;
        'lockstep' simulated time that advances one control_period per command received."""
        if s.run_mode == 'realtime':
            return WallClock(s.spin_margin)
        if s.run_mode == 'fast':
            return ScaledClock(s.real_time_factor) if s.real_time_factor > 0.0 else VirtualClock()
        period = s.control_period                 # 'lockstep' (params checks the choices)
        steps = period / self.step_size
        if period <= 0.0 or abs(steps - round(steps)) > 1e-6 * steps:
            raise ValueError(f'control_period {period:g} s must be a whole number of steps '
                             f'(step_size {self.step_size:g} s)')
        self._lockstep = LockstepClock(round(steps) * self.step_size)
        return self._lockstep

    # ------------------------------------------------------------------------- parameters
    def _streams(self, s):
        """The plant's schedule for these settings (vehicle_sim.plant.live_streams)."""
        return live_streams(self._divisors, publish_tf=s.publish_tf, publish_clock=s.publish_clock,
                            log_applied=self.recorder is not None)

    def _rate_divisor(self, rate, key='', strict=True):
        """Steps between publications for `rate` Hz (0 = off). A rate that does not divide the
        step rate is refused at run time (strict: ValueError) and rounded to the nearest one
        that does at start-up (warning), so a non-default step_size still starts."""
        div, exact = rate_period(rate, self.step_rate)
        if not exact:
            if strict:
                raise ValueError(f'rate {rate:g} Hz does not divide the step rate {self.step_rate:g} Hz '
                                 f'(use {self.step_rate:g}/n)')
            self.get_logger().warn(f'{key}_rate {rate:g} Hz does not divide the step rate '
                                   f'{self.step_rate:g} Hz: publishing at {self.step_rate / div:g} Hz')
        return div

    def _on_set_parameters(self, changes):
        """Run-time changes (the table's dynamic parameters; rclpy refuses the read-only
        ones): checked, then a new Settings and its consequences in force at once."""
        values = {prm.name: prm.value for prm in changes if prm.name in params.DYNAMIC}
        try:
            fixed = [n for n in values if self.sensors is not None and n.endswith('_rate')
                     and n[:-len('_rate')] in self.sensors.keys]
            if fixed:
                raise ValueError(f'{fixed[0]} is fixed while sensor noise or delays are on '
                                 '(the noise per sample and the covariances follow it)')
            settings = params.updated(self.settings, values)
            divisors = {key: self._rate_divisor(getattr(settings, f'{key}_rate'))
                        if f'{key}_rate' in values else div for key, div in self._divisors.items()}
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.settings, self._divisors = settings, divisors
        self.plant.set_streams(self._streams(settings))
        self.stepper.max_catchup_steps = settings.max_catchup_steps
        if scheduling.spin_margin_adjustable(self.stepper.clock):
            self.stepper.clock.spin_margin = settings.spin_margin
        self.inputs.safe_brake = settings.timeout_brake
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------------- commands
    def _make_command_callback(self, key, channel, cls, handler):
        inputs = self.inputs
        logger = self.get_logger()

        def callback(raw):
            now = self._now()
            rec = self._rec.get(key)
            if rec is not None:
                self.recorder.write(rec, self.sim_time_ns, raw)
            try:
                msg = deserialize_message(raw, cls)
            except Exception:  # noqa: BLE001 -- garbage bytes on the wire
                inputs.count(channel, 'deserialize')
                logger.warn(f'{key}: undecodable message rejected', throttle_duration_sec=2.0)
                return
            if not handler(msg, now):
                logger.warn(f'{key}: command rejected ({inputs.last_reason}); holding the last '
                            'valid value', throttle_duration_sec=2.0)
            if self._lockstep is not None:
                self._lockstep_command(key)
        return callback

    def _lockstep_command(self, key):
        """Lockstep: once every command topic of the convention has a message since the last
        grant (steering, throttle and brake; or the one topic), the plant may run one more
        control period."""
        self._channels_seen.add(key)
        if self._channels_seen >= self._channels_needed:
            self._channels_seen.clear()
            self._lockstep.grant()

    def _on_step(self, request, response):
        """~/step (lockstep): run one more control period without a command."""
        if self._lockstep is None:
            response.success = False
            response.message = f"~/step needs run_mode 'lockstep' (this node runs '{self.run_mode}')"
            return response
        self._lockstep.grant()
        response.success = True
        response.message = f'granted up to sim time {self._lockstep.horizon:.6f} s'
        return response

    # ------------------------------------------------------------------------- services
    def _on_reset(self):
        """~/reset, in the stepping thread: one reset for the requests waiting (services.py)."""
        self._do_reset()
        message = f'reset to the initial state at sim time {self.sim_time_ns / _NS:.3f} s'
        self.get_logger().info(message, throttle_duration_sec=1.0)
        return message

    def _on_initial_pose(self, raw):
        """geometry_msgs/PoseWithCovarianceStamped on /initialpose: the stepping thread puts the
        car there (its yaw; height, roll and pitch settle) at the start of its next tick, at
        rest or keeping its speed (initial_pose_keeps_speed); recorded (message and event)."""
        from geometry_msgs.msg import PoseWithCovarianceStamped
        rec = self._rec.get('initialpose')
        if rec is not None:
            self.recorder.write(rec, self.sim_time_ns, raw)
        try:
            msg = deserialize_message(raw, PoseWithCovarianceStamped)
            pos, q = msg.pose.pose.position, msg.pose.pose.orientation
            yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
            pose = (float(pos.x), float(pos.y), float(yaw))
        except Exception:  # noqa: BLE001 -- garbage on the wire
            pose = (math.nan,)
        if not all(math.isfinite(v) for v in pose) or max(abs(pose[0]), abs(pose[1])) > 1e6:
            self.initial_pose_rejected += 1
            self.get_logger().warn('/initialpose rejected: not a finite pose within 1e6 m',
                                   throttle_duration_sec=2.0)
            return
        self._pose_request = pose

    def _place_at_requested_pose(self):
        """Stepping thread: apply a pending /initialpose (model reset to that pose)."""
        pose, self._pose_request = self._pose_request, None
        speed = float(self.model.outputs.velocity[0]) if self.settings.initial_pose_keeps_speed else 0.0
        self._record_event(tp.initial_pose_event(pose, speed))
        with self._lock:
            self._reset_model_to(pose, speed)
        self.get_logger().info(f'placed at x {pose[0]:.3f} m, y {pose[1]:.3f} m, yaw {pose[2]:.4f} rad, '
                               f'{speed:.2f} m/s (/initialpose)')

    def _reset_model_to(self, pose=None, speed=None):
        """Reset the model (to its initial state, or to pose/speed); time keeps going."""
        self.plant.reset(pose, speed)

    def _record_event(self, text):
        """A run-changing service call into the bag (recording.topics.EVENTS_TOPIC)."""
        if self.recorder is not None:
            from msg_adapters.cdr import string_message
            self.recorder.write(self._rec['events'], self.sim_time_ns, string_message(text))

    def _do_reset(self):
        self._record_event(tp.EVENT_RESET)      # at the start time of the next step
        with self._lock:
            self._reset_model_to()
            self.inputs.reset()
            if self._diverged:
                self.get_logger().info('model reset after divergence; stepping again')
            self._diverged = None

    def _on_pause(self, request, response):
        paused = bool(request.data)
        if paused != self._paused:
            self.stepper.set_paused(paused)
            self._paused = paused
            self._record_event(tp.EVENT_PAUSE if paused else tp.EVENT_RESUME)
        response.success = True
        response.message = (f"{'paused' if paused else 'running'} at sim time "
                            f'{self.sim_time_ns / _NS:.3f} s')
        return response

    # ------------------------------------------------------------------------- state
    @property
    def total_steps(self):
        return self.plant.steps

    @property
    def sim_time_ns(self):
        return self.plant.time_ns

    @property
    def overruns(self):
        return self.stepper.overruns

    @property
    def dropped_steps(self):
        return self.stepper.dropped_steps

    @property
    def paused(self):
        return self._paused

    @property
    def diverged(self):
        return self._diverged

    # ------------------------------------------------------------------------- stepping
    def start(self):
        if self._thread is not None:
            return
        self._started_at = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name='vehicle_sim-stepper', daemon=True)
        self._thread.start()

    def _set_scheduling(self):
        """The stepping thread's scheduling, the best the OS grants (scheduling.py)."""
        self.timing_mechanism = scheduling.set_scheduling(self.settings, self.stepper.clock,
                                                          self.get_logger().warn)
        self.get_logger().info('stepping thread: ' + self.timing_mechanism)

    def _run(self):
        if self.run_mode == 'realtime':
            self._set_scheduling()
        elif self._lockstep is not None:
            # the initial state, so a controller on sim time has something to answer
            self._publish(self.plant.initial())
        self.stepper.run()

    def _tick(self, n):
        """One tick of the stepper: take the waiting commands, serve a reset, run n model
        steps (none while paused or diverged), hand the recording over. Returns (steps run,
        keep going); a failure because the rclpy context went away ends the loop."""
        if not self.context.ok():     # rclpy shut down (a signal) since the last tick
            return 0, False
        model = self.model
        first = None              # model.step_count before this tick's steps
        try:
            self._take_commands()
            self._resets.serve()
            if self._pose_request is not None:
                self._place_at_requested_pose()
            first = model.step_count
            if not self._paused and self._diverged is None:
                for _ in range(n):
                    if not self._step_once():
                        break
            if self.recorder is not None:
                self.recorder.pump()
        except Exception as exc:  # noqa: BLE001 -- e.g. publish after context shutdown
            if not self.context.ok():     # a step that ran before the failure still counts
                return (0 if first is None else model.step_count - first), False
            self.step_errors += 1
            self.get_logger().error(f'stepping thread: {type(exc).__name__}: {exc}',
                                    throttle_duration_sec=2.0)
        return (0 if first is None else model.step_count - first), True

    def _slack_job(self):
        """Once a second in the slack: /diagnostics, then garbage collection on our terms
        (young generations every second, everything once a minute; a collection holds the
        GIL). False ends the loop (the context went away)."""
        self._slack_count += 1
        try:
            self._publish_diagnostics()
        except Exception as exc:  # noqa: BLE001
            if not self.context.ok():
                return False
            self.get_logger().error(f'diagnostics: {type(exc).__name__}: {exc}',
                                    throttle_duration_sec=10.0)
        if self.stepper.time_to_deadline() > 0.001:
            gc.collect(2 if self._slack_count % 60 == 0 else 1)
        return True

    def _take_commands(self, limit=20):
        """Run the command callbacks for the messages waiting (at most `limit` per topic and
        tick: a burst cannot stall the plant; DDS keeps the newest 10). In lockstep the
        executor runs them instead."""
        if self._lockstep is not None:
            return
        for sub, callback in self._subs:
            with sub.handle:
                take = sub.handle.take_message
                for _ in range(limit):
                    taken = take(sub.msg_type, True)
                    if taken is None:
                        break
                    callback(taken[0])

    def _step_once(self):
        """One plant step with the applied commands; publish and record what is due. False on
        divergence."""
        plant = self.plant
        s = self.settings
        sw, thr, brk, timed_out = self.inputs.applied(self._now(), s.command_timeout, 0.0,
                                                      s.timeout_brake, measured=self.model.outputs)
        if timed_out != self._timed_out:
            self._timed_out = timed_out
            if timed_out:
                self.get_logger().warn(
                    f'no valid command for {s.command_timeout:g} s: safe state (throttle 0, '
                    f'brake {s.timeout_brake:g})', throttle_duration_sec=5.0)
            else:
                self.get_logger().info('commands received: leaving the safe state')
        with self._lock:
            t0 = time.perf_counter()
            try:
                plant.advance(sw, thr, brk)
            except Exception as exc:  # noqa: BLE001 -- ModelDiverged or a bug: stop, never crash
                self._diverged = f'{type(exc).__name__}: {exc}'
                self.get_logger().error(f'model step failed at sim time {plant.time_ns / _NS:.3f} s: '
                                        f'{self._diverged}; stepping stopped (call ~/reset)')
                return False
            dt = time.perf_counter() - t0
        self.step_time_sum += dt
        self.step_time_n += 1
        if dt > self.step_time_max:
            self.step_time_max = dt
        self._publish(plant.due())
        return True

    def _publish(self, outputs):
        """Publish and record the plant's outputs [(stream name, stamp ns, bytes)]."""
        pubs, recs, rec = self._route_pub, self._route_rec, self.recorder
        for name, t_ns, payload in outputs:
            pub = pubs.get(name)
            if pub is not None:
                pub.publish(payload)
            handle = recs.get(name)
            if handle is not None:
                rec.write(handle, t_ns, payload)

    def _publish_static(self):
        """/tf_static (base_link -> imu_link, rear_axle) and robot_description (the URDF of
        the vehicle file), latched, stamped with the start-up sim time; also into the bag."""
        from msg_adapters.tf import static_tf_message
        from std_msgs.msg import String
        from vehicle_sim.robot_description import fixed_frames, urdf
        s = self.settings
        names = {'base_frame': s.base_frame, 'imu_frame': s.imu_frame}
        t_ns = self.sim_time_ns
        for key, msg in (('tf_static', static_tf_message(fixed_frames(s.vehicle, **names), t_ns)),
                         ('robot_description', String(data=urdf(s.vehicle, **names)))):
            data = mo.serialize_raw(msg)
            self._pubs[key].publish(data)
            if self.recorder is not None:
                self.recorder.write(self._rec[key], t_ns, data)

    # ------------------------------------------------------------------------- diagnostics
    def timing_summary(self, start_tick=0):
        """Timing statistics over ticks start_tick.. (seconds unless noted)."""
        st = self.stepper
        period, late, work = self.tick_stats.since(start_tick)
        period = period[1:] if start_tick == 0 else period
        err = period - self.step_size if period.size else np.zeros(0)
        now = st.clock.now()
        wall = st.elapsed()

        def pct(a, q):
            return float(np.percentile(a, q)) if a.size else 0.0
        return {
            'ticks': int(self.tick_stats.n),
            'steps': int(st.steps_run),
            'step_size': self.step_size,
            'period_p50': pct(period, 50), 'period_p99': pct(period, 99),
            'period_max': float(period.max()) if period.size else 0.0,
            'period_error_p50': pct(np.abs(err), 50), 'period_error_p99': pct(np.abs(err), 99),
            'period_error_max': float(np.abs(err).max()) if err.size else 0.0,
            'lateness_p99': pct(late, 99), 'lateness_max': float(late.max()) if late.size else 0.0,
            'tick_work_mean': float(work.mean()) if work.size else 0.0,
            'tick_work_max': float(work.max()) if work.size else 0.0,
            'step_time_mean': self.step_time_sum / self.step_time_n if self.step_time_n else 0.0,
            'step_time_max': self.step_time_max,
            'overruns': int(st.overruns), 'dropped_steps': int(st.dropped_steps),
            'wall_running': wall - (st.paused_time(now) if st.start_time is not None else 0.0),
            'sim_running': st.steps_run * self.step_size,
            'drift': st.drift(),
            # simulated over wall-clock time since the start (the stepper's clock is simulated
            # time itself in run_mode fast/lockstep)
            'real_time_factor': (st.steps_run * self.step_size / (time.perf_counter() - self._started_at)
                                 if self._started_at else 0.0),
            'timing_mechanism': self.timing_mechanism,
            'cpu_time': time.process_time(),
            'wall_time': wall,
        }

    def _publish_diagnostics(self):
        st = self.stepper
        now = st.clock.now()
        n_ticks = self.tick_stats.n
        prev = self._diag_prev
        self._diag_prev = (now, n_ticks, st.steps_run, st.overruns, st.dropped_steps,
                           self.inputs.rejected_total(), self.step_time_sum, self.step_time_n)
        if prev is None:
            prev = (st.start_time if st.start_time is not None else now, 0, 0, 0, 0, 0, 0.0, 0)
        wall = max(1e-9, now - prev[0])
        period, late, work = self.tick_stats.since(prev[1])
        err = np.abs(period - self.step_size) if period.size else np.zeros(0)
        rtf = (st.steps_run - prev[2]) * self.step_size / wall
        new_overruns = st.overruns - prev[3]
        new_dropped = st.dropped_steps - prev[4]
        new_rejects = self.inputs.rejected_total() - prev[5]
        n_steps = self.step_time_n - prev[7]
        step_mean = (self.step_time_sum - prev[6]) / n_steps if n_steps else 0.0
        # late ticks that were caught up are jitter; dropped steps mean sim time fell behind
        timing_level = mo.WARN if new_dropped else mo.OK
        timing = {
            'sim_time_s': self.sim_time_ns / _NS,
            'step_time_mean_ms': step_mean * 1e3,
            'step_time_max_ms': self.step_time_max * 1e3,
            'tick_work_max_ms': float(work.max()) * 1e3 if work.size else 0.0,
            'period_error_mean_ms': float(err.mean()) * 1e3 if err.size else 0.0,
            'period_error_max_ms': float(err.max()) * 1e3 if err.size else 0.0,
            'overruns': st.overruns, 'overruns_last_s': new_overruns,
            'dropped_steps': st.dropped_steps, 'dropped_steps_last_s': new_dropped,
            'real_time_factor': rtf,
            'drift_s': st.drift(),
            'mechanism': self.timing_mechanism,
        }
        ages = self.inputs.ages(now)
        cmd = {f'age_{c}_s': ('never' if a is None else a) for c, a in ages.items()}
        st, th, br, to = self.inputs.applied(now, self.settings.command_timeout, 0.0,
                                             self.settings.timeout_brake)
        cmd.update({'applied_steering_wheel_angle': st, 'applied_throttle': th, 'applied_brake': br,
                    'timed_out': to, 'rejected_total': self.inputs.rejected_total(),
                    'rejected_last_s': new_rejects})
        for name, count in sorted(self.inputs.rejected_by_reason().items()):
            cmd[f'count_{name}'] = count
        cmd_level = mo.WARN if (to or new_rejects) else mo.OK
        cmd_text = ('timed out: safe state' if to else
                    f'{new_rejects} rejected in the last second' if new_rejects else 'ok')
        cmd_level, cmd_text = self._type_check.report(cmd, cmd_level, cmd_text)
        if self._diverged:
            model_status = (mo.ERROR, f'diverged, stepping stopped: {self._diverged}')
        elif self._paused:
            model_status = (mo.OK, 'paused')
        else:
            model_status = (mo.OK, 'running')
        statuses = [
            ('vehicle_sim: timing', timing_level,
             f'{new_overruns} overruns, {new_dropped} dropped steps in the last second'
             if timing_level else 'on time', timing),
            ('vehicle_sim: commands', cmd_level, cmd_text, cmd),
            ('vehicle_sim: model', model_status[0], model_status[1],
             {'vehicle': self.settings.vehicle, 'integrator': self.settings.integrator,
              'paused': self._paused, 'diverged': bool(self._diverged)}),
        ]
        if self.recorder is not None:
            rs = self.recorder.stats()
            level = mo.ERROR if rs['error'] else (mo.WARN if rs['dropped'] else mo.OK)
            statuses.append(('vehicle_sim: recording', level,
                             rs['error'] or (f"{rs['dropped']} messages dropped" if rs['dropped']
                                             else 'recording'), rs))
        else:
            statuses.append(('vehicle_sim: recording', mo.OK, 'off', {}))
        arr = mo.diagnostics_message(self.sim_time_ns, statuses)
        data = mo.serialize_raw(arr)
        self._pubs['diagnostics'].publish(data)
        if self.recorder is not None and 'diagnostics' in self._rec:
            self.recorder.write(self._rec['diagnostics'], self.sim_time_ns, data)

    # ------------------------------------------------------------------------- shutdown
    def shutdown(self):
        """Stop stepping, close the bag (everything queued is written), write the timing
        report. Idempotent; safe after the rclpy context is gone."""
        if self._shut:
            return
        self._shut = True
        self.stepper.stop()
        if self._thread is not None:
            self._thread.join(5.0)
        summary = self.timing_summary()
        if self.recorder is not None:
            t_close = time.perf_counter()
            self.recorder.close()
            rs = self.recorder.stats()
            summary['recording'] = rs
            print(f"[vehicle_sim] bag closed in {time.perf_counter() - t_close:.2f} s: {rs['path']} "
                  f"({rs['written']} messages, {rs['dropped']} dropped"
                  f"{', error ' + rs['error'] if rs['error'] else ''})", file=sys.stderr, flush=True)
        summary['rejected'] = self.inputs.rejected_by_reason()
        report = self.settings.timing_report
        if report:
            Path(report).write_text(json.dumps(summary, indent=1, sort_keys=True), encoding='utf-8')
            self.tick_stats.save(str(Path(report).with_suffix('')) + '_ticks.npz')

    def destroy_node(self):
        self.shutdown()
        return super().destroy_node()


def _quiet_second_signals():
    """Once the node is stopping, a further Ctrl-C / SIGTERM must not interrupt the bag's
    close with a KeyboardInterrupt: say what is going on instead (SIGKILL still kills)."""
    import signal

    def note(signum, frame):
        print('vehicle_sim_node: closing the bag, please wait (SIGKILL abandons it)',
              file=sys.stderr, flush=True)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, note)


def main(args=None):
    """Exit codes: 0 stopped (SIGINT/SIGTERM/shutdown), 1 bad parameter or vehicle file (or
    SROS2 security requested but impossible),
    2 bad command line (rclpy arguments, --params-file), 130 interrupted during start-up."""
    import faulthandler
    import signal
    if hasattr(signal, 'SIGUSR1'):       # `kill -USR1 PID` prints every thread's stack (a hang)
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    exposure = discovery.apply_discovery_default()     # LOCALHOST unless asked (discovery.py)
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # noqa: BLE001 -- e.g. a missing or unparsable --params-file
        if discovery.security_failure(exc):        # SROS2 requested but impossible
            print(f'vehicle_sim_node: {discovery.security_failure(exc)}', file=sys.stderr)
            return 1
        print(f'vehicle_sim_node: bad command line: {type(exc).__name__}: '
              f'{str(exc).strip().splitlines()[0] if str(exc).strip() else exc!r}', file=sys.stderr)
        return 2
    node = None
    try:
        node = VehicleSimNode(autostart=False)
    except KeyboardInterrupt:          # Ctrl-C while the model is built / compiled
        print('vehicle_sim_node: interrupted during start-up', file=sys.stderr)
        if rclpy.ok():
            rclpy.shutdown()
        return 130
    except Exception as exc:  # noqa: BLE001 -- bad parameter / config: say why, exit non-zero
        print(f'vehicle_sim_node: {discovery.security_failure(exc) or f"{type(exc).__name__}: {exc}"}',
              file=sys.stderr)
        if rclpy.ok():
            rclpy.shutdown()
        return 1
    executor = None
    try:
        node.get_logger().info(exposure)
        scheduling.tune_runtime()   # before the stepping starts: gc.collect() holds the GIL
        node.start()
        executor = SingleThreadedExecutor()      # services and parameters only (see top)
        executor.add_node(node)
        # Not executor.spin(): on SIGINT/SIGTERM rclpy's deferred signal handler triggers the
        # executor's guard condition *before* it shuts the context down (signal_handler.cpp),
        # so a spin() that wakes in between sees the context still ok and waits forever -- the
        # SIGTERM hang of issue 10. Waiting at most 0.25 s at a time bounds the reaction.
        while node.context.ok():
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 -- a stop signal before the loop: the context is gone
        if node.context.ok():
            raise
    finally:
        _quiet_second_signals()
        node.shutdown()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
