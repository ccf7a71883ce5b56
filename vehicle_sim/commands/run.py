"""`vehicle-sim run SCENARIO`: an offline manoeuvre, written as a rosbag2 MCAP bag.

The bag carries the live node's topics and types (vehicle_sim.recording.topics):
the commands the scenario driver sent (`/vehicle/cmd/*`, std_msgs/Float64), the
inputs the model applied each step (`/vehicle/applied_inputs`) and the outputs
(`odom`, `imu`, `wheel_states`, `tire_states`) at the node's publish rates (its shipped
parameter file: 100 Hz) unless ``--rate TOPIC=HZ`` / ``--decimate N`` say otherwise,
written as `ros2 bag record` writes (``--storage-preset-profile``). Exit codes
(vehicle_sim.cli): 0 done, 1 the run diverged (the bag holds
the messages up to the last good step), 2 bad input (an option, the vehicle file, a run too
long for memory, a bag that cannot be written), 130 interrupted (the bag is closed with the
steps run so far and says so in custom_data ``vehicle_sim.bag_status``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from ..cli import UsageError, add_storage_preset_argument, check_step, output_rates, positive_int
from ..model.integrators import INTEGRATORS
from ..recording.presets import DEFAULT_STORAGE_PRESET
from ..recording.topics import STATE_KEYS, run_setup
from ..model.scenarios import SCENARIOS, find_step_steer_angle, make_scenario, run_scenario
from ..sensors import parse_options

NS_PER_S = 1_000_000_000
# run_scenario keeps ~24 float64 time histories per step (metrics, plots): 5e6 steps ~ 1 GB.
MAX_STEPS = 5_000_000


def add_arguments(p):
    p.add_argument("scenario", choices=SCENARIOS, help="manoeuvre to run")
    p.add_argument("--vehicle", default="sedan_macpherson", help="vehicle config name or YAML path")
    p.add_argument("--integrator", default="ab2", choices=sorted(INTEGRATORS), help="default ab2")
    p.add_argument("--step", type=float, default=0.002, help="fixed step, s (default 0.002)")
    p.add_argument("--tire-model", default=None, choices=("transient", "steady"),
                   help="tire: transient (carcass states) or steady (the paper's steady-slip Gim); "
                        "default: the vehicle file's tire_model (transient)")
    p.add_argument("--out", type=Path, default=None, help="bag directory to write (default: no bag)")
    p.add_argument("--rate", action="append", default=[], metavar="TOPIC=HZ",
                   help="rate of an output (odom, imu, wheel_states, tire_states) in the bag, a "
                        "divisor of the step rate; repeatable; default: the node's publish rate "
                        "(its shipped parameter file, 100 Hz; the nearest whole number of steps). "
                        "The applied inputs are written every step")
    add_storage_preset_argument(p)
    p.add_argument("--decimate", type=int, default=None,
                   help="write the outputs every N steps (1: every step), where --rate does not "
                        "say; default: the node's rates")
    p.add_argument("--steering-wheel-angle", type=float, default=None,
                   help="step-steer: final steering-wheel angle, rad (default: solve for 4 m/s^2)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--sensor", action="append", default=[], metavar="NAME=VALUE",
                   help="sensor noise / delay setting of the bag's outputs (the node's parameter of "
                        "that name, e.g. imu_gyro_noise_density=1e-4, sensor_seed=7); repeatable")


class BagSink:
    """Writes one offline run with the node's topic table; the outputs are what the
    plant (vehicle_sim.plant) says is due after each step of ``model``."""

    def __init__(self, path: Path, model, periods=1, namespace: str = "/vehicle",
                 sensors=None, storage_preset=DEFAULT_STORAGE_PRESET):
        from msg_adapters.cdr import float64_message
        from msg_adapters.encode import OutputEncoder
        from msg_adapters.outputs import OutputMessages

        from ..plant import Plant, state_streams
        from ..recording.topics import OUTPUT_TOPICS, command_topics, resolve
        from ..recording.writer import BagWriter
        from ..sensors import SensorModel
        self._float64 = float64_message
        self.writer = BagWriter(path, storage_preset=storage_preset)
        self.write = self.writer.buffered()      # appended in batches; close() writes the rest
        # steps between the outputs of each key (output_periods; one number: every key)
        periods = periods if isinstance(periods, dict) else dict.fromkeys(STATE_KEYS, int(periods))
        streams = state_streams(STATE_KEYS, period=periods)
        # SENSOR HOOK (issue 15): noise and delays of the outputs (None: the exact outputs)
        self.sensors = (SensorModel(sensors, model.step_size, {k: (n, 0) for k, n in periods.items()})
                        if sensors is not None and sensors.enabled else None)
        encoder = OutputEncoder(OutputMessages(covariances=self.sensors and self.sensors.covariances()))
        self.plant = Plant(model, encoder, streams, int(round(model.step_size * NS_PER_S)),
                           sensors=self.sensors)
        self.cmd = {}
        for spec in command_topics("float64"):
            self.cmd[spec.key] = self.writer.add_topic(resolve(spec.name, namespace), spec.type_name,
                                                       [spec.qos])
        self.out = {}
        wanted = {s.name for s in streams}      # stream name = output key
        for spec in OUTPUT_TOPICS:              # in the table's order (the bag's channel ids)
            if spec.key in wanted:
                self.out[spec.key] = self.writer.add_topic(resolve(spec.name, namespace),
                                                           spec.type_name, [spec.qos])
        self._prev_cmd = None
        # without a sensor model the outputs are written in batches: the model's output row
        # after each step, the driver's commands as they change (Plant.batch), BATCH steps a
        # batch; with one, its measurement after each step comes from Plant.due()
        self._batched = self.sensors is None and hasattr(model, "output_row")
        if self._batched:
            from ..model.outputs import OUTPUT_SIZE
            self._rows = np.empty((self.plant.BATCH, OUTPUT_SIZE))
            self._output_row = model.output_row  # a view: the outputs after each step
            self._filled = 0
            self._k0 = self.plant.steps          # the step count before the batch's first row
            self._commands = []                  # (row, (steering, throttle, brake)) on change

    def describe_run(self, model, vehicle, road):
        """Run setup in metadata.yaml custom_data, so a replay rebuilds the same model."""
        setter = getattr(self.writer, "set_custom_data", None)
        if setter is None:
            return
        for key, value in run_setup(vehicle, model.integrator_name, model.step_size,
                                    model.initial_speed, model.initial_pose, road,
                                    tire_model=model.tire_model,
                                    sensors=self.sensors and self.sensors.settings).items():
            setter(key, value)

    def callback(self):
        """run_scenario's keyword for this sink: on_block (the outputs in batches, a compiled
        driver runs in blocks), or on_step where the sensor model measures after each step."""
        return {"on_block": self.on_block} if self._batched else {"on_step": self.on_step}

    def write_initial(self):
        self._write(self.plant.initial())

    def on_step(self, model, cmd):
        """run_scenario's callback after each step: the driver's commands (as a driver node
        would send them: on change, at the step's start time), then what is due."""
        changed = cmd != self._prev_cmd
        if changed:
            self._prev_cmd = tuple(cmd)
        if self._batched:
            if changed:
                self._commands.append((self._filled, self._prev_cmd))
            self._rows[self._filled] = self._output_row
            self._filled += 1
            if self._filled == len(self._rows):
                self._write_batch()
            return
        if changed:
            t_start = self.plant.time_ns - self.plant.step_ns
            for key, value in zip(("cmd_steering", "cmd_throttle", "cmd_brake"), cmd):
                self.write(self.cmd[key], t_start, self._float64(value))
        self._write(self.plant.due())

    def on_block(self, rows, commands):
        """run_scenario's callback after a block of steps (a compiled driver): the output rows
        after each step and the driver's commands of each, written as on_step would (the
        batched sink only: callback())."""
        cmds = commands.tolist()
        changed = np.flatnonzero(np.any(commands[1:] != commands[:-1], axis=1)) + 1
        if self._prev_cmd is None or tuple(cmds[0]) != self._prev_cmd:
            changed = np.concatenate(([0], changed))
        changed = changed.tolist()
        start, c = 0, 0
        while start < len(rows):
            m = min(len(rows) - start, len(self._rows) - self._filled)
            self._rows[self._filled:self._filled + m] = rows[start:start + m]
            while c < len(changed) and changed[c] < start + m:
                self._commands.append((self._filled + changed[c] - start, tuple(cmds[changed[c]])))
                c += 1
            self._filled += m
            start += m
            if self._filled == len(self._rows):
                self._write_batch()
        self._prev_cmd = tuple(cmds[-1])

    def _write_batch(self):
        """The steps collected since the last batch: the plant's outputs, the commands at
        the start of their step before them (OutputBatch.key_before). With Ctrl-C held back
        until the batch is written and counted: a signal handled between the two had the
        batch written twice (by close())."""
        if not self._batched or not self._filled:
            return
        from ..recording.writer import signals_deferred
        with signals_deferred():
            self._write_collected()

    def _write_collected(self):
        plant, k0 = self.plant, self._k0
        batch = plant.batch(self._rows[:self._filled], k0)
        parts = []
        if self._commands:
            at = np.array([row for row, _ in self._commands], dtype=np.int64)
            keys, t = batch.key_before(at), plant.t0_ns + (k0 + at) * plant.step_ns
            for j, key in enumerate(("cmd_steering", "cmd_throttle", "cmd_brake")):
                payloads = b"".join(self._float64(cmd[j]) for _, cmd in self._commands)
                parts.append((self.cmd[key], keys, t, np.frombuffer(payloads, np.uint8).reshape(len(at), -1)))
        parts += [(self.out[name], keys, t, rows) for name, keys, t, rows in batch.parts]
        self.writer.write_columns(parts)
        self._k0, self._filled, self._commands = k0 + self._filled, 0, []

    def _write(self, outputs):
        write, out = self.write, self.out
        for name, t_ns, payload in outputs:
            write(out[name], t_ns, payload)

    @property
    def time_written(self):
        """Simulation time (s) after the last step the sink was handed: what the bag holds (a
        compiled driver hands a block at a time; the model may be a block further)."""
        steps = self._k0 + self._filled if self._batched else self.plant.steps
        return steps * self.plant.step_ns / NS_PER_S

    def close(self, status=None):
        try:
            self._write_batch()
        finally:
            self.writer.close(status)


def output_periods(args):
    """{output key: steps between its messages in the bag}: --rate (exact divisors of the step
    rate), else --decimate, else the node's publish rate (replay's default too: its shipped
    parameter file), as the node rounds it to whole steps."""
    from ..plant import rate_period
    from ..replay.node_params import shipped_rates
    step_rate = 1.0 / args.step
    periods = {}
    for key, hz in dict(shipped_rates(), **args.rates).items():
        period, exact = rate_period(hz, step_rate)
        if key in args.rates and not exact:
            raise UsageError(f"--rate {key}={hz:g} does not divide the step rate {step_rate:g} Hz "
                             f"(--step {args.step:g})")
        periods[key] = args.decimate if args.decimate and key not in args.rates else period
    return {key: periods[key] for key in STATE_KEYS}


def check_arguments(args, scenario):
    """Refuse, up front and in one line (UsageError), what the run cannot do."""
    check_step(args.step)
    if args.decimate is not None:
        positive_int(args.decimate, "--decimate")
    args.rates = output_rates(args.rate)
    args.periods = output_periods(args)
    try:
        args.sensor_settings = parse_options(args.sensor)
    except ValueError as err:
        raise UsageError(str(err)) from None
    if args.steering_wheel_angle is not None and not math.isfinite(args.steering_wheel_angle):
        raise UsageError(f"--steering-wheel-angle must be a finite number, got {args.steering_wheel_angle}")
    steps = int(round(scenario.duration / args.step))
    if steps > MAX_STEPS:
        raise UsageError(f"--step {args.step:g} s needs {steps} steps for the {scenario.duration:g} s of "
                         f"{scenario.name}; a run keeps every step in memory, at most {MAX_STEPS} steps "
                         f"(a step >= {scenario.duration / MAX_STEPS:g} s)")


def main(args) -> int:
    check_arguments(args, make_scenario(args.scenario, steering_wheel_angle=args.steering_wheel_angle))
    angle = args.steering_wheel_angle
    if args.scenario == "step-steer" and angle is None:
        angle = find_step_steer_angle(args.vehicle, 4.0, args.integrator, args.step)
        print(f"step-steer: steering-wheel angle for 4 m/s^2 steady lateral acceleration at 80 km/h: "
              f"{angle:.4f} rad ({math.degrees(angle):.1f} deg)")
    scenario = make_scenario(args.scenario, steering_wheel_angle=angle)
    sink = None
    from ..model import VehicleModel
    model = VehicleModel(args.vehicle, integrator=args.integrator, step=args.step, road=scenario.road,
                         initial_speed=scenario.initial_speed, tire_model=args.tire_model)
    if args.out is not None:
        try:
            sink = BagSink(args.out, model, args.periods, sensors=args.sensor_settings,
                           storage_preset=args.storage_preset)
        except (FileExistsError, OSError) as exc:
            print(f"vehicle-sim run: error: cannot write {args.out}: {exc}", file=sys.stderr)
            return 2
        sink.describe_run(model, args.vehicle, scenario.road)
        sink.write_initial()
    try:
        res = run_scenario(scenario, model=model, **sink.callback() if sink else {})
    except BaseException as exc:       # Ctrl-C, a full disk: the bag says the run was cut short
        if sink is not None:
            sink.close(f"interrupted: {type(exc).__name__} at t = {sink.time_written:.6g} s of "
                       f"{scenario.duration:g} s")
        raise
    if sink is not None:
        sink.close()
    m = res.metrics
    if args.json:
        print(json.dumps({"scenario": args.scenario, "vehicle": args.vehicle, "integrator": args.integrator,
                          "step": args.step, "diverged": res.diverged, "metrics": m,
                          "bag": str(args.out) if args.out else None}, indent=2))
    else:
        print(f"{args.scenario}: {scenario.description}")
        print(f"vehicle {args.vehicle}, {args.integrator} at {args.step * 1e3:g} ms")
        for k, v in m.items():
            print(f"  {k:32s} {v:.6g}" if isinstance(v, float) else f"  {k:32s} {v}")
        if args.out:
            print(f"bag: {args.out}")
    if res.diverged:
        print(f"vehicle-sim run: DIVERGED: {res.diverged}", file=sys.stderr)
        return 1
    return 0
