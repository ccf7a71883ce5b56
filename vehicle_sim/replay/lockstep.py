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
  Motion conventions (twist, ackermann, autoware: a speed controller with feedback) cannot be
  precomputed: step k's inputs are made when step k is about to run, from the model's outputs
  then (after any reset or placement before step k), as the node does.
After step k the outputs due at step count k+1 are stamped and logged at t0 + (k+1)*h; the
initial state is published at t0 before the first step (as the node and `vehicle-sim run` do).
Resets (the node's ~/reset, recorded as an 'reset' event at t_k): before step k the model
and the output messages return to their initial state, and so do the held commands (after
the commands logged at t_k were fed: the node takes them first in that tick), as in the node.

Memory follows the work, not the time span: the per-step inputs are made block by block
(`step_blocks`, BLOCK steps each) while the model steps, so a bag with a 1e6 s gap between
two messages costs the same memory as a short one (and `--duration` stops early).
"""
from dataclasses import dataclass
from bisect import bisect_left, bisect_right

import numpy as np

from .errors import one_line

NS = 1_000_000_000
BLOCK = 1 << 15     # steps per block of per-step inputs (~1 MB of arrays)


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


def step_blocks(t0_ns, h_ns, n_steps, block=BLOCK):
    """(index of the first step, step start times) for consecutive blocks of the steps."""
    for k0 in range(0, int(n_steps), block):
        yield k0, step_start_times(int(t0_ns) + k0 * int(h_ns), h_ns, min(block, n_steps - k0))


def applied_input_blocks(values, sample_ns, blocks, initial=(0.0, 0.0, 0.0)):
    """StepInputs per block (step_blocks): zero-order hold of recorded applied inputs.
    values: (n, 3) array; sample_ns sorted."""
    table = np.vstack([np.asarray(initial, dtype=np.float64)[None, :],
                       np.asarray(values, dtype=np.float64).reshape(-1, 3)])
    for _, starts in blocks:
        chosen = table[hold_index(sample_ns, starts) + 1]
        yield StepInputs(chosen[:, 0].copy(), chosen[:, 1].copy(), chosen[:, 2].copy())


def inputs_from_applied(values, sample_ns, step_starts_ns, initial=(0.0, 0.0, 0.0)):
    """applied_input_blocks for one block of step start times."""
    return next(applied_input_blocks(values, sample_ns, [(0, step_starts_ns)], initial))


def event_step(t_ns, t0_ns, h_ns):
    """Index of the step an event logged at t_ns precedes (the first step start >= it)."""
    return max(0, -((int(t0_ns) - int(t_ns)) // int(h_ns)))       # ceil


def reset_steps(reset_ns, t0_ns, h_ns, n_steps):
    """Indices of the steps a reset logged at reset_ns precedes (first step start >= it)."""
    first = (event_step(r, t0_ns, h_ns) for r in reset_ns)
    return frozenset(k for k in first if k < n_steps)


def command_input_blocks(command_inputs, events, blocks, t0_ns, resets=frozenset(), measured=None):
    """Feed command messages through a CommandInputs and sample it at every step start.

    events: list of (log_ns, handler_key, message) in any order (sorted here, stable:
    same-time messages keep their given order); blocks: step_blocks(); resets: step indices
    (reset_steps()) before which the held commands return to zero. Yields StepInputs per
    block; the messages are fed as the blocks are taken (command_inputs.counts grow).
    measured: for a motion convention, a function returning the model's outputs now; the
    blocks are then iterators of (steering, throttle, brake), each made when it is taken
    (run_lockstep takes step k's just before stepping), with
    command_inputs.applied(measured=measured()) -- the node's per-step call.
    """
    events = sorted(events, key=lambda e: e[0])
    state = {'i': 0}
    handlers = {}

    def feed(k, t_k):
        i = state['i']
        while i < len(events) and events[i][0] <= t_k:
            log_ns, key, msg = events[i]
            handler = handlers.get(key) or handlers.setdefault(key, command_inputs.handler(key))
            handler(msg, (log_ns - t0_ns) / NS)
            i += 1
        state['i'] = i
        if k in resets:
            command_inputs.reset()

    def closed_loop(k0, starts):
        for j, t_k in enumerate(starts.tolist()):
            feed(k0 + j, t_k)
            yield command_inputs.applied((t_k - t0_ns) / NS, 0.0, measured=measured())[:3]

    for k0, starts in blocks:
        if measured is not None:
            yield closed_loop(k0, starts)
            continue
        out = np.empty((len(starts), 3))
        for j, t_k in enumerate(starts.tolist()):
            feed(k0 + j, t_k)
            out[j, 0] = command_inputs.steering
            out[j, 1] = command_inputs.throttle
            out[j, 2] = command_inputs.brake
        yield StepInputs(out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy())


def inputs_from_commands(command_inputs, events, step_starts_ns, t0_ns, resets=frozenset()):
    """command_input_blocks for one block of step start times; returns StepInputs."""
    return next(command_input_blocks(command_inputs, events, [(0, step_starts_ns)], t0_ns, resets))


class ModelDivergedDuringReplay(RuntimeError):
    pass


def run_lockstep(plant, inputs, sink, progress=None, resets=frozenset(), placements=None):
    """Step ``plant`` (vehicle_sim.plant.Plant: the model, the output schedule, the bag
    bytes) through ``inputs``; hand what is due after each step to ``sink``.

    inputs: StepInputs, or an iterable of blocks (applied_input_blocks, command_input_blocks)
    taken one at a time: StepInputs, or iterators of (steering, throttle, brake) whose next
    item is taken just before its step (after that step's reset/placement: closed loop);
    sink(stream name, t_ns, cdr_bytes); resets: step indices before which model and messages
    are reset (reset_steps()); placements: {step index: ((x, y, yaw), speed)} of recorded
    /initialpose placements (after a reset at the same step, as the node does). Raises
    ModelDivergedDuringReplay (message names the simulation time).

    A StepInputs block runs through Plant.step_block (compiled blocks of steps, the same
    bytes) between the resets and placements when the plant can (Plant.steps_in_blocks);
    the iterators, and a plant with a sensor model, step one step at a time.
    """
    placements = placements or {}
    blocks = [inputs] if isinstance(inputs, StepInputs) else inputs
    blockwise = getattr(plant, 'steps_in_blocks', False)
    events = sorted(set(resets) | set(placements))     # the steps a block is cut before
    prepared = [-1]                                    # the step whose reset/placement ran

    def prepare(k):
        """The reset and placement recorded before step k (once)."""
        if prepared[0] == k:
            return
        prepared[0] = k
        if k in resets:
            plant.reset()
        if k in placements:
            pose, speed = placements[k]
            plant.reset(pose=pose, speed=speed)

    def failed(k, err):
        return ModelDivergedDuringReplay(f'model failed at simulation time '
                                         f'{(k + 1) * plant.step_ns / NS:.4f} s: {one_line(err)}')

    for name, t_ns, payload in plant.initial():
        sink(name, t_ns, payload)
    k = 0
    for block in blocks:
        if blockwise and isinstance(block, StepInputs):
            k = _run_block(plant, block, sink, k, events, prepare, failed, progress)
            continue
        steps = (zip(block.steering.tolist(), block.throttle.tolist(), block.brake.tolist())
                 if isinstance(block, StepInputs) else iter(block))
        advance, due = plant.advance, plant.due
        while True:
            prepare(k)
            try:
                sw, th, br = next(steps)     # a closed-loop block makes it now, from the state after resets
            except StopIteration:
                break
            try:
                advance(sw, th, br)
            except Exception as err:  # ModelDiverged, or anything numerical from the model
                raise failed(k, err) from None
            for name, t_ns, payload in due():
                sink(name, t_ns, payload)
            k += 1
            if progress is not None and ((k - 1) & 1023) == 0:
                progress.update(k - 1)
    prepare(k)                       # one recorded at the end (as before the end was known)
    if progress is not None:
        progress.update(k)


def _run_block(plant, block, sink, k, events, prepare, failed, progress):
    """run_lockstep's steps k ... k + len(block) - 1 through Plant.step_block, cut at the
    recorded resets and placements; returns the index of the next step."""
    from vehicle_sim.plant import BlockFailed
    rows = np.column_stack((block.steering, block.throttle, block.brake))
    k0, end = k, k + len(rows)
    cuts = events[bisect_right(events, k):bisect_left(events, end)] + [end]
    for stop in cuts:
        prepare(k)
        try:
            plant.step_block(rows[k - k0:stop - k0], sink)
        except BlockFailed as err:
            raise failed(k + err.steps, err.error) from None
        if progress is not None and (k >> 10) != (stop >> 10):
            progress.update(stop)
        k = stop
    return k
