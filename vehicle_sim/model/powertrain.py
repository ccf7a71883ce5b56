"""Throttle -> wheel drive torques: engine full-throttle map, torque converter, automatic
gearbox, final drive and open differential(s). Enough to hold speed, accelerate and
stop realistically; not a gearbox simulator.

Units: N m, rad/s; engine speeds in rpm (as in the YAML).

* Engine: T_e = throttle * T_full(n_e) - (1 - throttle) * drag * c(n_t), the drag
  (engine braking) fading in with the turbine speed above idle (c = 0 at rest, so the
  stopped car feels no drive torque at zero throttle: no creep, no roll-back).
* Torque converter (quasi-static): the engine runs at n_e = max(n_t, n_free) with
  n_free = idle + (stall - idle) * throttle; while slipping (n_t < n_free) the output
  torque is multiplied by TR = TR_stall + (1 - TR_stall) n_t / n_e (TR_stall at rest,
  1 at coupling). So full throttle from rest gives TR_stall * T_full(stall) and the
  engine never runs below idle. Continuous in the wheel speeds.
* Gearbox: automatic, shift up above shift_up_speed and down below shift_down_speed
  (hysteresis), at most one shift per ``min_shift_interval`` s. The schedule speed is the
  turbine speed the mean of ALL FOUR wheel speeds would give (a vehicle-speed signal, as
  a TCU uses), so spinning driven wheels at launch do not trigger early upshifts and
  gear hunting; the engine itself follows the driven wheels. The first update()
  after reset() picks the gear for the current speed directly. Decided in
  ``update()``, which the model calls ONCE per step (never in integrator stages), so
  the gear is constant within a step.
* Driveline: wheel torque = T_e TR gear final eta (eta on traction, 1/eta on drag);
  open differential: equal torque to both wheels of a driven axle; awd: a fixed
  front share (awd_front_share) and the turbine speed from the mean of all four.
Optional keys (defaults if absent): powertrain.converter_stall_speed (rpm, 2500),
powertrain.converter_stall_torque_ratio (1.5), powertrain.min_shift_interval (s, 1.0).
"""

from __future__ import annotations

import math

import numpy as np

from .force_elements import interp
from .jit import jit

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


class Powertrain:
    def __init__(self, drive, engine_speed_map, engine_torque_map, idle_speed, drag_torque,
                 gear_ratios, final_drive, efficiency, shift_up_speed, shift_down_speed,
                 awd_front_share=0.5, stall_speed=2500.0, stall_torque_ratio=1.5,
                 min_shift_interval=1.0):
        if drive not in ('fwd', 'rwd', 'awd'):
            raise ValueError(f"powertrain.drive: must be fwd, rwd or awd, got {drive!r}")
        self.drive = drive
        self.speed_map = np.asarray(engine_speed_map, dtype=float)
        self.torque_map = np.asarray(engine_torque_map, dtype=float)
        if self.speed_map.shape != self.torque_map.shape or self.speed_map.size < 2 \
                or np.any(np.diff(self.speed_map) <= 0):
            raise ValueError('powertrain.engine: speed (increasing) and torque need the same length >= 2')
        self.idle_speed = float(idle_speed)
        self.drag_torque = float(drag_torque)
        self.gear_ratios = np.asarray(gear_ratios, dtype=float)
        self.final_drive = float(final_drive)
        self.efficiency = float(efficiency)
        self.shift_up_speed = float(shift_up_speed)
        self.shift_down_speed = float(shift_down_speed)
        self.stall_speed = max(float(stall_speed), self.idle_speed)
        self.stall_torque_ratio = float(stall_torque_ratio)
        self.min_shift_interval = float(min_shift_interval)
        if not (0.0 < self.efficiency <= 1.0) or self.gear_ratios.size < 1 or np.any(self.gear_ratios <= 0):
            raise ValueError('powertrain: efficiency in (0, 1] and positive gear ratios required')
        if self.stall_torque_ratio < 1.0:
            raise ValueError(f'powertrain.converter_stall_torque_ratio must be >= 1, got {stall_torque_ratio}')
        # wheel torque split per corner (FL, FR, RL, RR) and turbine-speed weights
        if drive == 'fwd':
            split = np.array([0.5, 0.5, 0.0, 0.0])
        elif drive == 'rwd':
            split = np.array([0.0, 0.0, 0.5, 0.5])
        else:
            f = float(awd_front_share)
            split = np.array([f / 2, f / 2, (1 - f) / 2, (1 - f) / 2])
        self.split = split
        self.speed_weights = (split > 0) / float(np.count_nonzero(split > 0))
        self._out = np.zeros(4)
        self.reset()

    @classmethod
    def from_config(cls, cfg: dict) -> 'Powertrain':
        p = cfg['powertrain']
        e = p['engine']
        return cls(p['drive'], e['speed'], e['torque'], e['idle_speed'], e['drag_torque'],
                   p['gear_ratios'], p['final_drive'], p['efficiency'], p['shift_up_speed'],
                   p['shift_down_speed'], awd_front_share=p.get('awd_front_share', 0.5),
                   stall_speed=p.get('converter_stall_speed', 2500.0) or 2500.0,
                   stall_torque_ratio=p.get('converter_stall_torque_ratio', 1.5) or 1.5,
                   min_shift_interval=p.get('min_shift_interval', 1.0) or 1.0)

    def reset(self) -> None:
        """First gear, engine at idle; the next update() selects the gear for the
        current speed directly (a run may start at speed)."""
        self.gear_index = 0
        self.engine_speed = self.idle_speed          # rpm
        self.torque_ratio = self.stall_torque_ratio
        self._since_shift = math.inf
        self._fresh = True

    def _initial_gear(self, wheel_spin_rate) -> int:
        """Highest gear that keeps the schedule speed 10 % above the down-shift speed."""
        best = 0
        for g in range(self.gear_ratios.size):
            n = self.schedule_speed(wheel_spin_rate, g)
            if n > 1.1 * self.shift_down_speed and n < self.shift_up_speed:
                best = g
        return best

    @property
    def gear(self) -> int:
        """Engaged gear, 1 = first."""
        return self.gear_index + 1

    def _turbine_rpm(self, wheel_spin_rate, gear_index) -> float:
        w = float(np.dot(self.speed_weights, wheel_spin_rate))
        return max(0.0, w * self.gear_ratios[gear_index] * self.final_drive * RPM_PER_RAD_S)

    def schedule_speed(self, wheel_spin_rate, gear_index=None) -> float:
        """Turbine rpm at the vehicle speed (mean of the four wheel speeds)."""
        g = self.gear_index if gear_index is None else gear_index
        w = 0.25 * float(wheel_spin_rate[0] + wheel_spin_rate[1] + wheel_spin_rate[2] + wheel_spin_rate[3])
        return max(0.0, w * self.gear_ratios[g] * self.final_drive * RPM_PER_RAD_S)

    def update(self, wheel_spin_rate, dt: float = 0.002) -> None:
        """Gear selection (once per step). wheel_spin_rate (4) rad/s; dt: step, s."""
        self._since_shift += dt
        n_t = self.schedule_speed(wheel_spin_rate)
        if not math.isfinite(n_t):
            return
        if self._fresh:
            self._fresh = False
            self.gear_index = self._initial_gear(wheel_spin_rate)
        elif self._since_shift >= self.min_shift_interval:
            if n_t > self.shift_up_speed and self.gear_index < self.gear_ratios.size - 1:
                self.gear_index += 1
                self._since_shift = 0.0
            elif n_t < self.shift_down_speed and self.gear_index > 0:
                self.gear_index -= 1
                self._since_shift = 0.0

    def engine_torque_full(self, rpm):
        """Full-throttle engine torque at rpm (edge values hold outside the map), N m."""
        return np.interp(rpm, self.speed_map, self.torque_map)

    def drive_torques(self, throttle, wheel_spin_rate, out=None) -> np.ndarray:
        """Drive torque per wheel (4), N m (+ drives forward), for throttle 0..1."""
        out = self._out if out is None else out
        th = float(throttle)
        th = 0.0 if not math.isfinite(th) else min(1.0, max(0.0, th))
        n_t = self._turbine_rpm(wheel_spin_rate, self.gear_index)
        if not math.isfinite(n_t):
            out[:] = 0.0
            return out
        n_free = self.idle_speed + (self.stall_speed - self.idle_speed) * th
        if n_t < n_free:                               # converter slipping
            n_e = n_free
            tr = self.stall_torque_ratio + (1.0 - self.stall_torque_ratio) * (n_t / n_e)
        else:
            n_e = n_t
            tr = 1.0
        coupling = min(1.0, max(0.0, (n_t - self.idle_speed) / (0.2 * self.idle_speed)))
        t_e = th * float(self.engine_torque_full(n_e)) - (1.0 - th) * self.drag_torque * coupling
        ratio = self.gear_ratios[self.gear_index] * self.final_drive * tr
        eta = self.efficiency if t_e >= 0.0 else 1.0 / self.efficiency
        total = t_e * ratio * eta
        np.multiply(self.split, total, out=out)
        self.engine_speed = n_e
        self.torque_ratio = tr
        return out


# ------------------------------------------------------------------------- compiled
@jit
def drive_torques(p, d, throttle, spin, gear):
    """Powertrain.drive_torques on records: d.drive (4) for ``throttle`` at wheel spin
    rates ``spin`` in gear index ``gear``; d.engine_speed, d.torque_ratio (engine_updated
    says whether they were set)."""
    th = throttle
    th = 0.0 if not math.isfinite(th) else min(1.0, max(0.0, th))
    w = p.pt_speed_weights
    wsum = w[0] * spin[0] + w[1] * spin[1] + w[2] * spin[2] + w[3] * spin[3]
    gear_ratio = p.pt_gear_ratios[gear]
    n_t = wsum * gear_ratio * p.pt_final_drive * RPM_PER_RAD_S
    n_t = n_t if n_t > 0.0 else 0.0
    d.engine_updated = False
    if not math.isfinite(n_t):
        for k in range(4):
            d.drive[k] = 0.0
        return
    idle = p.pt_idle_speed
    n_free = idle + (p.pt_stall_speed - idle) * th
    if n_t < n_free:                        # converter slipping
        n_e = n_free
        tr = p.pt_stall_torque_ratio + (1.0 - p.pt_stall_torque_ratio) * (n_t / n_e)
    else:
        n_e = n_t
        tr = 1.0
    cpl = (n_t - idle) / (0.2 * idle)
    cpl = cpl if cpl > 0.0 else 0.0
    cpl = cpl if cpl < 1.0 else 1.0
    nmap = p.pt_map_speed.size
    t_e = th * interp(n_e, p.pt_map_speed, p.pt_map_torque, nmap) - (1.0 - th) * p.pt_drag_torque * cpl
    ratio = gear_ratio * p.pt_final_drive * tr
    eta = p.pt_efficiency if t_e >= 0.0 else 1.0 / p.pt_efficiency
    total = t_e * ratio * eta
    for k in range(4):
        d.drive[k] = p.pt_split[k] * total
    d.engine_speed = n_e
    d.torque_ratio = tr
    d.engine_updated = True
