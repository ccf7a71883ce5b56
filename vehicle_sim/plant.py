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


def rate_period(rate, step_rate):
    """(steps between samples for ``rate`` Hz at ``step_rate`` steps per s, whether that is
    exact): 0 for a rate <= 0 (off); else the nearest whole number of steps >= 1, exact when
    the rate divides the step rate (to 1e-6). The node, run and replay schedules' one rule."""
    if rate <= 0.0:
        return 0, True
    ratio = step_rate / rate
    period = max(1, int(round(ratio)))
    return period, abs(ratio - period) <= 1e-6 * ratio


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
    `period` steps ({key: period} or one for all; 0 = off) and the initial state at t0."""
    periods = period if isinstance(period, dict) else dict.fromkeys(keys, period)
    applied = (stream(APPLIED_LOG, 1, at_start=True),) if log_applied else ()
    return applied + tuple(stream(key, periods[key], phase=phase, initial=initial)
                           for key in keys if periods[key])


class BlockFailed(RuntimeError):
    """Plant.step_block: the model raised ``error`` at the block's row ``steps`` (the rows
    before it ran and their outputs were handed to the sink)."""

    def __init__(self, steps, error):
        super().__init__(f'step {steps} of the block failed: {error}')
        self.steps = steps
        self.error = error


class OutputBatch:
    """The messages due over a block of steps, a stream at a time: ``parts`` [(stream name,
    order keys (n,), stamps (n,) int64 ns, payloads (n, size) uint8: one message a row)].
    Sorted by their keys the messages are in step()'s order: by step, then in stream order
    within a step. Key ``key_before(i)`` sorts before every output of the batch's step i (the
    driver's commands of that step, vehicle-sim run)."""

    def __init__(self, parts, slots):
        self.parts, self._slots = parts, slots

    def key_before(self, steps):
        return np.asarray(steps, dtype=np.int64) * self._slots

    def messages(self):
        """[(stream name, stamp ns, payload bytes)] in step()'s order."""
        messages = [(key, name, t, rows[i].tobytes())
                    for name, keys, stamps, rows in self.parts
                    for i, (key, t) in enumerate(zip(keys.tolist(), stamps.tolist()))]
        messages.sort(key=lambda m: m[0])
        return [m[1:] for m in messages]

    def send(self, sink):
        for name, t_ns, payload in self.messages():
            sink(name, t_ns, payload)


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
        self._rows = None                      # step_block's output rows (BATCH, OUTPUT_SIZE)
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
        # (period, phase, stream name, output key, stamp shift) of every stream on: batch()
        # reads the keys; due() the emitters made from them (the same schedule)
        rows_plan = tuple((s.period, s.phase % s.period, s.name, s.key,
                           -self.step_ns if s.at_start else 0) for s in streams if s.period > 0)
        self._plan = tuple((period, phase, name, self._emitter(key), shift)
                           for period, phase, name, key, shift in rows_plan)
        self._rows_plan = rows_plan
        # a key's values may keep state (the backward differences) and a batch forms each
        # key's samples at once: one stream a key, else step_block steps one at a time
        keys = [key for _, _, _, key, _ in rows_plan]
        self._batchable = len(set(keys)) == len(keys)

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

    # steps per OutputBatch of step_block (output rows: 5.4 MB): the per-batch numpy calls of
    # forming, encoding and laying out the messages weigh ~5 ms per replayed bag less than
    # at 2048 steps, whose rows stayed in cache (docs/PERFORMANCE.md)
    BATCH = 8192

    def step_block(self, inputs, sink):
        """One step per row of ``inputs`` ((n, 3) float64: steering wheel angle, throttle,
        brake), handing what is due after each step to the sink: the same messages, stamps,
        bytes and order as step() row by row, as OutputBatches to ``sink.batch(batch)`` where
        the sink has that method, else one ``sink(name, t_ns, payload)`` per message. The
        model runs in compiled blocks (model.step_block) that keep its outputs after every
        step; the messages are formed from those rows a stream at a time (batch()). Raises
        BlockFailed(steps run, error) for what the model raises, after the outputs of the
        steps run were handed to the sink."""
        model = self.model
        take = getattr(sink, 'batch', None) or (lambda batch: batch.send(sink))
        n = len(inputs)
        if self._rows is None:
            from .model.outputs import OUTPUT_SIZE
            self._rows = np.empty((self.BATCH, OUTPUT_SIZE))
        i = 0
        while i < n:
            m = min(self.BATCH, n - i)
            k = self.steps
            if not self._batchable or not self._stamps_fit(k, m):
                return self._step_rows(inputs[i:], sink, i)
            rows = self._rows[:m]
            try:
                model.step_block(inputs[i:i + m], rows)
            except Exception as err:  # ModelDiverged, or anything numerical from the model
                ran = getattr(err, 'steps', 0)
                take(self.batch(rows[:ran], k))
                raise BlockFailed(i + ran, err) from err
            take(self.batch(rows, k))
            i += m

    def _stamps_fit(self, k, m):
        """The stamps of steps k ... k+m are builtin_interfaces/Time (int32 s) and int64 ns:
        else step() one at a time hands what comes before the one refused (encode raises)."""
        return -1 << 31 <= (self.t0_ns + k * self.step_ns) // NS and \
            (self.t0_ns + (k + m) * self.step_ns) // NS < 1 << 31

    def _step_rows(self, inputs, sink, done=0):
        """step_block one step() at a time (what the batches cannot carry)."""
        for j, row in enumerate(inputs.tolist()):
            try:
                self.advance(*row)
            except Exception as err:  # as step_block
                raise BlockFailed(done + j, err) from err
            for name, t_ns, payload in self.due():
                sink(name, t_ns, payload)

    def batch(self, rows, k):
        """OutputBatch of what is due after steps k+1 ... k+len(rows), row i of ``rows`` the
        model's outputs after step k+1+i (model.step_block's rows, model.output_row):
        each stream's due rows formed by the one values function of its key (output_values)
        and encoded at once (CdrTemplate.encode_rows); the applied inputs once per change
        (OutputEncoder.applied_rows). Advances the encoder's state as due() would."""
        from .model.outputs import OUTPUT_COLUMNS, ModelOutputs
        plan, slots = self._rows_plan, len(self._rows_plan) + 1     # one stream a key
        parts = []
        for position, (period, phase, name, key, shift) in enumerate(plan):
            at = np.arange((phase - k - 1) % period, len(rows), period)     # the due rows
            if not len(at):
                continue
            t = self.t0_ns + (k + 1 + at) * self.step_ns + shift
            if key == APPLIED_LOG:      # the inputs each step used: the rows' applied_* columns
                used = [OUTPUT_COLUMNS['applied_' + c] for c in ('steering_wheel_angle', 'throttle', 'brake')]
                table, run = self.encoder.applied_rows(rows[:, used][at])
                payloads = table[run]
            else:
                values = self.output_values(key)(key, ModelOutputs.of_rows(rows[at]), t)
                payloads = self.encoder.template(key).encode_rows(values, t)
            parts.append((name, at * slots + 1 + position, t, payloads))
        return OutputBatch(parts, slots)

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
