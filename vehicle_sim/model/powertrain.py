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
from .layout import DATA, PARAMS, allocate, fields

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
#: the powertrain's fields of VehicleParams / VehicleData (layout.py)
POWERTRAIN_PARAMS = ('pt_speed_weights', 'pt_split', 'pt_gear_ratios', 'pt_final_drive', 'pt_idle_speed',
                     'pt_stall_speed', 'pt_stall_torque_ratio', 'pt_drag_torque', 'pt_efficiency',
                     'pt_map_speed', 'pt_map_torque', 'pt_shift_up_speed', 'pt_shift_down_speed',
                     'pt_min_shift_interval')
POWERTRAIN_DATA = ('drive', 'engine_speed', 'torque_ratio', 'engine_updated', 'gear', 'gear_fresh',
                   'since_shift')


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
        self._records = None            # own params/data records (the Python methods)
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

    @property
    def gear(self) -> int:
        """Engaged gear, 1 = first."""
        return self.gear_index + 1

    def write_params(self, p) -> None:
        """The pt_* fields of a params record's views (VehicleParams or the powertrain's own)."""
        p.pt_speed_weights, p.pt_split, p.pt_gear_ratios = self.speed_weights, self.split, self.gear_ratios
        p.pt_map_speed, p.pt_map_torque = self.speed_map, self.torque_map
        for name in ('final_drive', 'idle_speed', 'stall_speed', 'stall_torque_ratio', 'drag_torque',
                     'efficiency', 'shift_up_speed', 'shift_down_speed', 'min_shift_interval'):
            setattr(p, 'pt_' + name, getattr(self, name))

    def _sync_in(self):
        """The own records, written from the attributes (which a caller may have changed)."""
        if self._records is None:
            sizes = {'nmap': self.speed_map.size, 'ngear': self.gear_ratios.size}
            self._records = (allocate(fields(PARAMS, POWERTRAIN_PARAMS), sizes),
                             allocate(fields(DATA, POWERTRAIN_DATA), sizes))
        (P, p), (D, d) = self._records
        self.write_params(p)
        d.gear, d.gear_fresh, d.since_shift = self.gear_index, self._fresh, self._since_shift
        return P, D, d

    def schedule_speed(self, wheel_spin_rate, gear_index=None) -> float:
        """Turbine rpm at the vehicle speed (mean of the four wheel speeds)."""
        P, _, _ = self._sync_in()
        g = self.gear_index if gear_index is None else gear_index
        return schedule_speed_records(P, np.ascontiguousarray(wheel_spin_rate, dtype=float), int(g))

    def update(self, wheel_spin_rate, dt: float = 0.002) -> None:
        """Gear selection (once per step). wheel_spin_rate (4) rad/s; dt: step, s."""
        P, D, d = self._sync_in()
        gear_update_records(P, D, np.ascontiguousarray(wheel_spin_rate, dtype=float), float(dt))
        self.gear_index, self._fresh, self._since_shift = int(d.gear), bool(d.gear_fresh), float(d.since_shift)

    def drive_torques(self, throttle, wheel_spin_rate, out=None) -> np.ndarray:
        """Drive torque per wheel (4), N m (+ drives forward), for throttle 0..1."""
        out = self._out if out is None else out
        P, D, d = self._sync_in()
        drive_torques_records(P, D, float(throttle), np.ascontiguousarray(wheel_spin_rate, dtype=float),
                              self.gear_index)
        out[:] = d.drive
        if d.engine_updated:
            self.engine_speed, self.torque_ratio = float(d.engine_speed), float(d.torque_ratio)
        return out


# ------------------------------------------------------------------------- compiled
@jit
def drive_torques(p, d, throttle, spin, gear):
    """Powertrain.drive_torques on records: d.drive (4) for ``throttle`` at wheel spin
    rates ``spin`` in gear index ``gear``; d.engine_speed, d.torque_ratio (engine_updated
    says whether they were set)."""
    th = throttle
    th = 0.0 if not math.isfinite(th) else min(1.0, max(0.0, th))
    w = p.pt_speed_weights          # turbine speed: the driven wheels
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


@jit
def schedule_speed(p, spin, gear):
    """Turbine rpm in gear index ``gear`` at the vehicle speed (mean of the four wheel speeds)."""
    w = 0.25 * (spin[0] + spin[1] + spin[2] + spin[3])
    return max(0.0, w * p.pt_gear_ratios[gear] * p.pt_final_drive * RPM_PER_RAD_S)


@jit
def gear_update(p, d, spin, dt):
    """Automatic gearbox (module doc), once per step: d.gear, since_shift, gear_fresh."""
    d.since_shift += dt
    n_t = schedule_speed(p, spin, d.gear)
    if not math.isfinite(n_t):
        return
    ng = p.pt_gear_ratios.size
    if d.gear_fresh:                          # highest gear 10 % above the down-shift speed
        d.gear_fresh = False
        best = 0
        for g in range(ng):
            n = schedule_speed(p, spin, g)
            if n > 1.1 * p.pt_shift_down_speed and n < p.pt_shift_up_speed:
                best = g
        d.gear = best
    elif d.since_shift >= p.pt_min_shift_interval:
        if n_t > p.pt_shift_up_speed and d.gear < ng - 1:
            d.gear += 1
            d.since_shift = 0.0
        elif n_t < p.pt_shift_down_speed and d.gear > 0:
            d.gear -= 1
            d.since_shift = 0.0


@jit
def schedule_speed_records(P, spin, gear):
    return schedule_speed(P[0], spin, gear)


@jit
def gear_update_records(P, D, spin, dt):
    gear_update(P[0], D[0], spin, dt)


@jit
def drive_torques_records(P, D, throttle, spin, gear):
    drive_torques(P[0], D[0], throttle, spin, gear)
