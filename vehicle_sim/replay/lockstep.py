"""Open-loop lockstep: turn recorded inputs into per-step model inputs and step the model.

Time base (all integer ns, so step boundaries are exact): simulation time 0 is bag time
``t0_ns``; step k runs from t_k = t0 + k*h to t_k+1 (h = step). Zero-order hold: the inputs of
step k are the newest sample logged at or before t_k.
- applied inputs (``/vehicle/applied_inputs``, written by the live node and `vehicle-sim run`
  every step at the step's start time): the sample logged at t_k is the one the recorder's
  model used for step k, so the replay reproduces the recorded run step for step.
- command topics (any input convention of msg_adapters.inputs): every message logged at or
  before t_k is fed, in log-time order, through msg_adapters.inputs.CommandInputs (the same
  validation/clamping/normalisation the live node applies), then its held values are used.
  No command timeout is applied (the recording is taken as the command history).
After step k the outputs due at step count k+1 are stamped and logged at t0 + (k+1)*h; the
initial state is published at t0 before the first step (as the node and `vehicle-sim run` do).
Resets (the node's ~/reset, recorded as an 'reset' event at t_k): before step k the model
and the output messages return to their initial state, and so do the held commands (after
the commands logged at t_k were fed: the node takes them first in that tick), as in the node.
"""
from dataclasses import dataclass

import numpy as np

from .errors import one_line

NS = 1_000_000_000


def step_ns(step):
    """Step size in integer ns; the step must be a whole number of ns."""
    ns = int(round(float(step) * NS))
    if ns <= 0 or abs(ns / NS - float(step)) > 1e-15:
        raise ValueError(f'step {step!r} s is not a positive whole number of nanoseconds')
    return ns


def step_start_times(t0_ns, h_ns, n_steps):
    return np.int64(t0_ns) + np.arange(n_steps, dtype=np.int64) * np.int64(h_ns)


@dataclass
class StepInputs:
    """Per-step model inputs (float64 arrays of length n_steps)."""

    steering: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray

    def __len__(self):
        return len(self.steering)


def hold_index(sample_ns, step_starts_ns):
    """Index of the newest sample at or before each step start (-1 before the first sample)."""
    return np.searchsorted(sample_ns, step_starts_ns, side='right') - 1


def inputs_from_applied(values, sample_ns, step_starts_ns, initial=(0.0, 0.0, 0.0)):
    """Zero-order hold of recorded applied inputs. values: (n, 3) array; sample_ns sorted."""
    idx = hold_index(sample_ns, step_starts_ns)
    table = np.vstack([np.asarray(initial, dtype=np.float64)[None, :],
                       np.asarray(values, dtype=np.float64).reshape(-1, 3)])
    chosen = table[idx + 1]
    return StepInputs(chosen[:, 0].copy(), chosen[:, 1].copy(), chosen[:, 2].copy())


def reset_steps(reset_ns, step_starts_ns):
    """Indices of the steps a reset logged at reset_ns precedes (first step start >= it)."""
    idx = np.searchsorted(step_starts_ns, np.asarray(reset_ns, dtype=np.int64), side='left')
    return frozenset(int(k) for k in idx if k < len(step_starts_ns))


def inputs_from_commands(command_inputs, events, step_starts_ns, t0_ns, resets=frozenset()):
    """Feed command messages through a CommandInputs and sample it at every step start.

    events: list of (log_ns, handler_key, message) in any order (sorted here, stable:
    same-time messages keep their given order); resets: step indices (reset_steps()) before
    which the held commands return to zero. Returns StepInputs.
    """
    events = sorted(events, key=lambda e: e[0])
    n = len(step_starts_ns)
    out = np.empty((n, 3))
    i, n_events = 0, len(events)
    handlers = {}
    for k, t_k in enumerate(step_starts_ns.tolist()):
        while i < n_events and events[i][0] <= t_k:
            log_ns, key, msg = events[i]
            handler = handlers.get(key) or handlers.setdefault(key, command_inputs.handler(key))
            handler(msg, (log_ns - t0_ns) / NS)
            i += 1
        if k in resets:
            command_inputs.reset()
        out[k, 0] = command_inputs.steering
        out[k, 1] = command_inputs.throttle
        out[k, 2] = command_inputs.brake
    return StepInputs(out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy())


@dataclass
class ScheduledTopic:
    """An output topic published when (step_count - phase) % period == 0."""

    key: str            # recording.topics key ('odom', ...)
    topic: str          # absolute name
    type_name: str
    period: int         # steps
    phase: int = 0
    initial: bool = True   # also publish the initial state at t0, before the first step


class ModelDivergedDuringReplay(RuntimeError):
    pass


def run_lockstep(model, inputs, schedule, messages, sink, t0_ns, h_ns, applied_handle=None,
                 progress=None, resets=frozenset()):
    """Step ``model`` through ``inputs``; hand serialized outputs to ``sink``.

    schedule: [(ScheduledTopic, handle)]; messages: msg_adapters.outputs.OutputMessages;
    sink(handle, t_ns, cdr_bytes); applied_handle: handle for applied_inputs (the inputs each
    step used, from the model outputs' applied_* fields, logged at the step's start time, as
    the node records them) or None; resets: step indices before which model and messages
    are reset (reset_steps()). Raises ModelDivergedDuringReplay (message names the
    simulation time).
    """
    from msg_adapters.outputs import serialize

    steering = inputs.steering.tolist()
    throttle = inputs.throttle.tolist()
    brake = inputs.brake.tolist()
    n = len(steering)
    out = model.outputs
    plan = [(spec.period, spec.phase % spec.period, spec.key, handle) for spec, handle in schedule]
    fill = messages.fill
    fill_applied = messages.fill_applied_inputs
    set_inputs, step = model.set_inputs, model.step
    last_used = applied_bytes = None
    for spec, handle in schedule:
        if spec.initial:
            sink(handle, t0_ns, serialize(fill(spec.key, out, t0_ns)))
    for k in range(n):
        if k in resets:
            model.reset()
            messages.reset()
        set_inputs(steering[k], throttle[k], brake[k])
        try:
            step()
        except Exception as err:  # ModelDiverged, or anything numerical from the model
            raise ModelDivergedDuringReplay(f'model failed at simulation time '
                                            f'{(k + 1) * h_ns / NS:.4f} s: {one_line(err)}') from None
        if applied_handle is not None:   # what the step used (after the model's clamping)
            used = (float(out.applied_steering_wheel_angle), float(out.applied_throttle),
                    float(out.applied_brake))
            if used != last_used:        # unstamped message: same values, same bytes
                last_used, applied_bytes = used, serialize(fill_applied(out))
            sink(applied_handle, t0_ns + k * h_ns, applied_bytes)
        count = k + 1
        t_ns = t0_ns + count * h_ns
        for period, phase, key, handle in plan:
            if (count - phase) % period == 0:
                sink(handle, t_ns, serialize(fill(key, out, t_ns)))
        if progress is not None and (k & 1023) == 0:
            progress.update(k)
    if progress is not None:
        progress.update(n)
