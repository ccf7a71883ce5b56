"""Offline test manoeuvres (paper sections 4-5 and a launch/stop check).

A scenario is a driver (a function of time and the model outputs returning the
steering-wheel angle, throttle and brake), a road, an initial speed and a
duration. ``run_scenario`` integrates it and returns the time histories and the
headline metrics; ``vehicle-sim run`` adds the bag. No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .drivers import DriverProgram, SpeedController  # noqa: F401 (SpeedController: validation)
from .vehicle import ModelDiverged, VehicleModel

KMH = 1.0 / 3.6


@dataclass
class Scenario:
    """One manoeuvre: road spec, initial speed (m/s), duration (s) and a driver factory."""

    name: str
    description: str
    road: object
    initial_speed: float
    duration: float
    make_driver: object                      # (model) -> driver(t, outputs, h) -> (sw, th, br);
                                             # a drivers.DriverProgram runs compiled
    params: dict = field(default_factory=dict)


# ---------------------------------------------------------------------- drivers
# (drivers.py: each a DriverProgram, run compiled in the model's block of steps by
# run_scenario, or as Python where a caller watches every step)
def cruise_driver(speed):
    """Driver factory: straight ahead, PI cruise control at ``speed`` m/s."""
    return DriverProgram.speed_steer(speed)


def _step_steer_driver(speed, angle, t_start=1.0, rate=math.radians(200.0)):
    """PI cruise control at ``speed``; from t_start the steering wheel ramps at ``rate`` to ``angle``."""
    return DriverProgram.speed_steer(speed, t_start=t_start, rate=rate, angle=angle)


def _launch_and_stop_driver(top_speed=60.0 * KMH, brake_pedal=0.6):
    """Full throttle until ``top_speed``, then the brake pedal at ``brake_pedal``."""
    return DriverProgram.launch_stop(top_speed, brake_pedal)


# ---------------------------------------------------------------------- catalogue
def make_scenario(name: str, steering_wheel_angle: float | None = None) -> Scenario:
    if name == "bump":
        return Scenario("bump", "paper section 4: 40 km/h, circular bump 0.5 m wide 0.05 m high 10 m ahead",
                        {"type": "bump", "start": 10.0, "width": 0.5, "height": 0.05},
                        40.0 * KMH, 2.5, cruise_driver(40.0 * KMH))
    if name == "bump-large":
        return Scenario("bump-large", "paper section 5: 36 km/h for 2.5 s, bump 1 m wide 0.15 m high 3 m ahead",
                        {"type": "bump", "start": 3.0, "width": 1.0, "height": 0.15},
                        36.0 * KMH, 2.5, cruise_driver(36.0 * KMH))
    if name == "step-steer":
        angle = steering_wheel_angle
        return Scenario("step-steer", "paper section 5: 80 km/h, 1 s straight, 200 deg/s ramp to the "
                        "angle giving 4 m/s^2 steady lateral acceleration, 5 s",
                        "flat", 80.0 * KMH, 5.0,
                        _step_steer_driver(80.0 * KMH, angle if angle is not None else 0.0),
                        {"steering_wheel_angle": angle, "target_lateral_acceleration": 4.0})
    if name == "launch-and-stop":
        return Scenario("launch-and-stop", "from rest, full throttle to 60 km/h, brake to a stop, stand 5 s",
                        "flat", 0.0, 25.0, _launch_and_stop_driver())
    raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")


SCENARIOS = ("bump", "bump-large", "step-steer", "launch-and-stop")


@dataclass
class RunResult:
    scenario: str
    integrator: str
    step: float
    time: np.ndarray
    signals: dict
    metrics: dict
    diverged: str | None = None
    wall_time: float = 0.0


#: signals kept for metrics, plots and validation: name -> (ModelOutputs field, index or None)
_SIGNALS = {
    "x": ("position", 0), "y": ("position", 1), "z": ("position", 2),
    "roll": ("rpy", 0), "pitch": ("rpy", 1), "yaw": ("rpy", 2),
    "vx": ("velocity", 0), "vy": ("velocity", 1), "vz": ("velocity", 2),
    "yaw_rate": ("angular_velocity", 2), "pitch_rate": ("angular_velocity", 1),
    "roll_rate": ("angular_velocity", 0),
    "ax": ("acceleration", 0), "ay": ("acceleration", 1), "az": ("acceleration", 2),
    "steering_wheel_angle": ("applied_steering_wheel_angle", None),
    "throttle": ("applied_throttle", None), "brake": ("applied_brake", None),
    "speed": ("speed", None),
}


def _signal_columns():
    """Columns of the model's output row (outputs.OUTPUT_COLUMNS) of _SIGNALS, then the four
    tire normal loads ("fz")."""
    from .outputs import OUTPUT_COLUMNS
    columns = [OUTPUT_COLUMNS[name] if index is None else OUTPUT_COLUMNS[name].start + index
               for name, index in _SIGNALS.values()]
    fz = OUTPUT_COLUMNS["tire_normal_load"]
    return np.array(columns + list(range(fz.start, fz.stop)), dtype=np.intp)


def run_scenario(scenario: Scenario, vehicle="sedan_macpherson", integrator="ab2", step=0.002,
                 on_step=None, model: VehicleModel | None = None, on_block=None) -> RunResult:
    """Integrate a scenario. ``on_step(model, driver_inputs)`` is called after every step;
    ``on_block(outputs, commands)`` after every block of steps instead (the model's output
    rows after each step, outputs.OUTPUT_COLUMNS, and the driver's commands of each step).
    A scenario whose driver is a drivers.DriverProgram runs it compiled, in blocks (no Python
    per step; the same run bit for bit) unless on_step watches every step."""
    import time as _time
    if model is None:
        model = VehicleModel(vehicle, integrator=integrator, step=step, road=scenario.road,
                             initial_speed=scenario.initial_speed)
    h = model.step_size
    n = int(round(scenario.duration / h))
    columns = _signal_columns()
    kept = np.empty((n + 1, len(columns)))       # the signals after each step
    np.take(model.output_row, columns, out=kept[0])
    wall0 = _time.perf_counter()
    if isinstance(scenario.make_driver, DriverProgram) and on_step is None:
        last, diverged = _run_compiled_driver(scenario.make_driver, model, n, kept, columns, on_block)
    else:
        last, diverged = _run_python_driver(scenario.make_driver(model), model, n, kept, columns,
                                            on_step, on_block)
    wall = _time.perf_counter() - wall0
    k0 = model.step_count - last
    t = (k0 + np.arange(last + 1)) * h          # model.time after each step, bit for bit
    sig = {name: kept[:last + 1, j].copy() for j, name in enumerate(_SIGNALS)}
    sig["fz"] = kept[:last + 1, len(_SIGNALS):].copy()
    res = RunResult(scenario.name, model.integrator_name, model.step_size, t, sig, {}, diverged, wall)
    res.metrics = scenario_metrics(scenario, res, model)
    return res


#: steps per block of a compiled driver's run (the rows handed to on_block)
DRIVEN_BLOCK = 4096


def _run_compiled_driver(program, model, n, kept, columns, on_block):
    """run_scenario with the driver compiled into the model's block (drive_block): the kept
    signals are columns of the blocks' output rows. Returns (steps run, divergence or None)."""
    from .outputs import OUTPUT_SIZE
    rows = np.empty((min(n, DRIVEN_BLOCK), OUTPUT_SIZE))
    commands = np.empty((len(rows), 3))
    model.set_driver(program)
    last, diverged = 0, None
    try:
        while last < n and diverged is None:
            m = min(len(rows), n - last)
            try:
                model.drive_block(m, rows[:m], commands[:m])
                done = m
            except ModelDiverged as exc:
                diverged, done = str(exc), exc.steps
            np.take(rows[:done], columns, axis=1, out=kept[last + 1:last + 1 + done])
            last += done
            if on_block is not None and done:
                on_block(rows[:done], commands[:done])
    finally:
        model.set_driver(None)
    return last, diverged


def _run_python_driver(drive, model, n, kept, columns, on_step, on_block):
    """run_scenario with a Python driver called before every step. Returns (steps run,
    divergence or None)."""
    h, k0 = model.step_size, model.step_count
    out, row = model.outputs, model.output_row
    rows = commands = None
    if on_block is not None:
        rows, commands = np.empty((1, len(row))), np.empty((1, 3))
    last = 0
    for i in range(1, n + 1):
        cmd = drive((k0 + i - 1) * h, out, h)    # model.time at the step's start
        model.set_inputs(*cmd)
        try:
            model.step()
        except ModelDiverged as exc:
            return last, str(exc)
        np.take(row, columns, out=kept[i])
        last = i
        if on_step is not None:
            on_step(model, cmd)
        if on_block is not None:
            rows[0], commands[0] = row, cmd
            on_block(rows, commands)
    return last, None


def scenario_metrics(scenario: Scenario, res: RunResult, model: VehicleModel) -> dict:
    t, s = res.time, res.signals
    m = {"simulated_time": float(t[-1]) if len(t) else 0.0, "wall_time": res.wall_time,
         "real_time_factor": (float(t[-1]) / res.wall_time) if res.wall_time > 0 else float("inf"),
         "diverged": res.diverged is not None}
    if res.diverged or len(t) < 3:
        return m
    if scenario.name in ("bump", "bump-large"):
        z0 = s["z"][0]
        m.update(peak_cg_displacement=float(np.max(np.abs(s["z"] - z0))),
                 peak_vertical_acceleration=float(np.max(np.abs(s["az"]))),
                 peak_pitch=float(np.max(np.abs(s["pitch"] - s["pitch"][0]))),
                 min_tire_load=float(s["fz"].min()))
    elif scenario.name == "step-steer":
        last = t >= t[-1] - 1.0
        m.update(steering_wheel_angle=float(scenario.params.get("steering_wheel_angle") or 0.0),
                 steady_lateral_acceleration=float(np.mean(s["ay"][last])),
                 steady_yaw_rate=float(np.mean(s["yaw_rate"][last])),
                 peak_yaw_rate=float(np.max(np.abs(s["yaw_rate"]))),
                 steady_roll=float(np.mean(s["roll"][last])))
        m.update(iso7401_metrics(t, s["steering_wheel_angle"], s["yaw_rate"], s["ay"]))
    elif scenario.name == "launch-and-stop":
        vx = s["vx"]
        reach = np.nonzero(vx >= 60.0 * KMH)[0]
        m["time_to_60_kmh"] = float(t[reach[0]]) if len(reach) else None
        # stopped: below 1 mm/s after reaching 60 km/h
        stopped = np.nonzero((t > (t[reach[0]] if len(reach) else 0.0)) & (np.abs(vx) < 1e-3))[0]
        if len(stopped):
            i0 = stopped[0]
            m["stop_time"] = float(t[i0])
            m["stopping_distance"] = float(s["x"][i0] - s["x"][reach[0]]) if len(reach) else None
            m["final_speed"] = float(abs(vx[-1]))
            # a wheel-locked stop rocks back on the tire carcass (~mu Fz / k): travel after the
            # first standstill; creep is what still moves over the last 3 s
            m["travel_after_stop"] = float(abs(s["x"][-1] - s["x"][i0]))
            last = t >= t[-1] - 3.0
            m["drift_last_3s"] = float(abs(s["x"][-1] - s["x"][last][0]))
    return m


def iso7401_metrics(t, steer, yaw_rate, ay) -> dict:
    """ISO 7401 step-steer response metrics (time zero at 50 % steering-wheel angle)."""
    sw_final = steer[-1]
    if abs(sw_final) < 1e-9:
        return {}
    i50 = int(np.argmax(np.abs(steer) >= 0.5 * abs(sw_final)))
    t0 = t[i50]
    last = t >= t[-1] - 1.0
    r_ss = float(np.mean(yaw_rate[last]))
    after = t >= t0
    r = yaw_rate[after]
    tt = t[after] - t0
    i90 = int(np.argmax(np.abs(r) >= 0.9 * abs(r_ss)))
    ipk = int(np.argmax(np.abs(r)))
    return {"iso7401_time_zero": float(t0),
            "yaw_rate_response_time": float(tt[i90]),
            "yaw_rate_peak_response_time": float(tt[ipk]),
            "yaw_rate_overshoot": float((abs(r[ipk]) - abs(r_ss)) / abs(r_ss)) if r_ss else None,
            "yaw_rate_gain": float(r_ss / sw_final),
            "lateral_acceleration_gain": float(np.mean(ay[last]) / sw_final)}


def find_step_steer_angle(vehicle="sedan_macpherson", target=4.0, integrator="ab2", step=0.002,
                          tol=0.02, max_iter=8) -> float:
    """Steering-wheel angle (rad) giving ``target`` m/s^2 steady lateral acceleration at 80 km/h.

    Secant iteration on short steady-state runs (3 s ramp-and-hold), from a
    linear first guess (16:1 ratio, neutral steer on a 2.7 m wheelbase).
    """
    V = 80.0 * KMH

    def lateral(angle):
        sc = make_scenario("step-steer", steering_wheel_angle=angle)
        sc.duration = 3.5
        res = run_scenario(sc, vehicle, integrator, step)
        if res.diverged:
            raise ModelDiverged(res.time[-1], res.diverged)
        return res.metrics["steady_lateral_acceleration"]

    a0 = 16.0 * 2.7 * target / V ** 2
    y0 = lateral(a0)
    a1 = a0 * target / y0 if abs(y0) > 1e-6 else 2.0 * a0
    for _ in range(max_iter):
        y1 = lateral(a1)
        if abs(y1 - target) <= tol * target:
            return float(a1)
        if y1 == y0:
            break
        a0, y0, a1 = a1, y1, a1 + (target - y1) * (a1 - a0) / (y1 - y0)
    return float(a1)
