"""The plant: the model, its output schedule and the outputs' bag bytes, without ROS.

One `Plant` serves the live node, `vehicle-sim run` and the replay, so what is due at a step
(which outputs, at which step counts, with which stamps) is decided in one place
(`Plant.due`) and the three produce the same bytes for the same inputs.

Time base (integer ns, exact): the plant's step count k counts every step since it was built;
a reset returns the model to its initial state but k keeps counting (stamps never run
backwards). Simulation time after k steps is t0_ns + k * step_ns. Inputs applied at step k
are in force from t_k to t_k+1; outputs describe the state after the step and are stamped
t_k+1 (docs/ARCHITECTURE.md, timing conventions).

The schedule is a tuple of `Stream`s: stream `name` carries the message of output key
`key` (msg_adapters.encode: odom, imu, wheel_states, tire_states, applied_inputs, clock, tf)
whenever (k - phase) % period == 0 (period 0 = off). The consumers route by stream name:
the node publishes some and records some, run and replay write them. Each output sample is
formed in `Plant.output_values` (the model's output arrays in the message layout) and then
encoded; with a sensor model (vehicle_sim.sensors.SensorModel: noise, delays) the arrays are
its measurement and the stamp its measurement time (`Plant._emitter`).
"""
from dataclasses import dataclass, replace

import numpy as np

NS = 1_000_000_000

# output keys that carry the state (run and replay write them); `applied_inputs` is
# logged every step at the step's start time (APPLIED_LOG), and the node also publishes it
# at its own rate (PUBLISHED_APPLIED)
APPLIED_LOG = 'applied_inputs'
PUBLISHED_APPLIED = 'applied_inputs_published'


@dataclass(frozen=True)
class Stream:
    """Output key `key` under the stream name `name`, every `period` steps (0 = off) at step
    counts k with (k - phase) % period == 0, stamped with the time after the step;
    `at_start`: stamped with the step's start time instead (the applied inputs of a step,
    logged at t_k); `initial`: also a sample of the state at t0 before the first step."""

    name: str
    key: str
    period: int
    phase: int = 0
    at_start: bool = False
    initial: bool = False


def stream(key, period, name=None, **options):
    return Stream(name or key, key, int(period), **options)


def live_streams(divisors, publish_tf=True, publish_clock=True, log_applied=True):
    """The node's schedule. divisors: {key: steps between publications, 0 = off} for odom,
    imu, wheel_states, tire_states, applied_inputs, clock. /tf goes with odom (the odom pose
    and stamp); /clock only with publish_clock; the applied inputs are also logged at every
    step when recording (log_applied). Order = the order of the messages within a step."""
    initial = {'initial': True}         # lockstep publishes the initial state (Plant.initial)
    return (
        stream(APPLIED_LOG, 1 if log_applied else 0, at_start=True),
        stream('odom', divisors['odom'], **initial),
        stream('tf', divisors['odom'] if publish_tf else 0, **initial),
        stream('imu', divisors['imu'], **initial),
        stream('wheel_states', divisors['wheel_states'], **initial),
        stream('tire_states', divisors['tire_states'], **initial),
        stream('applied_inputs', divisors['applied_inputs'], name=PUBLISHED_APPLIED, **initial),
        stream('clock', divisors['clock'] if publish_clock else 0, **initial),
    )


def state_streams(keys, period=1, phase=0, initial=True, log_applied=True):
    """An offline run's schedule: the applied inputs every step, the state keys every
    `period` steps (and the initial state at t0)."""
    applied = (stream(APPLIED_LOG, 1, at_start=True),) if log_applied else ()
    return applied + tuple(stream(key, period, phase=phase, initial=initial) for key in keys)


class BlockFailed(RuntimeError):
    """Plant.step_block: the model raised ``error`` at the block's row ``steps`` (the rows
    before it ran and their outputs were handed to the sink)."""

    def __init__(self, steps, error):
        super().__init__(f'step {steps} of the block failed: {error}')
        self.steps = steps
        self.error = error


class Plant:
    """The model with its output schedule and the outputs' canonical CDR.

    model: VehicleModel (or the same API); encoder: msg_adapters.encode.OutputEncoder
    holding every key the streams name; streams: Stream tuple (live_streams, state_streams);
    step_ns: the model step in integer ns; t0_ns: simulation time 0.
    `step(steering_wheel_angle, throttle, brake)` runs one step and returns what is due as
    [(stream name, stamp ns, payload bytes)]; `step_block(inputs, sink)` runs many (open loop)
    in compiled blocks and hands the same messages to a sink."""

    def __init__(self, model, encoder, streams, step_ns, t0_ns=0, sensors=None):
        self.model = model
        self.encoder = encoder
        self.step_ns = int(step_ns)
        self.t0_ns = int(t0_ns)
        self._offset = -model.step_count       # steps = offset + model.step_count
        # SENSOR HOOK (issue 15): vehicle_sim.sensors.SensorModel (noise, delays) or None; it
        # measures the state now (the initial one) and after every step (due())
        self.sensors = sensors
        self._measured = {}                    # key -> (arrays, stamp) of this step's sample
        if sensors is not None:
            sensors.capture(model.outputs, self.steps)
        self.set_streams(streams)

    # -- schedule ------------------------------------------------------------------------
    def set_streams(self, streams):
        """Replace the schedule (safe while another thread steps: one reference swap)."""
        streams = tuple(streams)
        names = [s.name for s in streams]
        if len(set(names)) != len(names):
            raise ValueError(f'stream names must be unique: {names}')
        self.streams = streams
        self._plan = tuple((s.period, s.phase % s.period, s.name, self._emitter(s.key),
                            -self.step_ns if s.at_start else 0) for s in streams if s.period > 0)
        # step_block: the applied-inputs streams come from the inputs alone, the others
        # need the model's state after their step (one reference: safe to swap as _plan)
        self._block_plan = (
            tuple((s.period, s.phase % s.period, s.name, -self.step_ns if s.at_start else 0)
                  for s in streams if s.period > 0 and s.key == APPLIED_LOG),
            tuple((s.period, s.phase % s.period) for s in streams if s.period > 0 and s.key != APPLIED_LOG))

    def set_period(self, name, period):
        self.set_streams(replace(s, period=int(period)) if s.name == name else s
                         for s in self.streams)

    def period(self, name):
        return next(s.period for s in self.streams if s.name == name)

    # -- time ----------------------------------------------------------------------------
    @property
    def steps(self):
        """Steps run since the plant was built (resets do not rewind it)."""
        return self._offset + self.model.step_count

    @property
    def time_ns(self):
        return self.t0_ns + (self._offset + self.model.step_count) * self.step_ns

    # -- stepping ------------------------------------------------------------------------
    def advance(self, steering_wheel_angle, throttle, brake):
        """One model step with these inputs (rad, 0..1, 0..1); raises what the model raises
        (ModelDiverged: the state stays at the last good step)."""
        model = self.model
        model.set_inputs(steering_wheel_angle, throttle, brake)
        model.step()

    def step(self, steering_wheel_angle, throttle, brake):
        """advance() and the outputs due after it: [(stream name, stamp ns, payload)]."""
        self.advance(steering_wheel_angle, throttle, brake)
        return self.due()

    @property
    def steps_in_blocks(self):
        """step_block() is available: a model with a compiled block step and no sensor model
        (the sensors measure after every step)."""
        return self.sensors is None and hasattr(self.model, 'step_block')

    def step_block(self, inputs, sink):
        """One step per row of ``inputs`` ((n, 3) float64: steering wheel angle, throttle,
        brake), handing what is due after each step to ``sink(name, t_ns, payload)``: the
        same calls, stamps and bytes as step() row by row. The model runs in compiled blocks
        (model.step_block) up to the next step at which an output other than the applied
        inputs is due, and that step's outputs come from due(); the applied inputs of the
        steps before it are encoded from the inputs each step ran with (the message depends
        on nothing else). Raises BlockFailed(steps run, error) for what the model raises,
        after the outputs of the steps run were handed to the sink."""
        model = self.model
        applied_plan, state_plan = self._block_plan
        n = len(inputs)
        applied = np.empty((n, 3))
        i = 0
        while i < n:
            k = self._offset + model.step_count
            end = n
            for period, phase in state_plan:      # first step count > k at which it is due
                end = min(end, i + 1 + (phase - k - 1) % period)
            try:
                model.step_block(inputs[i:end], applied[i:end])
            except Exception as err:  # ModelDiverged, or anything numerical from the model
                ran = getattr(err, 'steps', 0)
                self._sink_applied(applied[i:i + ran], k, applied_plan, sink)
                raise BlockFailed(i + ran, err) from err
            self._sink_applied(applied[i:end - 1], k, applied_plan, sink)
            for name, t_ns, payload in self.due():    # the model is at the block's last step
                sink(name, t_ns, payload)
            i = end

    def _sink_applied(self, applied, k, plan, sink):
        """The applied-inputs messages due after steps k+1 ... k+len(applied), the inputs in
        force at each in the rows of ``applied``; encoded once per change (the encoder's
        applied_bytes, which keeps the bytes while the values compare equal)."""
        if not plan or not len(applied):
            return
        applied_bytes, step = self.encoder.applied_bytes, self.step_ns
        t = self.t0_ns + (k + 1) * step
        last = payload = None
        if len(plan) == 1 and plan[0][0] == 1:           # the per-step log: every row
            _, _, name, shift = plan[0]
            t += shift
            for row in applied.tolist():
                if row != last:
                    payload, last = applied_bytes(tuple(row)), row
                sink(name, t, payload)
                t += step
            return
        for c, row in enumerate(applied.tolist(), start=k + 1):
            for period, phase, name, shift in plan:
                if (c - phase) % period == 0:             # encoded only where due, as due() does
                    if row != last:
                        payload, last = applied_bytes(tuple(row)), row
                    sink(name, t + shift, payload)
            t += step

    def due(self):
        """The outputs due after the step just run (by advance(), or by a driver that
        stepped the model itself, as model.scenarios.run_scenario does)."""
        k = self._offset + self.model.step_count
        t_ns = self.t0_ns + k * self.step_ns
        if self.sensors is not None:
            self.sensors.capture(self.model.outputs, k)
        due = []
        for period, phase, name, emit, shift in self._plan:
            if (k - phase) % period == 0:
                t = t_ns + shift
                due.append((name, t, emit(k, t)))
        return due

    def initial(self):
        """The samples of the current state for the streams marked `initial` (before the
        first step: the initial state at t0), stamped with the current time."""
        k, t_ns = self.steps, self.time_ns
        return [(s.name, t_ns, self._emitter(s.key)(k, t_ns))
                for s in self.streams if s.initial and s.period > 0]

    def reset(self, pose=None, speed=None):
        """The model back to its initial state (or placed at pose (x m, y m, yaw rad) with
        forward speed m/s); the outputs' history (backward differences) restarts; the step
        count, and so time, keeps going."""
        steps = self.steps
        if pose is None:
            self.model.reset()
        else:
            self.model.reset(pose=pose, speed=speed)
        self._offset = steps - self.model.step_count
        self.encoder.reset()

    # -- outputs -------------------------------------------------------------------------
    def output_values(self, key):
        """values(key, out, t_ns) -> the numbers of output `key` (float64, the message layout)
        from ModelOutputs `out`: the one place an output sample is formed from the model's
        outputs before it is encoded (a sensor model wraps the function returned here)."""
        return self.encoder.values_function(key)

    def _emitter(self, key):
        """emit(k, t_ns) -> the payload of output `key` after k steps, at t_ns."""
        out, sensors = self.model.outputs, self.sensors
        if key == APPLIED_LOG:           # unstamped; the same bytes while the inputs hold
            applied_of = self.encoder.applied_of
            return lambda k, t_ns: applied_of(out)
        encode, values = self.encoder.template(key).encode, self.output_values(key)
        if sensors is None:
            return lambda k, t_ns: encode(values(key, out, t_ns), t_ns)
        measured = self._measured
        if key == 'tf':                  # /tf carries the odom sample: its pose, its stamp
            def emit(k, t_ns):
                src, stamp = measured.get('odom', (out, t_ns))
                return encode(values(key, src, stamp), stamp)
            return emit

        def emit(k, t_ns):               # the measured arrays, stamped with their time (delays)
            src, stamp = measured[key] = sensors.output(key, out, k, t_ns)
            return encode(values(key, src, stamp), stamp)
        return emit
